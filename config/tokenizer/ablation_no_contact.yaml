# Table 3 "w/o contact loss" (both contact terms, eq. 5 and 6); stage 1's recipe otherwise.
base: stages/stage01_reconstruction.yaml
name: ablation_no_contact
description: w/o contact losses
loss:
  contact_approach: 0.0
  contact_region: 0.0
