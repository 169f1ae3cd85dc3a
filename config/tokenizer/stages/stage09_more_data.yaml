# Stage 9, from stage 8's step 1200: stage 8's recipe on a 4x larger corpus (6000
# sequences of seed 1, whose first 1500 are the smaller corpus's, its val and test splits
# included) with the codebooks refitted by k-means on 9600 windows after a 300-step
# warm-up. Stage 8 scored 8.1 mm MPJPE on its training sequences against 10.6 / 11.2 mm
# on test / val ones: it had begun to fit its 1290 training sequences. The next stage
# starts from its step 1200, before the decay.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 9: 4x more data'
loss:
  recon_object: 3.0
  translation: 20.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  root_rotation: 5.0
  quantize_start_step: 300   # continuous warm-up, then the k-means refit
  codebook_freeze_step: 1800
train:
  steps: 2400
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.75]           # x0.1 at step 1800
  val_every: 200
  keep_steps: [1200, 1600, 1800, 2000, 2200]
  fit_windows: 9600
  threads: 1
