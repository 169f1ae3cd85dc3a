"""The plan node's parameters: each one's default, description, range, read-only flag.

:data:`PARAMETERS` is the table the plan node declares its parameters from (and the
generator and captioner nodes take their shared entries from); :class:`Limits` holds
the values of the limit parameters that :mod:`.limits` checks each goal against.
Plain data, no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Dict, List, Mapping, Optional, Sequence

from ..core.errors import InvalidInput


@dataclass(frozen=True)
class ParamSpec:
    """One plan-node parameter: default, description, range, and whether it is read-only."""

    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    read_only: bool = True


PARAMETERS: Dict[str, ParamSpec] = {
    # --------------------------------------------------------------- behaviour
    "model_dir": ParamSpec("", "Model directory ('' = $HOIGPT_MODEL_DIR or the embedded "
                           "default); read once at start."),
    "verification_config": ParamSpec("", "Verification thresholds YAML ('' = "
                                     "config/verification.yaml); read once at start."),
    "default_hand": ParamSpec("allegro", "Robot hand used when a goal names none (a shipped "
                              "hand name).", read_only=False),
    "default_side": ParamSpec("right", "Hand side used when a goal names none: right, left "
                              "or both.", read_only=False),
    "rate_hz": ParamSpec(0.0, "Trajectory rate in Hz (0 = the plan's frame rate).", 0.0,
                         1000.0, read_only=False),
    "frame_id": ParamSpec("world", "Frame of published poses when the input header has "
                          "none.", read_only=False),
    "allowed_dirs": ParamSpec([], "Directories (besides the package share and config/) "
                              "under which goals may name hand YAMLs, URDFs and meshes."),
    "queue_length": ParamSpec(32, "Goals accepted at most at once (running + queued); a "
                              "goal beyond is rejected as QUEUE_FULL.", 1, 1000),
    "max_samples": ParamSpec(4, "Samples a text goal draws from the language model (seeds "
                             "seed, seed + 1, ...) until one passes the gate.", 1, 32,
                             read_only=False),
    "candidates": ParamSpec(4, "Sequences the language model draws (in one batch) for each "
                            "sample of a text goal; the one the gate is likeliest to pass (its "
                            "object held while it moves, then within a hand's reach) is "
                            "tried (1 = plain samples).", 1, 16, read_only=False),
    "prefetch_samples": ParamSpec(True, "Ask the generator for a text goal's next sample "
                                  "while the last one is retargeted and verified (over the "
                                  "action the two then run side by side; a sample no longer "
                                  "needed is canceled).", read_only=False),
    "hands": ParamSpec("prompt", "Which human hands a text goal's motion is generated with: "
                       "prompt (read from the text by the language model's hand-plan "
                       "reader), robot_side (only the goal's side, the hand the robot "
                       "replaces), left, right or both.", read_only=False),
    "screen_unsupported_s": ParamSpec(0.5, "A generated sample whose object moves for "
                                      "longer than this (s) with no hand labelled in "
                                      "contact is refused before retargeting, and the next "
                                      "one drawn (the gate allows 0.2 s on the robot; 0 "
                                      "turns the screen off).", 0.0, 60.0, read_only=False),
    "publish_wait_s": ParamSpec(0.0, "Before publishing a released plan on "
                                "joint_trajectory, wait up to this long (s) for a first "
                                "subscriber to match (the topic is volatile: a controller "
                                "that has not matched yet never receives the plan); 0 "
                                "publishes at once. The result's subscribers says how many "
                                "had matched.", 0.0, 10.0, read_only=False),
    "report_only_replays": ParamSpec(False, "Also run the replays whose checks are all "
                                     "report-only (the free replay: object tracking, drop), "
                                     "for their figures in the report; the verdict is the "
                                     "same without them, in about half the verifying time.",
                                     read_only=False),
    "generator": ParamSpec("in_process", "Where text goals are generated: in_process (this "
                           "node's runtime) or action (the generate_hoi action of a "
                           "hoigpt_generator node, possibly on another machine)."),
    "generator_action": ParamSpec("generate_hoi", "Action name of the generator (generator: "
                                  "action)."),
    "generator_timeout_s": ParamSpec(60.0, "Longest wait for one generation over the action "
                                     "(s), server discovery included.", 1.0, 3600.0),
    # ------------------------------------------------------------------ limits
    "max_frames": ParamSpec(1800, "Most frames in a goal's sequence.", 2, 100000),
    "max_duration_s": ParamSpec(60.0, "Longest sequence, (frames - 1) / fps and the last "
                                "time_from_start (s).", 0.1, 3600.0),
    "min_fps": ParamSpec(1.0, "Lowest sequence frame rate (Hz).", 0.1, 1000.0),
    "max_fps": ParamSpec(240.0, "Highest sequence frame rate (Hz).", 0.1, 1000.0),
    "max_sim_steps": ParamSpec(40000, "Most MuJoCo steps per replay ((settle + duration) / "
                               "timestep), checked on the goal and again on the retargeted "
                               "plan (time scaling can make it longer).", 100, 10000000),
    "max_string_length": ParamSpec(256, "Longest name string (robot_hand, side, object ids, "
                                   "frame_id, a caption).", 16, 65536),
    "max_text_length": ParamSpec(4096, "Longest goal text (characters).", 16, 1048576),
    "max_json_length": ParamSpec(65536, "Longest object_spec_json (characters).", 2,
                                 16777216),
    "max_json_depth": ParamSpec(16, "Deepest nesting of object_spec_json.", 1, 256),
    "max_captions": ParamSpec(16, "Most captions in a goal's sequence.", 0, 10000),
    "max_message_mb": ParamSpec(16.0, "Largest goal, estimated serialized size (MB).", 0.1,
                                1024.0),
    "max_goal_memory_mb": ParamSpec(1024.0, "Most memory one goal may need, estimated "
                                    "before work and watched during it (MB).", 16.0,
                                    65536.0),
    "max_file_bytes": ParamSpec(10 * 1024 * 1024, "Largest hand YAML, URDF or mesh a goal "
                                "may name (bytes).", 1024, 1024 * 1024 * 1024),
}


@dataclass(frozen=True)
class Limits:
    """The limit parameters' values (see :data:`PARAMETERS` for their meaning)."""

    max_frames: int = PARAMETERS["max_frames"].default
    max_duration_s: float = PARAMETERS["max_duration_s"].default
    min_fps: float = PARAMETERS["min_fps"].default
    max_fps: float = PARAMETERS["max_fps"].default
    max_sim_steps: int = PARAMETERS["max_sim_steps"].default
    max_string_length: int = PARAMETERS["max_string_length"].default
    max_text_length: int = PARAMETERS["max_text_length"].default
    max_json_length: int = PARAMETERS["max_json_length"].default
    max_json_depth: int = PARAMETERS["max_json_depth"].default
    max_captions: int = PARAMETERS["max_captions"].default
    max_message_mb: float = PARAMETERS["max_message_mb"].default
    max_goal_memory_mb: float = PARAMETERS["max_goal_memory_mb"].default
    max_file_bytes: int = PARAMETERS["max_file_bytes"].default

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> "Limits":
        """Build from parameter values (extra keys ignored); checks min_fps <= max_fps."""
        kwargs = {f.name: type(f.default)(values[f.name]) for f in fields(cls)
                  if f.name in values}
        limits = cls(**kwargs)
        if limits.min_fps > limits.max_fps:
            raise InvalidInput(f"min_fps ({limits.min_fps}) is above max_fps "
                               f"({limits.max_fps})", "min_fps")
        return limits


def parameter_names() -> List[str]:
    """Names of the limit parameters (the fields of :class:`Limits`)."""
    return [f.name for f in fields(Limits)]


def dirs_value(value: Optional[Sequence[str]]) -> List[str]:
    """``allowed_dirs`` as a list (an unset string-array parameter reads as None)."""
    return [str(v) for v in (value or []) if str(v)]


__all__ = ["ParamSpec", "PARAMETERS", "Limits", "parameter_names", "dirs_value"]
