# What every stage's schedule shares: batch, windows, optimiser details, logging. A stage
# sets its steps, learning rate, warm-up, decays, validation and kept steps.
train:
  batch_size: 64
  weight_decay: 0.0
  decay_gamma: 0.1
  grad_clip: 1.0
  val_batches: 4
  ckpt_every: 200
  log_every: 50
  seed: 0
  window: 64
  stride: 16
  threads: 0                 # 0: torch's default
