# Parameters of hoigpt_generator (node name hoigpt_generator): a ros__parameters file for
#   ros2 run hoigpt_ros hoigpt_generator --ros-args --params-file config/generator_node.yaml
# The values are the node's defaults (declared in hoigpt_ros/nodes/generator_limits.py,
# PARAMETERS, with these descriptions and ranges; test/unit/test_generator_limits.py keeps
# the two equal). read-only: set at start only (a peer cannot raise a limit at run time);
# dynamic: may change while it runs.
hoigpt_generator:
  ros__parameters:
    # Model directory ('' = $HOIGPT_MODEL_DIR or the embedded default); read once at
    # start. (read-only)
    model_dir: ""
    # Directories (besides the package share and config/) under which goals may name hand
    # YAMLs, URDFs and meshes. (read-only)
    # allowed_dirs: ["/path/to/my/meshes"]   (an empty list cannot be written here)
    # Goals accepted at most at once (running + queued); a goal beyond is rejected as
    # QUEUE_FULL. (read-only, range [1, 1000])
    queue_length: 32
    # Most frames in a goal's sequence. (read-only, range [2, 100000])
    max_frames: 1800
    # Lowest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    min_fps: 1.0
    # Highest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    max_fps: 240.0
    # Longest name string (robot_hand, side, object ids, frame_id, a caption). (read-only,
    # range [16, 65536])
    max_string_length: 256
    # Longest object_spec_json (characters). (read-only, range [2, 1.67772e+07])
    max_json_length: 65536
    # Deepest nesting of object_spec_json. (read-only, range [1, 256])
    max_json_depth: 16
    # Most captions in a goal's sequence. (read-only, range [0, 10000])
    max_captions: 16
    # Largest goal, estimated serialized size (MB). (read-only, range [0.1, 1024])
    max_message_mb: 16.0
    # Largest hand YAML, URDF or mesh a goal may name (bytes). (read-only, range [1024,
    # 1.07374e+09])
    max_file_bytes: 10485760
    # Language-model backend: auto (ONNX graphs when exported, else torch), onnx or torch;
    # read once at start. (read-only)
    language_backend: "auto"
    # Frame of the published sequences and markers (REP 103: x forward, y left, z up,
    # metres; the table at z = 0). (dynamic)
    frame_id: "world"
    # Directory where inline ObjectSpec meshes are written (PLY) so that results can name
    # them ('' = a temporary directory removed at exit); it is one of the file roots.
    # (read-only)
    mesh_dir: ""
    # Run one short generation at start, so the first goal pays no model loading (the node
    # is ready after it). (read-only)
    warmup: true
    # Sampling temperature of a goal that gives 0 (0 = greedy). (dynamic, range [0, 10])
    default_temperature: 1.0
    # Sequences drawn (in one batch) per returned one when a goal gives candidates 0; the
    # one the robot gate is likeliest to pass (its object held while it moves, then
    # within a hand's reach) is returned (1 = plain samples). (dynamic, range [1, 16])
    default_candidates: 4
    # Shortest time between two token feedback messages of generate_hoi (s). (dynamic,
    # range [0, 10])
    feedback_period_s: 0.1
    # Frames of a result drawn in hoi_markers (evenly spread, first and last included).
    # (dynamic, range [1, 100])
    marker_frames: 5
    # Largest object mesh drawn as a TRIANGLE_LIST; a bigger one is drawn as its bounding
    # box. (dynamic, range [0, 1e+07])
    max_marker_triangles: 20000
    # Longest goal text (characters; the language model reads at most 1000). (read-only,
    # range [16, 1000])
    max_text_length: 1000
    # Longest sequence a goal may ask for (duration) or give (frames - 1) / fps (s).
    # (read-only, range [0.1, 60])
    max_duration_s: 20.0
    # Most sequences one generate_hoi goal may ask for (num_samples). (read-only, range
    # [1, 16])
    max_samples: 4
    # Most candidates one generate_hoi goal may ask for per sample (num_samples x
    # candidates are drawn in one batch, at most 64). (read-only, range [1, 16])
    max_candidates: 8
    # Highest sampling temperature a goal may ask for. (read-only, range [0, 10])
    max_temperature: 2.0
    # Most vertices of an inline ObjectSpec mesh. (read-only, range [3, 1e+07])
    max_mesh_vertices: 100000
    # Most triangles of an inline ObjectSpec mesh. (read-only, range [1, 1e+07])
    max_mesh_triangles: 200000
