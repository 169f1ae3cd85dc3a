# MuJoCo verification gate (hoigpt_ros/robot/verification/).
#
# A retargeted plan is replayed in MuJoCo twice:
#   scripted - the object follows the plan kinematically and hand contacts exert no
#              force (the hand is a "ghost" driven by its servos); contact distances are
#              taken with the hand put exactly at the plan's base pose and joints (not the
#              weld/servo lag behind them), so they measure the plan itself: penetration
#              (MuJoCo contact depth, and the exact object SDF at probe spheres inside the
#              hand's collision geoms), contact agreement, self-collision.
#   free     - the object is a dynamic body that only the hand can move, so its drift
#              from the plan's object track measures whether the grasp really holds:
#              tracking error and drops.
# Joint-limit and velocity checks read the plan directly (no simulation).
#
# Units are SI (m, s, rad, kg) unless a key says otherwise. Unknown keys and wrong
# types are rejected when the file is loaded (InvalidInput naming the key).

simulation:
  timestep_s: 0.002            # physics step (s); implicitfast integrator, see sim/scenes/
  sample_rate_hz: 100.0        # contacts and poses are recorded at this rate (Hz)
  settle_time_s: 0.3           # the first frame is held this long before the plan starts (s)
  detection_margin_m: 0.01     # contacts closer than this are reported (m)
  contact_distance_m: 0.004    # hand-object distance that counts as contact (m)
  penetration_depth_m: 0.005   # a sample "penetrates" when its depth exceeds this (m)
  friction: 1.0                # sliding friction of table and object (hand uses 1.2x)
  weld_timeconst_s: 0.01       # time constant of the wrist-to-mocap weld (s)
  object_mass_kg: 0.0          # > 0 overrides the object library's mass (kg)
  support_lift_m: 0.005        # object lowest point this far above the table needs a hand (m)
  support_speed_mps: 0.03      # plan moves the object faster than this: needs a hand (m/s)
  support_angular_speed_rps: 0.5  # ... or turns it / its hinge faster than this (rad/s)

actuators:                     # finger position servos (all hands unless overridden)
  kp: 5.0                      # servo stiffness (N m / rad)
  damping: 0.1                 # joint damping (N m s / rad)
  armature: 0.001              # rotor inertia added to each joint (kg m^2)
  force_limit: 0.0             # servo torque limit (N m); 0 keeps the URDF effort limit

hands:                         # per-hand overrides of any 'actuators' key
  allegro: {kp: 8.0}
  leap: {kp: 4.0}
  shadow: {kp: 5.0}
  inspire: {kp: 5.0}

# Threshold per check; null disables it. Each line: unit, mode, what passes - and why.
checks:
  # m, scripted: deepest hand-object penetration; 15 mm is about one robot finger radius
  # (12 mm) plus contact slack - a finger driven through an object goes deeper.
  object_penetration_max: 0.015
  # m, scripted: mean depth over penetrating samples; firm contacts press a few mm, a
  # hand inside the object averages far more.
  object_penetration_mean: 0.006
  # ratio, scripted: share of samples deeper than penetration_depth_m; brief deep touches
  # at grasp onset are tolerated, sustained ones are not.
  penetration_frame_fraction: 0.3
  # m, scripted: deepest hand-table penetration; a real table stops the hand, 1 cm allows
  # for the fingertip pads pressing on a flat object lying on it.
  table_penetration_max: 0.01
  # m, scripted: deepest finger-finger penetration (rest-pose overlaps excluded); robot
  # fingers cannot pass through each other.
  self_penetration_max: 0.01
  # ratio, scripted: samples where simulated contact (< contact_distance_m) equals the
  # plan's label; a robot hand that never touches a held object fails.
  contact_agreement: 0.6
  # s, scripted: longest stretch with the object off the table or moving and no hand
  # within contact_distance_m; 0.2 s covers contact switching at hand-overs, a release
  # mid-air (the object left hanging) lasts until the end.
  unsupported_object: 0.2
  # m, free: object position vs the plan's track; REPORT-ONLY: primitive servo fingers do
  # not hold objects reliably (median 0.18 m on good corpus plans, bench_gate_corpus.py).
  object_position_error_max: 0.05
  # deg, free: object rotation vs the plan's track; REPORT-ONLY for the same reason.
  object_rotation_error_max: 30.0
  # rad, free: articulation angle vs the plan; REPORT-ONLY for the same reason.
  articulation_error_max: 0.35
  # m, free: fall below the plan while the plan says held; REPORT-ONLY (the free replay
  # drops most good grasps: median 0.15 m); mid-air releases are caught by
  # unsupported_object in the scripted replay instead.
  object_drop: 0.05
  # rad, plan: largest excursion beyond a joint limit; 0.01 rad absorbs rounding, a plan
  # outside its limits is physically impossible.
  joint_limit_violation: 0.01
  # ratio, plan: largest |velocity| / velocity limit; the retargeter bounds velocities at
  # 0.9 of the limit (retarget.VELOCITY_MARGIN), so 1.0 is the true limit with headroom.
  joint_velocity_ratio: 1.0

# Fidelity to the human plan (robot/verification/fidelity.py): the checks above judge
# whether the robot's motion is physically plausible, these whether it is the motion the
# plan asks for. Needs the hand YAML's fingertip map (a hand given as a bare URDF skips
# them, and the report says so). Each line: unit, what passes - and why.
fidelity:
  # m: mean distance of the robot fingertips from the retargeting targets (the human
  # fingertips as the world fit places them, or the YAML-scaled keypoints on the human
  # wrist, whichever the plan follows better). Passing corpus plans of the built-in hands
  # stay at 3-17 mm (19 plans per hand, corpus seed 7); 20 mm is the ceiling for a
  # released plan - beyond it the robot fingers are a finger width from the human ones.
  fingertip_error_mean: 0.02
  # m: mean distance of the robot base from the human wrist. The world fit moves the base
  # back by the robot's extra palm and finger length (10-63 mm on the built-in hands); a
  # base 10 cm or more off is somewhere the human hand never was.
  wrist_offset_mean: 0.1
  # m, contact frames only: for the fingertips the human has on the object, how much
  # farther from its surface the robot fingertip is (mean); the built-in hands' passing
  # plans stay under 20 mm, a grasp closing on air 5 cm off reads 50 mm.
  contact_tip_distance_mean: 0.03

# Measured and reported with their thresholds (marked "info"/"over"), never refusing a
# plan: the free-replay tracking checks, unreliable on good plans (see above).
report_only: [object_position_error_max, object_rotation_error_max, articulation_error_max,
              object_drop]
