# Table 3 "w/o penetration loss"; stage 1's recipe otherwise.
base: stages/stage01_reconstruction.yaml
name: ablation_no_penetration
description: w/o penetration loss
loss:
  penetration: 0.0
