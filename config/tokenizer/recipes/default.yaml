# The shipped tokenizer (models/default/tokenizer) from scratch:
#   hoigpt train tokenizer --recipe default --out runs/recipe [--corpora DIR]
# Each stage trains its config from the previous stage's model (`--init-from`: weights,
# codebooks, normalisation; a new schedule from step 0), the first from scratch. A stage
# with `stop_at` runs its config's schedule only to that step: the next stage starts from
# that step's model. Rerunning the command resumes where it stopped. The last stage's
# run directory is the model; its total time is in models/default/MODEL_CARD.md.
format: hoigpt-tokenizer-recipe
version: 1
corpora:                     # made by `hoigpt data synth` under --corpora when missing
  corpus_train: {num: 1500, seed: 1}
  corpus_big: {num: 6000, seed: 1}   # its first 1500 sequences are corpus_train's
stages:
  - {name: stage01, config: ../stages/stage01_reconstruction.yaml, data: corpus_train,
     stop_at: 4200}
  - {name: stage02, config: ../stages/stage02_restart.yaml, data: corpus_train, stop_at: 3200}
  - {name: stage03a, config: ../stages/stage03a_keypoints.yaml, data: corpus_train,
     stop_at: 2000}
  - {name: stage03, config: ../stages/stage03_keypoints.yaml, data: corpus_train}
  - {name: stage04, config: ../stages/stage04_kmeans_codebooks.yaml, data: corpus_train}
  - {name: stage05, config: ../stages/stage05_kmeans_again.yaml, data: corpus_train}
  - {name: stage06, config: ../stages/stage06_codebooks1024.yaml, data: corpus_train}
  - {name: stage07, config: ../stages/stage07_wrist_rotation.yaml, data: corpus_train,
     stop_at: 1200}
  - {name: stage08, config: ../stages/stage08_translations.yaml, data: corpus_train,
     stop_at: 1200}
  - {name: stage09, config: ../stages/stage09_more_data.yaml, data: corpus_big, stop_at: 1200}
  - {name: stage10, config: ../stages/stage10_low_lr.yaml, data: corpus_big}
  - {name: stage11, config: ../stages/stage11_articulation.yaml, data: corpus_big}
