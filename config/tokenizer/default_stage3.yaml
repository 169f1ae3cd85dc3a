# Third stage of the default tokenizer (models/default/MODEL_CARD.md): a new schedule
# started from a stage-2 model with the keypoint loss (world keypoints of the hand FK,
# cm; the decoded object detached there) and no geometric phase:
#   hoigpt train tokenizer --config config/tokenizer/default_stage3.yaml \
#       --init-from MODEL --data CORPUS --out RUN3
base: default_stage2.yaml
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 3: keypoint loss'
loss:
  keypoints: 0.05            # x mean keypoint distance in cm (~2 cm: ~0.1 of the loss)
  keypoint_frames: 16        # random real frames per window (FK of all 64 costs ~0.2 s/step)
  geo_start_step: 100000     # no geometric phase (it made every column worse, stage 2)
train:
  steps: 2800
  lr: 5.0e-4
  warmup_steps: 100
  decay_at: [0.7]            # x0.1 at step 1960
  val_every: 1000
  keep_steps: [2000, 2400]
