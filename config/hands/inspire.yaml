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
# 6 actuated joints; intermediate = 1.06399 * proximal - 0.04545 (<mimic> in the URDF).
name: inspire
urdf:
  right: ../../sim/hands/inspire_right.urdf
  left: ../../sim/hands/inspire_left.urdf
base_link: hand_base_link
fingertips: [index_tip, middle_tip, ring_tip, pinky_tip, thumb_tip]
keypoint_links:
  index_tip: index_tip
  middle_tip: middle_tip
  ring_tip: ring_tip
  pinky_tip: pinky_tip
  thumb_tip: thumb_tip
  index_pip: index_intermediate
  middle_pip: middle_intermediate
  ring_pip: ring_intermediate
  pinky_pip: pinky_intermediate
  thumb_ip: thumb_distal
scaling: 0.9
low_pass_alpha: 0.6
max_velocity: 3.0
finger_bases: {index_mcp: index_proximal, middle_mcp: middle_proximal,
               ring_mcp: ring_proximal, pinky_mcp: pinky_proximal,
               thumb_cmc: thumb_proximal_base}
# dls beat dex_position and dex_vector on speed and fingertip error (keypoint path).
default_method: dls
