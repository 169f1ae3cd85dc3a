# The hand-object-decomposed VQ-VAE of HOIGPT (sections 3.3-3.5), sized to train on a
# 2-core CPU (`hoigpt bench tokenizer --train-step`); the paper's model is width 512 with
# codebooks of 512 x 512. The codebook sizes are in codebooks_*.yaml.
model:
  architecture: decomposed   # decomposed | joint
  cross_condition: true      # hands decoded conditioned on the decoded object (eq. 2)
  width: 128
  depth: 3
  dilation_growth: 3
  down_t: 2                  # 2 -> 4x temporal down-sampling; 3 -> 8x
  code_dim: 128
  pointnet_dim: 256          # frozen PointNet with fixed random weights (the object condition)
  pointnet_seed: 0
  num_points: 1024
