# The short schedule that compares the Table 3 ablations on a 2-core CPU in about an hour
# (stage 1's data, seed and recipe, stages/stage01_reconstruction.yaml, in 700 steps
# instead of 4600; about 15 min per variant on one CPU thread). Not a substitute for the
# full schedule; see models/default/MODEL_CARD.md. The two geometric-loss ablations branch
# from this run at geo_start_step (scripts/ablations.sh; exact, see trainer.branch_run).
base: stages/stage01_reconstruction.yaml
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
