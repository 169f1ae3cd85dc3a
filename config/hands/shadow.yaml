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
# J1 follows J2 (<mimic> in the URDF, the tendon coupling split equally); the wrist
# joints are held at 0 because the wrist pose is a separate output of retargeting.
name: shadow
urdf:
  right: ../../sim/hands/shadow_right.urdf
  left: ../../sim/hands/shadow_left.urdf
base_link: forearm
fingertips: [fftip, mftip, rftip, lftip, thtip]
keypoint_links:
  index_tip: fftip
  middle_tip: mftip
  ring_tip: rftip
  pinky_tip: lftip
  thumb_tip: thtip
  index_pip: ffmiddle
  middle_pip: mfmiddle
  ring_pip: rfmiddle
  pinky_pip: lfmiddle
  thumb_ip: thdistal
scaling: 0.9
low_pass_alpha: 0.6
max_velocity: 2.0
hold_joints: {WRJ2: 0.0, WRJ1: 0.0}
finger_bases: {index_mcp: ffknuckle, middle_mcp: mfknuckle, ring_mcp: rfknuckle,
               pinky_mcp: lfknuckle, thumb_cmc: thbase}
# dls is faster but its fingertip error is not lower than dex_vector's (the 2 rad/s
# velocity bound clips its jumpier redundant-joint solution), so dex-retargeting stays.
default_method: dex_vector
