# Stage 2, from stage 1's step 4200: a warm restart at half stage 1's learning rate, then
# the geometric terms in the last 400 steps. The next stage starts from step 3200, before
# them: the geometric phase made every test column worse (MPJPE, interpenetration volume,
# penetration depth), because the contact terms pull hands towards an object they are
# already too close to at this reconstruction error.
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: HOI-decomposed VQ-VAE with geometric losses (HOI Tokenizer, ours), stage 2
loss:
  geo_start_step: 3200
train:
  steps: 3600
  lr: 5.0e-4
  warmup_steps: 100
  decay_at: [0.75]           # x0.1 at step 2700
  val_every: 500
  keep_steps: [3200]
