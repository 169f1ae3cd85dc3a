# Decode-time contact refinement (hoigpt_ros/models/refine.py); it does not act in training.
refine:
  enabled: true              # the runtime refines every decode unless told otherwise
  iterations: 3              # push-out rounds per hand
  max_push_m: 0.03           # largest move of one hand in one round (m)
  vote_k: 8                  # nearest cloud samples that must agree a point is inside
