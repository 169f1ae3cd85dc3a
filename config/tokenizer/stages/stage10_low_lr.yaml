# Stage 10, from stage 9's step 1200: that model at the decayed learning rate 2e-5 with
# the codebooks frozen from the first step, on the larger corpus.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 10: low learning rate'
loss:
  recon_object: 3.0
  translation: 20.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  root_rotation: 5.0
  codebook_freeze_step: 1    # frozen from the first step: stage 9's codebooks stay
train:
  steps: 800
  lr: 2.0e-5
  warmup_steps: 20
  decay_at: []
  val_every: 200
  keep_steps: [200, 400, 600]
  threads: 1
