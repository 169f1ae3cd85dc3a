# Parameters of plan_node (node name hoigpt_plan): a ros__parameters file for
#   ros2 run hoigpt_ros plan_node --ros-args --params-file config/plan_node.yaml
# and launch/sim.launch.py. The values are the node's defaults (declared in
# hoigpt_ros/nodes/limits.py, PARAMETERS, with these descriptions and ranges;
# test/unit/test_plan_config.py keeps the two equal). read-only: set at start only
# (a peer cannot raise a limit at run time); dynamic: may change while it runs.
hoigpt_plan:
  ros__parameters:
    # Model directory ('' = $HOIGPT_MODEL_DIR or the embedded default); read once at
    # start. (read-only)
    model_dir: ""
    # Verification thresholds YAML ('' = config/verification.yaml); read once at start.
    # (read-only)
    verification_config: ""
    # Robot hand used when a goal names none (a shipped hand name). (dynamic)
    default_hand: "allegro"
    # Hand side used when a goal names none: right, left or both. (dynamic)
    default_side: "right"
    # Trajectory rate in Hz (0 = the plan's frame rate). (dynamic, range [0, 1000])
    rate_hz: 0.0
    # Frame of published poses when the input header has none. (dynamic)
    frame_id: "world"
    # Directories (besides the package share and config/) under which goals may name hand
    # YAMLs, URDFs and meshes. (read-only)
    # allowed_dirs: ["/path/to/my/hands"]   (an empty list cannot be written here)
    # Goals accepted at most at once (running + queued); a goal beyond is rejected as
    # QUEUE_FULL. (read-only, range [1, 1000])
    queue_length: 32
    # Samples a text goal draws from the language model (seeds seed, seed + 1, ...) until
    # one passes the gate. (dynamic, range [1, 32])
    max_samples: 4
    # Sequences the language model draws (in one batch) for each sample of a text goal;
    # the one the gate is likeliest to pass (its object held while it moves, then within
    # a hand's reach) is tried (1 = plain samples). (dynamic, range [1, 16])
    candidates: 4
    # Ask the generator for a text goal's next sample while the last one is retargeted
    # and verified (over the action the two then run side by side; a sample no longer
    # needed is canceled). (dynamic)
    prefetch_samples: true
    # Which human hands a text goal's motion is generated with: prompt (read from the text
    # by the language model's hand-plan reader), robot_side (only the goal's side, the
    # hand the robot replaces), left, right or both. (dynamic)
    hands: prompt
    # A generated sample whose object moves for longer than this (s) with no hand labelled
    # in contact is refused before retargeting, and the next one drawn (the gate allows
    # 0.2 s on the robot; 0 turns the screen off). (dynamic, range [0, 60])
    screen_unsupported_s: 0.5
    # Before publishing a released plan on joint_trajectory, wait up to this long (s) for
    # a first subscriber to match (the topic is volatile: a controller that has not
    # matched yet never receives the plan); 0 publishes at once. The result's subscribers
    # says how many had matched. (dynamic, range [0, 10])
    publish_wait_s: 0.0
    # Also run the replays whose checks are all report-only (the free replay: object
    # tracking, drop), for their figures in the report; the verdict is the same without
    # them, in about half the verifying time. (dynamic)
    report_only_replays: false
    # Where text goals are generated: in_process (this node's runtime) or action (the
    # generate_hoi action of a hoigpt_generator node, possibly on another machine).
    # (read-only)
    generator: "in_process"
    # Action name of the generator (generator: action). (read-only)
    generator_action: "generate_hoi"
    # Longest wait for one generation over the action (s), server discovery included.
    # (read-only, range [1, 3600])
    generator_timeout_s: 60.0
    # Most frames in a goal's sequence. (read-only, range [2, 100000])
    max_frames: 1800
    # Longest sequence, (frames - 1) / fps and the last time_from_start (s). (read-only,
    # range [0.1, 3600])
    max_duration_s: 60.0
    # Lowest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    min_fps: 1.0
    # Highest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    max_fps: 240.0
    # Most MuJoCo steps per replay ((settle + duration) / timestep), checked on the goal
    # and again on the retargeted plan (time scaling can make it longer). (read-only,
    # range [100, 1e+07])
    max_sim_steps: 40000
    # Longest name string (robot_hand, side, object ids, frame_id, a caption). (read-only,
    # range [16, 65536])
    max_string_length: 256
    # Longest goal text (characters). (read-only, range [16, 1.04858e+06])
    max_text_length: 4096
    # Longest object_spec_json (characters). (read-only, range [2, 1.67772e+07])
    max_json_length: 65536
    # Deepest nesting of object_spec_json. (read-only, range [1, 256])
    max_json_depth: 16
    # Most captions in a goal's sequence. (read-only, range [0, 10000])
    max_captions: 16
    # Largest goal, estimated serialized size (MB). (read-only, range [0.1, 1024])
    max_message_mb: 16.0
    # Most memory one goal may need, estimated before work and watched during it (MB).
    # (read-only, range [16, 65536])
    max_goal_memory_mb: 1024.0
    # Largest hand YAML, URDF or mesh a goal may name (bytes). (read-only, range [1024,
    # 1.07374e+09])
    max_file_bytes: 10485760
