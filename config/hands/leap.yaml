# Robot hand retargeting config (schema: hoigpt_ros/robot/hands.py module docstring).
# name: hand name; urdf: {right, left} paths relative to this file; base_link: URDF root
# whose frame is the human wrist frame (x wrist->fingertips, y pinky->thumb on the right
# hand, palm facing -z); fingertips: links where fingertip error is measured;
# keypoint_links: human keypoint (MANO-order names, core.hand.KEYPOINT_NAMES) -> robot link;
# keypoint_weights: optional (default tips 1.0, others 0.02); scaling: robot/human size
# ratio applied to the human keypoints; low_pass_alpha: 0 < a <= 1 (1 = off);
# max_velocity: rad/s, min with the URDF limits; hold_joints: joints kept at a value;
# dex_retargeting: extra keys for dex-retargeting RetargetingConfig; default_method: the
# method used when none is asked for, by the default-method rule on the same-run
# `hoigpt bench retarget` (dls where it beats dex position and vector on both speed and
# fingertip error, else the lowest-error dex method).
name: leap
urdf:
  right: ../../sim/hands/leap_right.urdf
  left: ../../sim/hands/leap_left.urdf
base_link: palm_lower
fingertips: [if_tip, mf_tip, rf_tip, th_tip]
keypoint_links:
  index_tip: if_tip
  middle_tip: mf_tip
  ring_tip: rf_tip
  thumb_tip: th_tip
  index_pip: if_md
  middle_pip: mf_md
  ring_pip: rf_md
  thumb_ip: th_ds
scaling: 1.2
low_pass_alpha: 0.6
max_velocity: 8.0
finger_bases: {index_mcp: if_bs, middle_mcp: mf_bs, ring_mcp: rf_bs, thumb_cmc: th_mp}
# dls beat dex_position and dex_vector on speed and fingertip error (keypoint path).
default_method: dls
