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
name: allegro
urdf:
  right: ../../sim/hands/allegro_right.urdf
  left: ../../sim/hands/allegro_left.urdf
base_link: palm
fingertips: [link_3.0_tip, link_7.0_tip, link_11.0_tip, link_15.0_tip]
keypoint_links:
  index_tip: link_3.0_tip
  middle_tip: link_7.0_tip
  ring_tip: link_11.0_tip
  thumb_tip: link_15.0_tip
  index_pip: link_2.0
  middle_pip: link_6.0
  ring_pip: link_10.0
  thumb_ip: link_15.0
scaling: 1.4
low_pass_alpha: 0.6
max_velocity: 6.0
finger_bases: {index_mcp: link_0.0, middle_mcp: link_4.0, ring_mcp: link_8.0,
               thumb_cmc: link_12.0}
# dls beat dex_position and dex_vector on speed and fingertip error (keypoint path).
default_method: dls
