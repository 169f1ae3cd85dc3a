# Stage 6, from stage 5: both codebooks grow to 1024 codes, fitted by k-means to the
# latents of 4800 windows after a 300-step continuous warm-up (a codebook may change size
# on --init-from only when it is refitted); the codebooks stop updating for the last 300
# steps, so the decoders adapt to codes that no longer move.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 6: 1024-code codebooks'
loss:
  recon_object: 2.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  quantize_start_step: 300
  codebook_freeze_step: 1500
train:
  steps: 1800
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.75]           # x0.1 at step 1350
  val_every: 300
  keep_steps: [900, 1200, 1350, 1500, 1650]
  fit_windows: 4800
  threads: 1
