# Second stage of the default tokenizer (models/default/MODEL_CARD.md): a new schedule
# started from the step-4200 model of default.yaml (its last reconstruction-only state):
#   hoigpt train tokenizer --config config/tokenizer/default_stage2.yaml \
#       --init-from RUN/step_4200 --data CORPUS --out RUN2
# A warm restart at half the first stage's learning rate, then the geometric terms in
# the last 400 steps as in default.yaml.
base: default.yaml
name: default
description: HOI-decomposed VQ-VAE with geometric losses (HOI Tokenizer, ours), stage 2
loss:
  geo_start_step: 3200
train:
  steps: 3600
  lr: 5.0e-4
  warmup_steps: 100
  decay_at: [0.75]           # x0.1 at step 2700
  keep_steps: [3200]
