# Eleventh stage of the default tokenizer (models/default/MODEL_CARD.md), session 8: the
# object's articulation column weighted 20x (loss.articulation; at 1 every model up to
# stage 10 decoded a constant angle of 0 for the opening lids and laptops, 3% of the
# corpus frames), with stages 9-10 in one run: 300 warm-up steps, k-means refit of both
# codebooks on 9600 windows, lr 2e-4, then x0.1 with the codebooks frozen from step 1200;
# from the stage-10 model, on the larger corpus:
#   hoigpt train tokenizer --config config/tokenizer/default_stage11.yaml \
#       --init-from RUN10 --data corpus_big --out RUN11
base: default_stage9.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 11: articulation weighted'
loss:
  articulation: 20.0
  codebook_freeze_step: 1200
train:
  steps: 2000
  decay_at: [0.6]            # x0.1 at step 1200
  keep_steps: [1200, 1400, 1600, 1800]
