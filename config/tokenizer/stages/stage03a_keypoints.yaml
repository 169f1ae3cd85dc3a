# Stage 3a, from stage 2's step 3200: the keypoint loss (the distance in cm between the
# decoded and the original hands' 21 world keypoints of the hand FK) on a long schedule,
# no geometric phase; the next stage starts from its step 2000, before its decay.
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 3a: keypoint loss'
loss:
  keypoints: 0.05            # x mean keypoint distance in cm (~2 cm: ~0.1 of the loss)
  keypoint_frames: 16        # random real frames per window (FK of all 64 costs ~0.2 s/step)
  geo_start_step: 100000     # no geometric phase (stage 2: it made every column worse)
train:
  steps: 4000
  lr: 5.0e-4
  warmup_steps: 100
  decay_at: [0.8]
  val_every: 1000
  keep_steps: [1000, 2000, 3000]
