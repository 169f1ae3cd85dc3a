# Ninth stage of the default tokenizer (models/default/MODEL_CARD.md), session 8: the
# stage-8 recipe on a 4x larger corpus (6000 sequences of seed 1, whose first 1500 are
# corpus_train's, its val and test splits included), from the stage-8 model that was
# the default (RUN8/step_1200), with the codebooks refitted by k-means on 9600 windows
# after a 300-step warm-up. On corpus_train the stage-8 model scored 8.1 mm MPJPE on
# training sequences and 10.6 / 11.2 mm on test / val ones: it had begun to fit its
# 1290 training sequences.
#   hoigpt data synth --out corpus_big --num 6000 --seed 1 --workers 2
#   hoigpt train tokenizer --config config/tokenizer/default_stage9.yaml \
#       --init-from RUN8/step_1200 --data corpus_big --out RUN9
base: default_stage8.yaml
description: 'HOI-decomposed VQ-VAE (HOI Tokenizer, ours), stage 9: 4x more data'
loss:
  quantize_start_step: 300   # continuous warm-up, then the k-means refit
  codebook_freeze_step: 1800
train:
  steps: 2400
  decay_at: [0.75]           # x0.1 at step 1800
  fit_windows: 9600
  keep_steps: [1200, 1600, 1800, 2000, 2200]
