"""What one generator request may ask, checked before any work (no rclpy, no model).

The generator node (:mod:`.generator_node`) declares :data:`PARAMETERS` (the plan
node's shared limits from :mod:`.limits`, some with other defaults, plus its own) and
calls these checks from its goal callbacks and its ``caption_hoi`` service:

* :func:`check_generate` (``GenerateHOI``): text non-empty and at most
  ``max_text_length``, the object a library id or an inline mesh of at most
  ``max_mesh_vertices`` / ``max_mesh_triangles`` (finite, indices in range), duration 0
  or in [:data:`MIN_DURATION_S`, ``max_duration_s``] (with 0, the same for a duration
  the text states: field ``text``), ``num_samples`` at most
  ``max_samples``, ``candidates`` at most ``max_candidates``, temperature finite in
  [0, ``max_temperature``];
* :func:`check_complete` (``CompleteHOI``) and :func:`check_caption` (``CaptionHOI``):
  the sequence's strings, frames, rate, size and object (a mesh ``object_spec_json``
  only under the file roots), then its converted numbers (:func:`.limits.check_sequence`).

Every failure is an :class:`~hoigpt_ros.core.errors.HOIError` (``INVALID_INPUT`` or
``UNKNOWN_OBJECT``) naming the field and, for a limit, the parameter.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from ..core.errors import UNKNOWN_OBJECT, HOIError, InvalidInput
from ..models.lm.durations import duration_in_text
from ..models.lm.hand_plan import PLANS as HAND_PLANS
from . import limits as lim
from .file_roots import FileRoots

MIN_DURATION_S = 0.1  # a positive duration shorter than this is an input error
COMPLETION_MODES = ("predict", "interpolate", "hands")  # CompleteHOI.MODE_* in order
# Names taken from the plan node's parameters with their meaning unchanged.
SHARED = ("model_dir", "allowed_dirs", "queue_length", "max_frames", "min_fps", "max_fps",
          "max_string_length", "max_json_length", "max_json_depth", "max_captions",
          "max_message_mb", "max_file_bytes")
P = lim.ParamSpec

PARAMETERS: Dict[str, lim.ParamSpec] = {
    **{name: lim.PARAMETERS[name] for name in SHARED},
    "language_backend": P("auto", "Language-model backend: auto (ONNX graphs when exported, "
                          "else torch), onnx or torch; read once at start."),
    "frame_id": P("world", "Frame of the published sequences and markers (REP 103: x "
                  "forward, y left, z up, metres; the table at z = 0).", read_only=False),
    "mesh_dir": P("", "Directory where inline ObjectSpec meshes are written (PLY) so that "
                  "results can name them ('' = a temporary directory removed at exit); "
                  "it is one of the file roots."),
    "warmup": P(True, "Run one short generation at start, so the first goal pays no model "
                "loading (the node is ready after it)."),
    "default_temperature": P(1.0, "Sampling temperature of a goal that gives 0 (0 = "
                             "greedy).", 0.0, 10.0, read_only=False),
    "default_candidates": P(4, "Sequences drawn (in one batch) per returned one when a goal "
                            "gives candidates 0; the one the robot gate is likeliest to pass "
                            "(its object held while it moves, then within a hand's reach) is "
                            "returned (1 = plain samples).", 1, 16, read_only=False),
    "feedback_period_s": P(0.1, "Shortest time between two token feedback messages of "
                           "generate_hoi (s).", 0.0, 10.0, read_only=False),
    "marker_frames": P(5, "Frames of a result drawn in hoi_markers (evenly spread, first "
                       "and last included).", 1, 100, read_only=False),
    "max_marker_triangles": P(20000, "Largest object mesh drawn as a TRIANGLE_LIST; a "
                              "bigger one is drawn as its bounding box.", 0, 10000000,
                              read_only=False),
    # ------------------------------------------------------------------ limits
    "max_text_length": replace(lim.PARAMETERS["max_text_length"], default=1000,
                               high=1000,
                               description="Longest goal text (characters; the language "
                               "model reads at most 1000)."),
    "max_duration_s": P(20.0, "Longest sequence a goal may ask for (duration) or give "
                        "(frames - 1) / fps (s).", MIN_DURATION_S, 60.0),
    "max_samples": P(4, "Most sequences one generate_hoi goal may ask for (num_samples).",
                     1, 16),
    "max_candidates": P(8, "Most candidates one generate_hoi goal may ask for per sample "
                        "(num_samples x candidates are drawn in one batch, at most 64).", 1,
                        16),
    "max_temperature": P(2.0, "Highest sampling temperature a goal may ask for.", 0.0,
                         10.0),
    "max_mesh_vertices": P(100000, "Most vertices of an inline ObjectSpec mesh.", 3,
                           10000000),
    "max_mesh_triangles": P(200000, "Most triangles of an inline ObjectSpec mesh.", 1,
                            10000000),
}


@dataclass(frozen=True)
class GeneratorLimits(lim.Limits):
    """The limit parameters' values (see :data:`PARAMETERS`)."""

    max_text_length: int = PARAMETERS["max_text_length"].default
    max_duration_s: float = PARAMETERS["max_duration_s"].default
    max_samples: int = PARAMETERS["max_samples"].default
    max_candidates: int = PARAMETERS["max_candidates"].default
    max_temperature: float = PARAMETERS["max_temperature"].default
    max_mesh_vertices: int = PARAMETERS["max_mesh_vertices"].default
    max_mesh_triangles: int = PARAMETERS["max_mesh_triangles"].default
    max_complete_frames: int = 0  # from the model at start (0 = not bounded here)

    def shown(self) -> Dict[str, Any]:
        """Return the limits that are parameters (for the status topic)."""
        return {k: v for k, v in vars(self).items() if k in PARAMETERS}


@dataclass(frozen=True)
class ObjectRequest:
    """The object of a generate goal: a library id, or an inline mesh's arrays."""

    object_id: str
    vertices: Optional[np.ndarray] = None  # (V, 3) float64
    triangles: Optional[np.ndarray] = None  # (F, 3) int64
    scale: float = 1.0


@dataclass(frozen=True)
class GenerateRequest:
    """A checked ``GenerateHOI`` goal, in the facade's terms."""

    text: str
    obj: ObjectRequest
    duration: Optional[float]  # None: the model decides
    num_samples: int
    seed: int
    temperature: float
    candidates: int = 1  # drawn per returned sequence
    hands: Optional[str] = None  # left / right / both; None: read from the text


@dataclass(frozen=True)
class CompleteRequest:
    """A checked ``CompleteHOI`` goal."""

    sequence: Any  # core HOISequence
    mode: str
    text: str
    seed: int


# ----------------------------------------------------------------- numbers
def _number(value: Any, field: str, low: float, high: float, name: str) -> float:
    number = lim._finite(value, field)
    if not low <= number <= high:
        raise InvalidInput(f"must be in [{low:g}, {high:g}] ({name}), got {number:g}", field)
    return number


def check_duration(value: Any, limits: GeneratorLimits, field: str = "duration"
                   ) -> Optional[float]:
    """Return a duration in seconds, None for 0 (the model decides)."""
    seconds = lim._finite(value, field)
    if seconds == 0.0:
        return None
    return _number(seconds, field, MIN_DURATION_S, limits.max_duration_s, "max_duration_s")


def check_temperature(value: Any, limits: GeneratorLimits, default: float) -> float:
    """Return the sampling temperature (``default`` for 0)."""
    number = _number(value, "temperature", 0.0, limits.max_temperature, "max_temperature")
    return float(default) if number == 0.0 else number


def check_num_samples(value: Any, limits: GeneratorLimits) -> int:
    """Return the number of samples (1 for 0)."""
    count = int(value) or 1
    if count > limits.max_samples:
        raise InvalidInput(f"{count} samples, more than max_samples ({limits.max_samples})",
                           "num_samples")
    return count


def check_candidates(value: Any, limits: GeneratorLimits, default: int = 1) -> int:
    """Return the candidates per sample (``default`` for 0)."""
    count = int(value) or int(default)
    if count > limits.max_candidates:
        raise InvalidInput(f"{count} candidates, more than max_candidates "
                           f"({limits.max_candidates})", "candidates")
    return count


def check_hands(value: Any) -> Optional[str]:
    """Return the stated acting hands ("left", "right", "both"), None for ""."""
    if not isinstance(value, str):
        raise InvalidInput(f"must be a string, got {type(value).__name__}", "hands")
    if not value:
        return None
    if value not in HAND_PLANS:
        raise InvalidInput(f"must be one of {', '.join(HAND_PLANS)} or empty, got "
                           f"{lim.shown(value)}", "hands")
    return value


def check_text(value: Any, limits: GeneratorLimits, field: str = "text",
               allow_empty: bool = False) -> str:
    """Return a prompt, whitespace-normalised, within ``max_text_length``."""
    text = " ".join(lim._text(value, field, limits.max_text_length,
                              "max_text_length").split())
    if not text and not allow_empty:
        raise InvalidInput("is empty: describe the interaction", field)
    return text


# ------------------------------------------------------------------ objects
def mesh_arrays(mesh: Any, limits: GeneratorLimits, field: str = "object.mesh"
                ) -> Tuple[np.ndarray, np.ndarray]:
    """Return a ``shape_msgs/Mesh`` as (V, 3) vertices and (F, 3) triangles, checked.

    The counts are checked before anything is converted, so a huge mesh costs nothing.
    """
    nv, nf = len(mesh.vertices), len(mesh.triangles)
    if nf == 0 or nv < 3:
        raise InvalidInput(f"has {nv} vertices and {nf} triangles; a mesh needs at least "
                           "3 and 1", field)
    if nv > limits.max_mesh_vertices:
        raise InvalidInput(f"has {nv} vertices, more than max_mesh_vertices "
                           f"({limits.max_mesh_vertices})", f"{field}.vertices")
    if nf > limits.max_mesh_triangles:
        raise InvalidInput(f"has {nf} triangles, more than max_mesh_triangles "
                           f"({limits.max_mesh_triangles})", f"{field}.triangles")
    vertices = np.array([(p.x, p.y, p.z) for p in mesh.vertices], dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        raise InvalidInput("must be finite", f"{field}.vertices")
    lim._bound(vertices, lim.MAX_POSITION_M, f"{field}.vertices", "coordinate (m)")
    triangles = np.array([tuple(t.vertex_indices) for t in mesh.triangles], dtype=np.int64)
    if triangles.min() < 0 or triangles.max() >= nv:
        raise InvalidInput(f"vertex indices must be in [0, {nv - 1}]", f"{field}.triangles")
    return vertices, triangles


def check_object(obj: Any, limits: GeneratorLimits, catalogue: lim.Catalogue
                 ) -> ObjectRequest:
    """Check an ``ObjectSpec``: exactly one of a library id and a mesh, a bounded scale."""
    object_id = lim._text(obj.object_id, "object.object_id", limits.max_string_length,
                          "max_string_length")
    scale = lim._finite(obj.scale, "object.scale")
    low, high = lim.OBJECT_SCALE_RANGE
    if scale not in (0.0, 1.0) and not low <= scale <= high:
        raise InvalidInput(f"must be 0 or 1 (as given) or in [{low}, {high}], got "
                           f"{scale:g}", "object.scale")
    scale = scale or 1.0
    has_mesh = bool(len(obj.mesh.vertices) or len(obj.mesh.triangles))
    if object_id and has_mesh:
        raise InvalidInput("give object.object_id or object.mesh, not both", "object")
    if has_mesh:
        vertices, triangles = mesh_arrays(obj.mesh, limits)
        return ObjectRequest("", vertices, triangles, scale)
    if not object_id:
        raise HOIError("name the object: a library id (list_objects) or a mesh",
                       "object.object_id", UNKNOWN_OBJECT)
    if object_id not in catalogue.objects:
        raise HOIError(f"unknown object {lim.shown(object_id)}; known: "
                       f"{', '.join(catalogue.objects)}", "object.object_id", UNKNOWN_OBJECT)
    return ObjectRequest(object_id, scale=scale)


def check_generate(goal: Any, limits: GeneratorLimits, catalogue: lim.Catalogue,
                   default_temperature: float = 1.0, default_candidates: int = 1
                   ) -> GenerateRequest:
    """Check a ``GenerateHOI`` goal against every limit; return it in the facade's terms."""
    text = check_text(goal.text, limits)
    obj = check_object(goal.object, limits, catalogue)
    duration = check_duration(goal.duration, limits)
    if duration is None:  # the runtime reads a duration the text states: bound it here
        stated = duration_in_text(text)
        if stated is not None and not MIN_DURATION_S <= stated <= limits.max_duration_s:
            raise InvalidInput(f"asks for {stated:g} s; a duration is in [{MIN_DURATION_S:g}, "
                               f"{limits.max_duration_s:g}] s (max_duration_s)", "text")
    return GenerateRequest(text, obj, duration,
                           check_num_samples(goal.num_samples, limits), int(goal.seed),
                           check_temperature(goal.temperature, limits, default_temperature),
                           check_candidates(goal.candidates, limits, default_candidates),
                           check_hands(goal.hands))


# ---------------------------------------------------------------- sequences
def check_sequence_msg(msg: Any, limits: GeneratorLimits, catalogue: lim.Catalogue,
                       roots: FileRoots, field: str) -> Any:
    """Check a ``hoigpt_msgs/HOISequence`` and return it as a core sequence.

    A mesh ``object_spec_json`` must name a file under ``roots``; a sequence without a
    spec must name a library object.
    """
    from . import conversions as conv

    if not msg.frames:
        raise InvalidInput("has no frames", f"{field}.frames")
    lim.check_sequence_message(msg, limits, catalogue, roots, field)
    for i, caption in enumerate(msg.captions):
        lim._text(caption, f"{field}.captions[{i}]", limits.max_text_length,
                  "max_text_length")
    spec = None
    if msg.object_spec_json:  # checked above; again for the real path of a mesh
        spec = lim.check_object_spec(json.loads(msg.object_spec_json),
                                     f"{field}.object_spec_json", limits, catalogue, roots)
    seq = conv.msg_to_sequence(msg, field)
    lim.check_sequence(seq, field)
    if spec is not None:
        seq.meta["object_spec"] = spec  # the mesh path made real
    return seq


def check_complete(goal: Any, limits: GeneratorLimits, catalogue: lim.Catalogue,
                   roots: FileRoots, known_frames: Optional[Callable[[int, str], Any]] = None
                   ) -> CompleteRequest:
    """Check a ``CompleteHOI`` goal; the result keeps the partial sequence's length.

    ``known_frames(num_frames, mode)`` gives the frames the model keeps for a mode; a
    ``frame_known`` that asks for others is refused (the model cannot honour it).
    """
    if goal.mode >= len(COMPLETION_MODES):
        raise InvalidInput(f"must be 0 (predict), 1 (interpolate) or 2 (hands), got "
                           f"{goal.mode}", "mode")
    text = check_text(goal.text, limits, allow_empty=True)
    seq = check_sequence_msg(goal.partial, limits, catalogue, roots, "partial")
    if len(goal.frame_known) not in (0, seq.num_frames):
        raise InvalidInput(f"must be empty or hold one flag per frame ({seq.num_frames}), "
                           f"got {len(goal.frame_known)}", "frame_known")
    mode = COMPLETION_MODES[goal.mode]
    if len(goal.frame_known) and known_frames is not None:
        _check_frame_known(list(goal.frame_known), known_frames(seq.num_frames, mode), mode)
    wanted = check_duration(goal.duration, limits)
    if wanted is not None and not math.isclose(wanted, seq.num_frames / seq.fps,
                                               abs_tol=1.0 / seq.fps):
        raise InvalidInput(f"must be 0 or the partial sequence's length "
                           f"({seq.num_frames / seq.fps:g} s): completion keeps it, got "
                           f"{wanted:g}", "duration")
    if limits.max_complete_frames and seq.num_frames > limits.max_complete_frames:
        raise InvalidInput(f"has {seq.num_frames} frames; the language model completes at "
                           f"most {limits.max_complete_frames}", "partial.frames")
    return CompleteRequest(seq, mode, text, int(goal.seed))


def _check_frame_known(given: List[bool], kept: Any, mode: str) -> None:
    """Refuse a ``frame_known`` other than the frames the model keeps for ``mode``."""
    kept = [bool(k) for k in kept]
    if given == kept:
        return
    if not any(kept):
        raise InvalidInput(f"must be empty for {mode}: it keeps the object's motion and makes "
                           "every frame's hands", "frame_known")
    runs = _runs(kept)
    raise InvalidInput(f"{mode} keeps frames {runs} of {len(kept)} and makes the others; "
                       f"other known frames ({_runs(given) or 'none'}) are not supported: "
                       "leave frame_known empty or give exactly these", "frame_known")


def _runs(flags: List[bool]) -> str:
    """``0-11, 36-47`` for the True runs of ``flags``."""
    out, start = [], None
    for k, flag in enumerate(flags + [False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            out.append(f"{start}-{k - 1}")
            start = None
    return ", ".join(out)


def check_caption_options(request: Any) -> None:
    """Refuse what captioning does not offer: more than one caption, or sampling.

    Captions are greedy (one per sequence); the generator and the captioner both say so
    rather than answer one caption to a request for several.
    """
    if request.num_captions > 1:
        raise InvalidInput(f"captions are greedy: at most 1, got {request.num_captions}",
                           "num_captions")
    if request.sample:
        raise InvalidInput("captions are greedy: sampling is not offered", "sample")


def check_caption(request: Any, limits: GeneratorLimits, catalogue: lim.Catalogue,
                  roots: FileRoots) -> Tuple[Any, int]:
    """Check a ``CaptionHOI`` request; return (core sequence, captions wanted: 1)."""
    check_caption_options(request)
    return check_sequence_msg(request.sequence, limits, catalogue, roots, "sequence"), 1


__all__ = ["PARAMETERS", "GeneratorLimits", "GenerateRequest", "CompleteRequest",
           "ObjectRequest", "check_generate", "check_complete", "check_caption",
           "check_caption_options",
           "check_object", "check_sequence_msg", "mesh_arrays", "check_duration",
           "check_temperature", "check_num_samples", "check_candidates", "check_hands",
           "check_text", "HAND_PLANS",
           "COMPLETION_MODES", "MIN_DURATION_S"]
