# HOI tokenizer: the hand-object-decomposed VQ-VAE of HOIGPT (sections 3.3-3.5).
# Sized to train meaningfully in about an hour on a 2-core CPU (see MODEL_CARD /
# `hoigpt bench tokenizer --train-step`); the paper's model is width 512, codebooks
# 512 x 512, trained 2000 epochs on 32 A100s.
name: default
description: HOI-decomposed VQ-VAE with geometric losses (HOI Tokenizer, ours)
model:
  architecture: decomposed   # decomposed | joint
  cross_condition: true      # hands decoded conditioned on the decoded object (eq. 2)
  width: 128
  depth: 3
  dilation_growth: 3
  down_t: 2                  # 2 -> 4x temporal down-sampling; 3 -> 8x
  code_dim: 128
  hand_codes: 512
  object_codes: 512
  joint_codes: 512
  ema_mu: 0.99
  reset_threshold: 1.0
  pointnet_dim: 256
  pointnet_seed: 0
  num_points: 1024
loss:
  recon_hand: 1.0
  recon_object: 1.0
  velocity: 0.5
  commit: 0.02
  # lambda, beta, gamma on cm-scale terms: kept small, because larger weights let the
  # geometric terms dominate the loss and degrade the hand reconstruction.
  penetration: 0.003         # lambda, on squared cm
  contact_approach: 0.003    # beta, on cm
  contact_region: 0.003      # gamma
  approach_threshold_m: 0.02 # phi
  contact_threshold_m: 0.005 # tau
  geo_frames: 4              # frames per window for the geometric terms
  geo_object_points: 256
  geo_hand_points: 256
  geo_start_step: 4200       # reconstruction first, then the geometric terms (last 400 steps)
  mask_prob: 0.1             # MAE-style zeroing of latent steps
  translation: 10.0          # weight of the translation columns (3 of 99 / 3 of 10)
  recon_loss: l1             # eq. 3; smooth-L1 (T2M-GPT) learned the translations slower
train:
  steps: 4600
  batch_size: 64
  lr: 1.0e-3
  weight_decay: 0.0
  warmup_steps: 100
  decay_at: [0.8]
  decay_gamma: 0.1
  grad_clip: 1.0
  val_every: 500
  val_batches: 4
  ckpt_every: 200            # 4200 = geo_start_step: the last reconstruction-only state
  log_every: 50
  seed: 0
  window: 64
  stride: 16
  threads: 0                 # 0: torch's default
  keep_steps: [4200]         # also keep these steps' models as <out>/step_<N>/ (here:
                             # the last one before the geometric terms)
data:
  corpus: null               # or pass --data CORPUS_DIR; without one: synthetic sequences
  synthetic: {sequences: 64, frames: 128}
refine:                      # decode-time contact refinement (hoigpt_ros/models/refine.py)
  enabled: true              # the runtime refines every decode unless told otherwise
  iterations: 3              # push-out rounds per hand
  max_push_m: 0.03           # largest move of one hand in one round (m)
  vote_k: 8                  # nearest cloud samples that must agree a point is inside
