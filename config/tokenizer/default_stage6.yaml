# Sixth stage of the default tokenizer (models/default/MODEL_CARD.md), session 7: the
# codebooks grow to 1024 codes each, refitted by k-means after a 300-step continuous
# warm-up (the recipe of codebooks1024_stage6.yaml with the fit on 4800 windows), from
# the stage-5 model (MODEL5):
#   hoigpt train tokenizer --config config/tokenizer/default_stage6.yaml \
#       --init-from MODEL5 --data CORPUS --out RUN6
base: codebooks1024_stage6.yaml
name: default
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 6: 1024-code codebooks'
train:
  fit_windows: 4800
  keep_steps: [900, 1200, 1350, 1500, 1650]
