# Eighth stage of the default tokenizer (models/default/MODEL_CARD.md), session 7: the
# stage-7 recipe with the translation columns weighted 20x (10x before) and the object
# reconstruction 3x (2x), from the stage-7 model's kept step 1200 (RUN7/step_1200, which
# the val split preferred over its last step):
#   hoigpt train tokenizer --config config/tokenizer/default_stage8.yaml \
#       --init-from RUN7/step_1200 --data CORPUS --out RUN8
base: default_stage7.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 8: translations weighted'
loss:
  translation: 20.0
  recon_object: 3.0
