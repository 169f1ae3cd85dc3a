format: hoigpt-tokenizer
version: 1
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 11: articulation
  term'
model:
  architecture: decomposed
  cross_condition: true
  width: 128
  depth: 3
  dilation_growth: 3
  down_t: 2
  code_dim: 128
  hand_codes: 1024
  object_codes: 1024
  joint_codes: 512
  ema_mu: 0.99
  reset_threshold: 0.2
  pointnet_dim: 256
  pointnet_seed: 0
  num_points: 1024
  placement: false
  placement_yaw: true
  decoder_context: 0
loss:
  recon_hand: 1.0
  recon_object: 3.0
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
  geo_start_step: 100000
  mask_prob: 0.0
  translation: 20.0
  recon_loss: l1
  keypoints: 0.1
  keypoint_frames: 32
  quantize_start_step: 300
  codebook_freeze_step: 900
  root_rotation: 5.0
  articulation: 1.0
train:
  steps: 1500
  batch_size: 64
  lr: 0.0002
  weight_decay: 0.0
  warmup_steps: 50
  decay_at:
  - 0.6
  decay_gamma: 0.1
  grad_clip: 1.0
  val_every: 200
  val_batches: 4
  ckpt_every: 200
  log_every: 50
  seed: 0
  window: 64
  stride: 16
  threads: 1
  keep_steps:
  - 900
  - 1100
  - 1300
  - 1400
  fit_windows: 9600
data:
  corpus: null
  synthetic:
    sequences: 64
    frames: 128
refine:
  enabled: true
  iterations: 3
  max_push_m: 0.03
  vote_k: 8
meta:
  step: 1500
  status: complete
  world_size: 1
  data: hoigpt-procedural 1.1 seed 1, 6000 sequences (corpus_big)
  initialized_from: default
  initialized_at_step: 800
