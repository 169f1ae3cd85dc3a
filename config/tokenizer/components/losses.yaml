# The tokenizer objective L = L_tok + L_geo (HOIGPT eq. 3-8, hoigpt_ros/models/losses.py)
# at the weights stage 1 trains with; a stage sets when the geometric terms start
# (geo_start_step) and what it adds (keypoints, wrist / translation weights, articulation).
loss:
  recon_hand: 1.0
  recon_object: 1.0
  velocity: 0.5
  commit: 0.02
  # lambda, beta, gamma on cm-scale terms: kept small, because larger weights let the
  # geometric terms dominate the loss and degrade the hand reconstruction.
  penetration: 0.003         # lambda, on squared cm
  contact_approach: 0.003    # beta, on cm
  contact_region: 0.003      # gamma
  approach_threshold_m: 0.02 # phi
  contact_threshold_m: 0.005 # tau
  geo_frames: 4              # frames per window for the geometric terms
  geo_object_points: 256
  geo_hand_points: 256
  mask_prob: 0.1             # MAE-style zeroing of latent steps
  translation: 10.0          # weight of the translation columns (3 of 99 / 3 of 10)
  recon_loss: l1             # eq. 3; smooth-L1 (T2M-GPT) fits the translations more slowly
