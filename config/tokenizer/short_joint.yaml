# Short-schedule twin of ablation_joint.yaml (see short.yaml).
base: short.yaml
name: short_joint
description: w/o HOI-decomposed VQ (one joint codebook) (short schedule)
model:
  architecture: joint
