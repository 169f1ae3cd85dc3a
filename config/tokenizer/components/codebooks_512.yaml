# 512-code codebooks (hand: one shared by both hands; object; the joint ablation's one),
# updated by EMA; a code used by fewer than reset_threshold vectors per step is reset
# from the batch.
model:
  hand_codes: 512
  object_codes: 512
  joint_codes: 512
  ema_mu: 0.99
  reset_threshold: 1.0
