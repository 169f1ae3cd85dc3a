# Eleventh stage of the default tokenizer (models/default/MODEL_CARD.md), session 8: a
# squared-error term on the object's articulation angle (loss.articulation; under the L1
# term alone every model up to stage 10 decoded a closed lid or laptop for every frame,
# and 3% of the corpus frames are open), trained like stages 9-10 in one shorter run:
# 300 warm-up steps, k-means refit of both codebooks on 9600 windows, lr 2e-4, then x0.1
# with the codebooks frozen from step 900; from the stage-10 model, on the larger corpus:
#   hoigpt train tokenizer --config config/tokenizer/default_stage11.yaml \
#       --init-from RUN10 --data corpus_big --out RUN11
base: default_stage9.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 11: articulation term'
loss:
  articulation: 1.0
  codebook_freeze_step: 900
train:
  steps: 1500
  decay_at: [0.6]            # x0.1 at step 900
  keep_steps: [900, 1100, 1300, 1400]
