# 8x temporal down-sampling (the public HOIGPT default): half the LM sequence length.
base: default.yaml
name: down8
description: HOI tokenizer with 8x temporal down-sampling
model:
  down_t: 3
