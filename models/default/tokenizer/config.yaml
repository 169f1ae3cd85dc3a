format: hoigpt-tokenizer
version: 1
name: default
description: HOI-decomposed VQ-VAE with geometric losses (HOI Tokenizer, ours), stage
  2
model:
  architecture: decomposed
  cross_condition: true
  width: 128
  depth: 3
  dilation_growth: 3
  down_t: 2
  code_dim: 128
  hand_codes: 512
  object_codes: 512
  joint_codes: 512
  ema_mu: 0.99
  reset_threshold: 1.0
  pointnet_dim: 256
  pointnet_seed: 0
  num_points: 1024
  placement: false
loss:
  recon_hand: 1.0
  recon_object: 1.0
  velocity: 0.5
  commit: 0.02
  penetration: 0.003
  contact_approach: 0.003
  contact_region: 0.003
  approach_threshold_m: 0.02
  contact_threshold_m: 0.005
  geo_frames: 4
  geo_object_points: 256
  geo_hand_points: 256
  geo_start_step: 3200
  mask_prob: 0.1
  translation: 10.0
  recon_loss: l1
train:
  steps: 3600
  batch_size: 64
  lr: 0.0005
  weight_decay: 0.0
  warmup_steps: 100
  decay_at:
  - 0.75
  decay_gamma: 0.1
  grad_clip: 1.0
  val_every: 500
  val_batches: 4
  ckpt_every: 200
  log_every: 50
  seed: 0
  window: 64
  stride: 16
  threads: 0
  keep_steps:
  - 3200
data:
  corpus: null
  synthetic:
    sequences: 64
    frames: 128
meta:
  step: 3200
  status: snapshot
  world_size: 1
  data: hoigpt-procedural 1.1 seed 1, 1500 sequences (corpus_train)
  initialized_from: default
  initialized_at_step: 4200
