# Stage 4, from stage 3: quantisation is the bottleneck (stage 3's encoder and decoder
# reconstruct at 8.1 mm MPJPE through continuous latents after 400 steps with the
# codebooks bypassed, against 12.3 mm through its codebooks), so: a continuous warm-up,
# both codebooks refitted by k-means to the warmed-up latents, then quantised training.
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 4: k-means codebooks'
model:
  reset_threshold: 0.2       # keeps the small k-means clusters (1.0 reset ~40% each step)
loss:
  recon_object: 2.0
  mask_prob: 0.0             # reconstruction only from here on
  keypoints: 0.1
  keypoint_frames: 32
  geo_start_step: 100000
  quantize_start_step: 400   # continuous warm-up, then k-means codebooks
train:
  steps: 1800
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.75]           # x0.1 at step 1350
  val_every: 1000
  keep_steps: [400, 1000, 1400]
  threads: 1
