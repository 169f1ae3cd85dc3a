# Stage 7, from stage 6: each hand's 6 wrist-rotation columns weighted 5x. With the true
# wrist pose put into stage 5's reconstruction the active hands' error fell from 15.5 to
# 0.7 mm: the fingers are solved, the wrist pose carries the error, and the wrist rotation
# moves every keypoint. No warm-up or refit: stage 6's codebooks go on, updating until
# step 1000, then frozen.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 7: wrist rotation weighted'
loss:
  recon_object: 2.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  root_rotation: 5.0
  codebook_freeze_step: 1000
train:
  steps: 1400
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.7]            # x0.1 at step 980
  val_every: 200
  keep_steps: [600, 800, 1000, 1200]
  threads: 1
