# Stage 1 of the shipped tokenizer (recipes/default.yaml), from scratch: L1 reconstruction
# with one learning-rate decay, the geometric terms only in the last 400 steps. The next
# stage starts from the step-4200 model, the last one before the geometric terms (they
# raised the reconstruction error and made the commitment term jump).
base: [../components/model.yaml, ../components/codebooks_512.yaml, ../components/losses.yaml,
       ../components/train.yaml, ../components/data.yaml, ../components/refine.yaml]
name: default
description: HOI-decomposed VQ-VAE with geometric losses (HOI Tokenizer, ours)
loss:
  geo_start_step: 4200       # reconstruction first, then the geometric terms (last 400 steps)
train:
  steps: 4600
  lr: 1.0e-3
  warmup_steps: 100
  decay_at: [0.8]            # x0.1 at step 3680
  val_every: 500
  keep_steps: [4200]         # also keep this step's model as <out>/step_4200/
