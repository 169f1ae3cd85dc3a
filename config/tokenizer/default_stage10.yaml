# Tenth stage of the default tokenizer (models/default/MODEL_CARD.md), session 8: the
# stage-9 model's kept step 1200 (before its decay) at the decayed learning rate 2e-5
# with the codebooks frozen, on the same larger corpus:
#   hoigpt train tokenizer --config config/tokenizer/default_stage10.yaml \
#       --init-from RUN9/step_1200 --data corpus_big --out RUN10
base: default_stage8.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 10: low learning rate'
loss:
  codebook_freeze_step: 1    # frozen from the first step: stage 9's codebooks stay
train:
  steps: 800
  lr: 2.0e-5
  warmup_steps: 20
  decay_at: []
  val_every: 200
  keep_steps: [200, 400, 600]
