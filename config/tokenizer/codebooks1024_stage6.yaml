# Tried in session 6, not shipped (models/default/MODEL_CARD.md): a sixth stage after the
# default's stage 5 (MODEL5 = models/default/tokenizer):
#   hoigpt train tokenizer --config config/tokenizer/codebooks1024_stage6.yaml \
#       --init-from MODEL5 --data CORPUS --out RUN6
# In session 5, k-means codebooks of 1024 codes fitted to a continuous autoencoder's
# latents decoded at 10.4 mm against 11.9 mm with 512 (20 test sequences), so both
# codebooks grow to 1024 (sizes may change on --init-from when the warm-up refits them);
# the codebooks stop updating for the last 300 steps, so the decoders adapt to codes
# that no longer move.
base: default_stage5.yaml
name: codebooks1024
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), 1024-code codebooks, stage 6'
model:
  hand_codes: 1024
  object_codes: 1024
loss:
  quantize_start_step: 300
  codebook_freeze_step: 1500
train:
  steps: 1800
  decay_at: [0.75]           # x0.1 at step 1350
  val_every: 300
  keep_steps: [900, 1200, 1350, 1500, 1650]
