"""What one ``ExecuteHOI`` goal may ask of the plan node, checked before any work (no rclpy).

The plan node declares every limit as a read-only parameter (:data:`PARAMETERS` of
:mod:`.plan_params`, with ranges and descriptions) and calls :func:`check_goal` from its
goal callback: sizes, strings, frame counts, frame rate, duration, the simulation steps
and the memory the goal would need, the hand and object it names (a library id, or an
inline mesh within the generator's ``max_mesh_vertices`` / ``max_mesh_triangles``
defaults, checked by the generator's own :func:`.generator_limits.check_object`), files
only under the configured roots.
A goal over a limit is rejected as ``INVALID_INPUT`` naming the field and the limit;
error texts quote at most :data:`MAX_QUOTE` characters of any input.
:func:`check_sequence` bounds the numbers of a converted sequence (positions, hand
scale and shape, articulation) so that extreme values are input errors, not runaway
simulations. Goals are read by attribute, so the checks run on real messages and on
plain stand-ins alike.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, fields
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..core.errors import UNKNOWN_HAND, UNKNOWN_OBJECT, HOIError, InvalidInput
from .file_roots import MESH_SUFFIXES, FileRoots, looks_like_path
# The parameter table and the limits' values, re-exported: ``lim.PARAMETERS``, ``lim.Limits``.
from .plan_params import PARAMETERS, Limits, ParamSpec, dirs_value, parameter_names

FRAME_ID = re.compile(r"[A-Za-z0-9_./:-]*")  # what a header.frame_id may hold
MAX_QUOTE = 64  # characters of an input value quoted in an error message
MAX_MESSAGE_CHARS = 400  # an error message (result, rejection, log line) is cut here
SIDES = ("right", "left", "both")
KEYPOINTS_PER_HAND = 21
MAX_POSITION_M = 10.0  # |x|, |y|, |z| of any wrist or object position
MAX_ANGLE_RAD = 4.0 * math.pi  # |articulation angle|
HAND_SCALE_RANGE = (0.5, 2.0)  # HandPose.scale (0 = 1.0)
MAX_SHAPE = 10.0  # |MANO beta|
OBJECT_SCALE_RANGE = (0.25, 4.0)  # ObjectSpec.scale (0 or 1 = as given)
SPEC_SCALE_RANGE = (1e-4, 1e4)  # object_spec_json "scale" (a mesh in mm needs 1e-3)
MAX_SPEC_NUMBER = 1e3  # |procedural parameter|
MAX_SPEC_PARAMS = 32
# Peak memory per goal, measured on the default hands (test/unit/test_plan_limits.py
# keeps the estimate above what a goal really takes): retargeting ~0.33 MB per frame,
# the replays ~1 KB per simulation step and mode, plus a fixed part.
MB_PER_FRAME = 0.4
MB_PER_SIM_STEP = 0.002
MB_FIXED = 50.0
BYTES_PER_FRAME = 700  # serialized HOIFrame without keypoints
BYTES_PER_KEYPOINT = 24


@dataclass(frozen=True)
class Catalogue:
    """What goals may name: shipped hands and library objects, and the defaults."""

    hands: Tuple[str, ...]
    objects: Tuple[str, ...]
    default_hand: str = "allegro"
    default_side: str = "right"


@dataclass(frozen=True)
class Simulation:
    """The gate's step grid (from the verification config)."""

    timestep_s: float = 0.002
    settle_time_s: float = 0.3


@dataclass(frozen=True)
class GoalSummary:
    """What :func:`check_goal` found: the work a goal asks for."""

    frames: int
    fps: float
    duration_s: float
    sim_steps: int
    memory_mb: float
    message_mb: float
    hand: str
    hand_path: Optional[str]
    side: str
    generate: bool
    obj: Any = None  # the goal's object (generator_limits.ObjectRequest), None: the sequence's


# ------------------------------------------------------------------- messages
def clip(text: Any, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to ``limit`` characters (with a note of how much was left out)."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... [{len(text) - limit} more characters]"


def shown(value: Any) -> str:
    """Quote a value for an error message: its repr, at most :data:`MAX_QUOTE` characters."""
    text = repr(value)
    return text if len(text) <= MAX_QUOTE else f"{text[:MAX_QUOTE]}... ({len(text)} chars)"


def _text(value: Any, field: str, limit: int, name: str) -> str:
    if not isinstance(value, str):
        raise InvalidInput(f"must be a string, got {type(value).__name__}", field)
    if len(value) > limit:
        raise InvalidInput(f"is {len(value)} characters long, more than {name} ({limit})",
                           field)
    return value


def _finite(value: Any, field: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"must be a number, got {shown(value)}", field) from None
    if not math.isfinite(number):
        raise InvalidInput(f"must be finite, got {number}", field)
    return number


# ----------------------------------------------------------------------- JSON
def json_depth(text: str) -> int:
    """Deepest ``[``/``{`` nesting of a JSON text (brackets inside strings ignored)."""
    depth = best = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth -= 1
    return best


def parse_json(text: str, field: str, limits: Limits) -> Any:
    """Parse a JSON text within the length and depth limits; errors name ``field``."""
    _text(text, field, limits.max_json_length, "max_json_length")
    depth = json_depth(text)
    if depth > limits.max_json_depth:
        raise InvalidInput(f"is nested {depth} deep, more than max_json_depth "
                           f"({limits.max_json_depth})", field)
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"is not valid JSON: {exc.msg} at character {exc.pos}",
                           field) from None


def _no_constant(name: str) -> float:
    raise json.JSONDecodeError(f"{name} is not a number", name, 0)


def _spec_number(value: Any, field: str, low: float = -MAX_SPEC_NUMBER,
                 high: float = MAX_SPEC_NUMBER) -> float:
    if isinstance(value, bool):
        raise InvalidInput(f"must be a number, got {shown(value)}", field)
    number = _finite(value, field)
    if not low <= number <= high:
        raise InvalidInput(f"must be in [{low:g}, {high:g}], got {number:g}", field)
    return number


def _spec_numbers(value: Any, field: str, low: float = -MAX_SPEC_NUMBER,
                  high: float = MAX_SPEC_NUMBER) -> None:
    if isinstance(value, (list, tuple)):
        if not 1 <= len(value) <= 3:
            raise InvalidInput("must be a number or a list of 1-3 numbers", field)
        for i, v in enumerate(value):
            _spec_number(v, f"{field}[{i}]", low, high)
    else:
        _spec_number(value, field, low, high)


def check_object_spec(spec: Any, field: str, limits: Limits, catalogue: Catalogue,
                      roots: FileRoots) -> Dict[str, Any]:
    """Check a parsed ``object_spec_json``; return it with a mesh path made real.

    Procedural specs need a library ``object_id`` and finite, bounded parameters; mesh
    specs a file under ``roots`` with a mesh suffix. Nothing is loaded here.
    """
    if not isinstance(spec, dict):
        raise InvalidInput(f"must be a JSON object, got {type(spec).__name__}", field)
    spec = dict(spec)
    kind = spec.get("kind", "procedural")
    if kind not in ("procedural", "mesh"):
        raise InvalidInput(f"kind must be 'procedural' or 'mesh', got {shown(kind)}", field)
    object_id = spec.get("object_id")
    if object_id is not None:
        _text(object_id, f"{field}.object_id", limits.max_string_length,
              "max_string_length")
    if kind == "procedural":
        if object_id not in catalogue.objects:
            raise HOIError(f"unknown object {shown(object_id)}", f"{field}.object_id",
                           UNKNOWN_OBJECT)
        params = spec.get("params", {})
        if not isinstance(params, dict) or len(params) > MAX_SPEC_PARAMS:
            raise InvalidInput(f"must be an object of at most {MAX_SPEC_PARAMS} numbers",
                               f"{field}.params")
        for key, value in params.items():
            _text(key, f"{field}.params", limits.max_string_length, "max_string_length")
            _spec_numbers(value, f"{field}.params.{clip(key, MAX_QUOTE)}")
        return spec
    path = spec.get("path")
    if not isinstance(path, str):
        raise InvalidInput("a mesh spec needs a 'path' string", f"{field}.path")
    spec["path"] = roots.resolve(path, f"{field}.path", MESH_SUFFIXES)
    if "scale" in spec:
        _spec_numbers(spec["scale"], f"{field}.scale", *SPEC_SCALE_RANGE)
    if not isinstance(spec.get("recenter", True), bool):
        raise InvalidInput("must be true or false", f"{field}.recenter")
    return spec


# ---------------------------------------------------------------------- goals
def estimate_sim_steps(frames: int, fps: float, sim: Simulation) -> int:
    """Count the MuJoCo steps of one replay of ``frames`` at ``fps`` (as the gate builds it)."""
    return replay_steps(max(frames - 1, 0) / fps, sim)


def replay_steps(duration_s: float, sim: Simulation) -> int:
    """Count the MuJoCo steps of one replay of a plan lasting ``duration_s``."""
    return int(math.ceil((sim.settle_time_s + duration_s) / sim.timestep_s)) + 1


def check_plan_steps(results: Any, limits: Limits, sim: Simulation) -> int:
    """Check the replay of a retargeted plan against ``max_sim_steps``; return its steps.

    The goal's own length was checked on arrival, but retargeting may slow a plan down
    for the hand's velocity limits (up to its time-scaling cap), so the replay the gate
    would run is checked again before it starts.
    """
    duration = max((float(r.time_from_start[-1]) for r in results.values()
                    if len(r.time_from_start)), default=0.0)
    steps = replay_steps(duration, sim)
    if steps > limits.max_sim_steps:
        slowed = max((r.time_scale for r in results.values()), default=1.0)
        raise InvalidInput(f"the retargeted plan lasts {duration:.1f} s (slowed x{slowed:.1f} "
                           f"for the hand's velocity limits): {steps} simulation steps per "
                           f"replay is over max_sim_steps ({limits.max_sim_steps})", "sequence")
    return steps


def estimate_memory_mb(frames: int, sim_steps: int) -> float:
    """Peak memory of planning one goal (MB), from the measured per-frame and per-step costs."""
    return MB_FIXED + MB_PER_FRAME * frames + MB_PER_SIM_STEP * sim_steps


def _over(value: float, limit: float, name: str, field: str, what: str) -> None:
    if value > limit:
        raise InvalidInput(f"{what} {value:g} is over {name} ({limit:g})", field)


def _check_strings(goal: Any, limits: Limits) -> None:
    names = limits.max_string_length
    _text(goal.robot_hand, "robot_hand", names, "max_string_length")
    _text(goal.side, "side", names, "max_string_length")
    _text(goal.text, "text", limits.max_text_length, "max_text_length")
    _text(goal.object.object_id, "object.object_id", names, "max_string_length")
    seq = goal.sequence
    _text(seq.object_id, "sequence.object_id", names, "max_string_length")
    frame_id = _text(seq.header.frame_id, "sequence.header.frame_id", names,
                     "max_string_length")
    if not FRAME_ID.fullmatch(frame_id):
        raise InvalidInput(f"must be a frame name (letters, digits, _ . / : -), got "
                           f"{shown(frame_id)}", "sequence.header.frame_id")
    _text(seq.object_spec_json, "sequence.object_spec_json", limits.max_json_length,
          "max_json_length")
    captions = list(seq.captions)
    if len(captions) > limits.max_captions:
        raise InvalidInput(f"{len(captions)} captions, more than max_captions "
                           f"({limits.max_captions})", "sequence.captions")
    for i, caption in enumerate(captions):
        _text(caption, f"sequence.captions[{i}]", limits.max_text_length, "max_text_length")


def _check_object(goal: Any, limits: Limits, catalogue: Catalogue) -> Optional[Any]:
    """Check ``goal.object``: a library id or an inline mesh (bounded), or neither.

    Returns the generator's ``ObjectRequest`` (the mesh as arrays), or None when the
    goal keeps its sequence's object.
    """
    # The generator's checks import this module: take them at call time.
    from .generator_limits import GeneratorLimits, check_object

    obj = goal.object
    if obj.object_id or len(obj.mesh.vertices) or len(obj.mesh.triangles):
        # The plan node's limits, with the generator's mesh bounds (max_mesh_vertices
        # 100000, max_mesh_triangles 200000) that it has no parameters of its own for.
        shared = {f.name: getattr(limits, f.name) for f in fields(Limits)}
        return check_object(obj, GeneratorLimits(**shared), catalogue)
    scale = _finite(obj.scale, "object.scale")
    if scale not in (0.0, 1.0):
        raise InvalidInput("scales a library object or a mesh: give object.object_id or "
                           "object.mesh with it", "object.scale")
    return None


def _check_hand(goal: Any, catalogue: Catalogue, roots: FileRoots) -> Tuple[str, Optional[str]]:
    hand = goal.robot_hand or catalogue.default_hand
    if hand in catalogue.hands:
        return hand, None
    if looks_like_path(hand):
        return hand, roots.resolve(hand, "robot_hand", (".yaml", ".yml"))
    raise HOIError(f"unknown robot hand {shown(hand)}; known: {', '.join(catalogue.hands)} "
                   "or a hand YAML under the allowed directories", "robot_hand", UNKNOWN_HAND)


def _check_frames(seq: Any, limits: Limits) -> Tuple[int, float, float]:
    frames = seq.frames
    n = len(frames)
    if n == 1:
        raise InvalidInput("has 1 frame; a plan needs at least 2", "sequence.frames")
    _over(n, limits.max_frames, "max_frames", "sequence.frames", "frame count")
    fps = _finite(seq.fps, "sequence.fps")
    if not limits.min_fps <= fps <= limits.max_fps:
        raise InvalidInput(f"must be in [min_fps, max_fps] = [{limits.min_fps:g}, "
                           f"{limits.max_fps:g}] Hz, got {fps:g}", "sequence.fps")
    duration = (n - 1) / fps
    _over(duration, limits.max_duration_s, "max_duration_s", "sequence",
          "duration (frames - 1) / fps (s)")
    for where in (frames[0], frames[-1]):
        stamp = where.time_from_start
        t = float(stamp.sec) + float(stamp.nanosec) * 1e-9
        if t < 0:
            raise InvalidInput(f"must be >= 0, got {t:g} s", "sequence.frames.time_from_start")
        _over(t, limits.max_duration_s, "max_duration_s", "sequence.frames.time_from_start",
              "time (s)")
    return n, fps, duration


def _message_mb(seq: Any) -> float:
    keypoints = 0
    for frame in seq.frames:
        for hand in (frame.left, frame.right):
            count = len(hand.keypoints)
            if count not in (0, KEYPOINTS_PER_HAND):
                raise InvalidInput(f"must hold 0 or {KEYPOINTS_PER_HAND} points, got {count}",
                                   "sequence.frames.keypoints")
            keypoints += count
    return (len(seq.frames) * BYTES_PER_FRAME + keypoints * BYTES_PER_KEYPOINT) / 1e6


def check_goal(goal: Any, limits: Limits, catalogue: Catalogue, roots: FileRoots,
               sim: Simulation = Simulation()) -> GoalSummary:
    """Check an ``ExecuteHOI`` goal against every limit before any work; return its size.

    Raises :class:`HOIError` (``INVALID_INPUT``, ``UNKNOWN_HAND``, ``UNKNOWN_OBJECT``)
    naming the field, and for a limit the parameter and its value.
    """
    _check_strings(goal, limits)
    side = goal.side or catalogue.default_side
    if side not in SIDES:
        raise InvalidInput(f"must be one of {', '.join(SIDES)}, got {shown(side)}", "side")
    obj = _check_object(goal, limits, catalogue)
    seq = goal.sequence
    if not seq.frames:
        if not goal.text.strip():
            raise InvalidInput("give a sequence with frames or a text to generate one",
                               "sequence.frames")
        hand, path = _check_hand(goal, catalogue, roots)
        return GoalSummary(0, 0.0, 0.0, 0, MB_FIXED, 0.0, hand, path, side, True, obj)
    n, fps, duration = _check_frames(seq, limits)
    message_mb = _message_mb(seq)
    _over(message_mb, limits.max_message_mb, "max_message_mb", "sequence",
          "estimated message size (MB)")
    steps = estimate_sim_steps(n, fps, sim)
    _over(steps, limits.max_sim_steps, "max_sim_steps", "sequence",
          "simulation steps per replay")
    memory = estimate_memory_mb(n, steps)
    _over(memory, limits.max_goal_memory_mb, "max_goal_memory_mb", "sequence",
          "estimated memory (MB)")
    if seq.object_spec_json:
        check_object_spec(parse_json(seq.object_spec_json, "sequence.object_spec_json",
                                     limits), "sequence.object_spec_json", limits,
                          catalogue, roots)
    elif seq.object_id and seq.object_id not in catalogue.objects \
            and not goal.object.object_id:
        raise HOIError(f"unknown object {shown(seq.object_id)} and no object_spec_json",
                       "sequence.object_id", UNKNOWN_OBJECT)
    hand, path = _check_hand(goal, catalogue, roots)
    return GoalSummary(n, fps, duration, steps, memory, message_mb, hand, path, side, False,
                       obj)


def check_sequence_message(seq: Any, limits: Limits, catalogue: Catalogue, roots: FileRoots,
                           field: str = "sequence") -> float:
    """Check a ``HOISequence`` message that comes alone (a service request); return its MB.

    Strings, frame count, rate and duration, the estimated size and the object
    (``object_spec_json`` under the file roots, else a library ``object_id``), as for a
    goal's sequence; errors name ``field`` and the limit.
    """
    _text(seq.object_id, f"{field}.object_id", limits.max_string_length,
          "max_string_length")
    _text(seq.header.frame_id, f"{field}.header.frame_id", limits.max_string_length,
          "max_string_length")
    if len(seq.captions) > limits.max_captions:
        raise InvalidInput(f"{len(seq.captions)} captions, more than max_captions "
                           f"({limits.max_captions})", f"{field}.captions")
    _check_frames(seq, limits)
    message_mb = _message_mb(seq)
    _over(message_mb, limits.max_message_mb, "max_message_mb", field,
          "estimated message size (MB)")
    if seq.object_spec_json:
        check_object_spec(parse_json(seq.object_spec_json, f"{field}.object_spec_json",
                                     limits), f"{field}.object_spec_json", limits,
                          catalogue, roots)
    elif seq.object_id and seq.object_id not in catalogue.objects:
        raise HOIError(f"unknown object {shown(seq.object_id)} and no object_spec_json",
                       f"{field}.object_id", UNKNOWN_OBJECT)
    return message_mb


# ------------------------------------------------------------------- sequences
def _bound(values: np.ndarray, limit: float, field: str, what: str) -> None:
    bad = np.abs(values) > limit
    if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        raise InvalidInput(f"{what} beyond +-{limit:g} at frame {frame}", field)


def check_sequence(seq: Any, field: str = "sequence") -> None:
    """Bound the numbers of a converted sequence (positions, scale, shape, articulation)."""
    for name in ("left", "right"):
        _bound(np.asarray(getattr(seq, name))[:, :3], MAX_POSITION_M,
               f"{field}.frames.{name}.wrist", "position (m)")
    obj = np.asarray(seq.object)
    _bound(obj[:, :3], MAX_POSITION_M, f"{field}.frames.object.pose", "position (m)")
    _bound(obj[:, 9], MAX_ANGLE_RAD, f"{field}.frames.object.articulation", "angle (rad)")
    for k, name in enumerate(("left", "right")):
        scale = float(np.asarray(seq.hand_scale)[k])
        if not HAND_SCALE_RANGE[0] <= scale <= HAND_SCALE_RANGE[1]:
            raise InvalidInput(f"must be 0 (= 1) or in [{HAND_SCALE_RANGE[0]}, "
                               f"{HAND_SCALE_RANGE[1]}], got {scale:g}",
                               f"{field}.frames[0].{name}.scale")
        shape = np.asarray(seq.hand_shape)[k]
        if not np.all(np.isfinite(shape)) or np.any(np.abs(shape) > MAX_SHAPE):
            raise InvalidInput(f"must be finite within +-{MAX_SHAPE:g}",
                               f"{field}.frames[0].{name}.shape")


def check_observation(obs: Any, field: str = "frame") -> None:
    """Bound an observed frame's positions (wrists, keypoints, object) to +-MAX_POSITION_M."""
    limit = MAX_POSITION_M
    for k, side in enumerate(("left", "right")):
        points = obs.keypoints[k]
        if points is not None and np.abs(points).max() > limit:
            raise InvalidInput(f"position (m) beyond +-{limit:g}", f"{field}.{side}.keypoints")
        if np.abs(getattr(obs, side)[:3]).max() > limit:
            raise InvalidInput(f"position (m) beyond +-{limit:g}", f"{field}.{side}.wrist")
    if np.abs(obs.object[:3]).max() > limit:
        raise InvalidInput(f"position (m) beyond +-{limit:g}", f"{field}.object.pose")
    if abs(obs.object[9]) > MAX_ANGLE_RAD:
        raise InvalidInput(f"angle (rad) beyond +-{MAX_ANGLE_RAD:g}",
                           f"{field}.object.articulation")


__all__ = ["PARAMETERS", "ParamSpec", "Limits", "Catalogue", "Simulation", "GoalSummary",
           "check_goal", "check_sequence", "check_sequence_message", "check_observation",
           "check_object_spec", "parse_json", "json_depth",
           "clip", "shown", "estimate_sim_steps", "check_plan_steps", "estimate_memory_mb",
           "parameter_names", "dirs_value"]
