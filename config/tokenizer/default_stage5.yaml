# Fifth stage of the default tokenizer (models/default/MODEL_CARD.md): the stage-4 recipe
# once more, from the stage-4 model (a second warm-up and k-means refit):
#   hoigpt train tokenizer --config config/tokenizer/default_stage5.yaml \
#       --init-from RUN4 --data CORPUS --out RUN5
base: default_stage4.yaml
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 5: k-means codebooks again'
loss:
  quantize_start_step: 300
train:
  steps: 1500
  decay_at: [0.75]           # x0.1 at step 1125
  keep_steps: [300, 1100, 1300]
