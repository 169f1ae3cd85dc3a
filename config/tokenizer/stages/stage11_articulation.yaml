# Stage 11, from stage 10, the shipped model (default.yaml): a squared-error term on the
# object's articulation angle. Under the L1 term alone every earlier stage decoded a
# closed lid or laptop for every frame (3% of the corpus frames are open, and L1's
# gradient is +-1 per frame however the column is weighted). Trained like stages 9-10 in
# one shorter run: 300 warm-up steps, k-means refit of both codebooks on 9600 windows,
# lr 2e-4, then x0.1 with the codebooks frozen from step 900, on the larger corpus.
base: [../components/model.yaml, ../components/codebooks_1024.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 11: articulation term'
loss:
  recon_object: 3.0
  translation: 20.0
  mask_prob: 0.0
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  root_rotation: 5.0
  articulation: 1.0
  quantize_start_step: 300
  codebook_freeze_step: 900
train:
  steps: 1500
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.6]            # x0.1 at step 900
  val_every: 200
  keep_steps: [900, 1100, 1300, 1400]
  fit_windows: 9600
  threads: 1
