# Table 3 "VQ-VAE tokenizer": separate naive hand and object VQ-VAEs, no cross-conditioning
# (the hand decoder sees neither the decoded object motion nor the object shape); stage 1's
# recipe otherwise.
base: stages/stage01_reconstruction.yaml
name: ablation_naive
description: naive VQ-VAE tokenizer (separate hand / object VQ-VAEs)
model:
  cross_condition: false
