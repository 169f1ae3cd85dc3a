# A tiny model for smoke runs and tests (seconds per hundred steps).
base: stages/stage01_reconstruction.yaml
name: tiny
description: tiny smoke-test tokenizer
model: {width: 32, code_dim: 32, depth: 2, hand_codes: 64, object_codes: 64, joint_codes: 64,
        pointnet_dim: 64, num_points: 256}
loss: {geo_start_step: 0, geo_frames: 2, geo_object_points: 64, geo_hand_points: 64}
train: {steps: 20, batch_size: 8, warmup_steps: 2, val_every: 10, val_batches: 1,
        ckpt_every: 10, log_every: 5}
data:
  synthetic: {sequences: 8, frames: 96}
