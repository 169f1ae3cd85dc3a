# Tried in session 6, not shipped (models/default/MODEL_CARD.md): after
# codebooks1024_stage6.yaml, its recipe once more (a third warm-up and k-means refit, now on the
# latents of 4800 training windows, ~150k hand vectors for 1024 codes):
#   hoigpt train tokenizer --config config/tokenizer/codebooks1024_stage7.yaml \
#       --init-from RUN6 --data CORPUS --out RUN7
base: codebooks1024_stage6.yaml
name: codebooks1024
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), 1024-code codebooks, stage 7'
loss:
  quantize_start_step: 300
  codebook_freeze_step: 1250
train:
  steps: 1500
  decay_at: [0.75]           # x0.1 at step 1125
  fit_windows: 4800
  keep_steps: [1100, 1250, 1400]
