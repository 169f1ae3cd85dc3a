# 1024-code hand and object codebooks, meant to be fitted by k-means to warmed-up latents
# (loss.quantize_start_step): a lower dead-code threshold keeps the small k-means clusters
# (at 1.0, ~40% of the hand codes were reset every step). With 1024 codes the hands
# reconstruct ~0.6 mm better than with 512; the object codebook's usage sits near 50%,
# so it does not grow further. The joint ablation keeps 512.
model:
  hand_codes: 1024
  object_codes: 1024
  joint_codes: 512
  ema_mu: 0.99
  reset_threshold: 0.2
