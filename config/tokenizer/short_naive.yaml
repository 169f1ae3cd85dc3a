# Short-schedule twin of ablation_naive.yaml (see short.yaml).
base: short.yaml
name: short_naive
description: naive VQ-VAE tokenizer (separate hand / object VQ-VAEs) (short schedule)
model:
  cross_condition: false
