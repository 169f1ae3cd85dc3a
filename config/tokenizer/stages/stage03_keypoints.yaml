# Stage 3, from stage 3a's step 2000: the keypoint loss on a shorter schedule that reaches
# its decay. The keypoint term reaches the hand streams only (the decoded object is
# detached there: through hand = object + relative, the object would move to hide hand
# errors).
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 3: keypoint loss'
loss:
  keypoints: 0.05
  keypoint_frames: 16
  geo_start_step: 100000     # no geometric phase
train:
  steps: 2800
  lr: 5.0e-4
  warmup_steps: 100
  decay_at: [0.7]            # x0.1 at step 1960
  val_every: 1000
  keep_steps: [2000, 2400]
