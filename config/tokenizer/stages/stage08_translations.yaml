# Stage 8, from stage 7's step 1200 (which the validation split preferred over its last
# step): stage 7's recipe with the translation columns weighted 20x (10x before) and the
# object reconstruction 3x (2x): with the wrist rotation put right, the wrist translation
# of moving hands (~13 mm) is what is left. The next stage starts from its step 1200.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 8: translations weighted'
loss:
  recon_object: 3.0
  translation: 20.0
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
