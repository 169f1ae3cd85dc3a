# The short-budget schedule used to compare the Table 3 ablations on a 2-core CPU in one
# session (same data, seed, steps and recipe as default.yaml, 700 steps instead of 5000;
# about 15 min per variant on one CPU thread). Not a substitute for the full schedule;
# see models/default/MODEL_CARD.md. The two geometric-loss ablations branch from this
# run at geo_start_step (scripts/ablations.sh; exact, see trainer.branch_run).
base: default.yaml
name: short
description: HOI-decomposed VQ-VAE with geometric losses (short schedule)
loss:
  geo_start_step: 550        # reconstruction first, then 150 steps with the geometric terms
train:
  steps: 700
  warmup_steps: 50
  decay_at: [0.8]
  val_every: 350
  ckpt_every: 50
  log_every: 25
