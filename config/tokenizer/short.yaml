# The short-budget schedule used to compare the Table 3 ablations on a 2-core CPU in one
# session (same data, seed and steps for every variant; one CPU thread each takes about
# 15 min). Not a substitute for the full default schedule; see models/default/MODEL_CARD.md.
base: default.yaml
name: short
description: HOI-decomposed VQ-VAE with geometric losses (short schedule)
loss:
  geo_start_step: 900        # reconstruction first, then 300 steps with the geometric terms
train:
  steps: 1200
  batch_size: 32
  warmup_steps: 50
  decay_at: [0.8]
  val_every: 300
  ckpt_every: 100
  log_every: 25
