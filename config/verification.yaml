# MuJoCo verification gate (hoigpt_ros/robot/verification.py).
#
# A retargeted plan is replayed in MuJoCo twice:
#   scripted - the object follows the plan kinematically and hand contacts exert no
#              force (the hand is a "ghost" driven by its servos), so the contact
#              distances measure the plan itself: penetration, contact agreement,
#              self-collision.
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

checks:                        # threshold per check; null disables it
  object_penetration_max: 0.015      # m, scripted: deepest hand-object penetration <= this
  object_penetration_mean: 0.006     # m, scripted: mean depth over penetrating samples <= this
  penetration_frame_fraction: 0.3    # ratio, scripted: samples deeper than penetration_depth_m
  table_penetration_max: 0.01        # m, scripted: deepest hand-table penetration <= this
  self_penetration_max: 0.01         # m, scripted: deepest finger-finger penetration <= this
  contact_agreement: 0.6             # ratio, scripted: samples where sim contact == plan label
  unsupported_object: 0.2            # s, scripted: longest stretch the object is up/moving untouched
  object_position_error_max: 0.05    # m, free: object position vs the plan's track <= this
  object_rotation_error_max: 30.0    # deg, free: object rotation vs the plan's track <= this
  articulation_error_max: 0.35       # rad, free: articulation angle vs the plan <= this
  object_drop: 0.05                  # m, free: fall below the plan while the plan says held
  joint_limit_violation: 0.01        # rad, plan: largest excursion beyond a joint limit
  joint_velocity_ratio: 1.0          # ratio, plan: largest |velocity| / velocity limit

# Measured and reported with their thresholds, but never refuse a plan (see below).
report_only: [object_position_error_max, object_rotation_error_max, articulation_error_max,
              object_drop]
