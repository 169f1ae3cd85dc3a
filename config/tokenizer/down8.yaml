# 8x temporal down-sampling (the public HOIGPT default): half the LM sequence length;
# stage 1's recipe otherwise.
base: stages/stage01_reconstruction.yaml
name: down8
description: HOI tokenizer with 8x temporal down-sampling
model:
  down_t: 3
