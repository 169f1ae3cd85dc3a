# Parameters of the captioner node (node name hoigpt_captioner): a ros__parameters file for
#   ros2 run hoigpt_ros hoigpt_captioner --ros-args --params-file config/captioner_node.yaml
# The values are the node's defaults (declared in hoigpt_ros/nodes/captioner_node.py,
# PARAMETERS, with these descriptions and ranges; test/unit/test_captioner_config.py
# keeps the two equal). Every parameter is read once at start (read-only).
hoigpt_captioner:
  ros__parameters:
    # Model directory ('' = $HOIGPT_MODEL_DIR or the embedded default); read once at start.
    # (read-only)
    model_dir: ""
    # Library object the observed stream shows (its point cloud conditions the tokenizer;
    # distances use its shape); read once at start. (read-only)
    object_id: "box"
    # Object spec JSON of the observed object instead of object_id (procedural, or a mesh
    # under allowed_dirs); read once at start. (read-only)
    object_spec_json: ""
    # Frame of published segments. (read-only)
    frame_id: "world"
    # Directories (besides the package share and config/) under which object specs may name
    # meshes. (read-only)
    # allowed_dirs: ["/path/to/my/meshes"]   (an empty list cannot be written here)
    # Seconds of observed frames kept (what caption_hoi captions for an empty request); holds
    # max_segment_s + min_idle_s. (read-only, range [1, 600])
    window_s: 30.0
    # Shortest segment (s); a shorter piece joins the next one or is dropped before an idle
    # gap. (read-only, range [0.05, 60])
    min_segment_s: 0.5
    # Longest segment (s); a longer one is cut at its least active frame. (read-only, range
    # [0.5, 300])
    max_segment_s: 10.0
    # Stillness (s) that ends a segment. (read-only, range [0.05, 10])
    min_idle_s: 0.4
    # Wrist speed (m/s) below which a hand is still. (read-only, range [0.001, 10])
    hand_idle_speed: 0.04
    # Object speed (m/s) below which it is still. (read-only, range [0.001, 10])
    object_idle_speed: 0.02
    # Object rotation / articulation speed (rad/s) below which it is still. (read-only, range
    # [0.01, 100])
    object_idle_rotation: 0.3
    # Rise above its lowest height (m) at which the object counts as held. (read-only, range
    # [0.001, 1])
    lift_height_m: 0.02
    # Keypoint-to-surface distance (m) that counts as contact (besides the tracker's
    # in_contact). (read-only, range [0, 0.2])
    contact_distance_m: 0.01
    # Adam steps of the hand IK fit of keypoint hands. (read-only, range [0, 1000])
    fit_iterations: 60
    # How often the stream is segmented (s). (read-only, range [0.01, 10])
    segment_period_s: 0.25
    # A stream silent this long (s) is ended and its last segment captioned. (read-only, range
    # [0.1, 60])
    flush_after_s: 1.0
    # Most frames in a caption_hoi request's sequence. (read-only, range [2, 100000])
    max_frames: 1800
    # Longest sequence, (frames - 1) / fps and the last time_from_start (s). (read-only, range
    # [0.1, 3600])
    max_duration_s: 60.0
    # Lowest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    min_fps: 1.0
    # Highest sequence frame rate (Hz). (read-only, range [0.1, 1000])
    max_fps: 240.0
    # Longest name string (object ids, frame_id, a caption). (read-only, range [16, 65536])
    max_string_length: 256
    # Longest goal text (characters). (read-only, range [16, 1.04858e+06])
    max_text_length: 4096
    # Longest object_spec_json (characters). (read-only, range [2, 1.67772e+07])
    max_json_length: 65536
    # Deepest nesting of object_spec_json. (read-only, range [1, 256])
    max_json_depth: 16
    # Most captions in a request's sequence. (read-only, range [0, 10000])
    max_captions: 16
    # Largest caption_hoi request, estimated serialized size (MB). (read-only, range [0.1,
    # 1024])
    max_message_mb: 16.0
    # Largest mesh an object spec may name (bytes). (read-only, range [1024, 1.07374e+09])
    max_file_bytes: 10485760
