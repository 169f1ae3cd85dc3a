# Seventh stage of the default tokenizer (models/default/MODEL_CARD.md), session 7: the
# wrist orientation weighted 5x in the reconstruction (loss.root_rotation), codebooks
# updating until step 1000, then frozen; from the stage-6 model (its last step):
#   hoigpt train tokenizer --config config/tokenizer/default_stage7.yaml \
#       --init-from RUN6 --data CORPUS --out RUN7
base: default_stage6.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 7: wrist rotation weighted'
loss:
  quantize_start_step: 0     # no warm-up or refit: the stage-6 codebooks go on
  root_rotation: 5.0
  codebook_freeze_step: 1000
train:
  steps: 1400
  lr: 2.0e-4
  warmup_steps: 50
  decay_at: [0.7]            # x0.1 at step 980
  val_every: 200
  keep_steps: [600, 800, 1000, 1200]
