# Stage 5, from stage 4: stage 4's recipe once more (a second warm-up and k-means refit).
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 5: k-means codebooks again'
model:
  reset_threshold: 0.2
loss:
  recon_object: 2.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  quantize_start_step: 300
train:
  steps: 1500
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.75]           # x0.1 at step 1125
  val_every: 1000
  keep_steps: [300, 1100, 1300]
  threads: 1
