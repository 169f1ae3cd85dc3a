# The short-budget schedule used to compare the Table 3 ablations on a 2-core CPU in one
# session (same data, seed and steps for every variant). Not a substitute for the full
# default schedule; see models/default/MODEL_CARD.md.
base: default.yaml
name: short
description: HOI-decomposed VQ-VAE with geometric losses (short schedule)
loss:
  geo_start_step: 150
  # The weights the one-session ablation suite was run with (kept explicit so the suite
  # stays comparable when default.yaml changes).
  penetration: 0.1
  contact_approach: 0.1
  contact_region: 0.1
  translation: 1.0
train:
  steps: 400
  batch_size: 32
  warmup_steps: 50
  val_every: 200
  ckpt_every: 100
  log_every: 25
