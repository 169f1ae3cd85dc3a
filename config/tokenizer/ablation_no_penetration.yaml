# Table 3 "w/o penetration loss".
base: default.yaml
name: ablation_no_penetration
description: w/o penetration loss
loss:
  penetration: 0.0
