# Tried, not shipped: in place of stage 7, stage 6's recipe once more (a further warm-up
# and k-means refit on 4800 windows), from tried/stage06_fit_1200_windows.yaml's model:
# MPJPE 10.84 mm, object 10.27 mm, usage 71/50% on the 68 test sequences; each refit round
# buys ~0.5 mm of hand error while the object error drifts up.
base: ../stages/stage06_codebooks1024.yaml
name: codebooks1024
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), 1024-code codebooks, stage 7'
loss:
  codebook_freeze_step: 1250
train:
  steps: 1500
  decay_at: [0.75]           # x0.1 at step 1125
  keep_steps: [1100, 1250, 1400]
