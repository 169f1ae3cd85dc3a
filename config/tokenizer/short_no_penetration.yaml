# Short-schedule twin of ablation_no_penetration.yaml (see short.yaml).
base: short.yaml
name: short_no_penetration
description: w/o penetration loss (short schedule)
loss:
  penetration: 0.0
