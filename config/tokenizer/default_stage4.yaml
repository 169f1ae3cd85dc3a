# Fourth stage of the default tokenizer (models/default/MODEL_CARD.md), from the stage-3
# model:
#   hoigpt train tokenizer --config config/tokenizer/default_stage4.yaml \
#       --init-from MODEL --data CORPUS --out RUN4
# Quantisation was the bottleneck: the stage-3 model's encoder and decoder, fine-tuned
# 400 steps with the codebooks bypassed, reconstruct at 8.1 mm MPJPE against 12.3 mm
# through its codebooks (20 test sequences). So: a continuous warm-up, codebooks
# refitted by k-means to the warmed-up latents, then quantised training; a lower
# dead-code threshold keeps the small k-means clusters.
base: default_stage3.yaml
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 4: k-means codebooks'
model:
  reset_threshold: 0.2       # codes used by >= 0.2 vectors per step stay (1.0 reset ~40%)
loss:
  keypoints: 0.1
  keypoint_frames: 32
  mask_prob: 0.0             # stage 4 trains for reconstruction only (stages 1-3: 0.1)
  recon_object: 2.0
  quantize_start_step: 400   # continuous warm-up, then k-means codebooks
train:
  steps: 1800
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.75]           # x0.1 at step 1350
  val_every: 1000
  ckpt_every: 200
  keep_steps: [400, 1000, 1400]
  threads: 1
