# Table 3 "w/o HOI-decomposed VQ": one encoder and one codebook over the whole 208-d frame
# (stage 1's recipe otherwise).
base: stages/stage01_reconstruction.yaml
name: ablation_joint
description: w/o HOI-decomposed VQ (one joint codebook)
model:
  architecture: joint
