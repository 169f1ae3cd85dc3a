# Tried, not shipped: stage 6 (1024-code codebooks after stage 5) with the k-means fit on
# 1200 windows (~38k hand latents for 1024 codes) instead of 4800. From the stage-5 model:
# MPJPE 10.90 mm, object 9.89 mm, usage 69/53% on the 68 test sequences (the figures and
# the other tries are in models/default/tokenizer/TRAINING.md).
base: ../stages/stage06_codebooks1024.yaml
name: codebooks1024
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), 1024-code codebooks, stage 6'
train:
  fit_windows: 1200
