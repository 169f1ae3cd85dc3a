"""Checks of a robot hand against the wrist-frame convention, and its derived scaling.

The convention (shared with the human hand model): in the wrist frame at zero pose the
fingers point along +x, the thumb side is +y on a right hand (-y on a left one) and the
palm faces -z. :func:`check_frame` measures the three directions from the URDF:

* fingers: the mean direction from the wrist to the non-thumb fingertips at zero pose;
* palm: where those fingertips move from zero pose towards the middle of their joint
  ranges (fingers curl towards the palm, whatever the sign of their joint axes);
* thumb side: from the index fingertip to the farthest other finger's (or, with one
  finger only, from the fingers to the thumb).

A hand whose directions are off gets the ``base_frame`` rotation that fixes them, snapped
to a quarter-turn rotation when one is close.
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import InvalidInput
from ..resources import cache_dir
from ..core.hand import KEYPOINT_NAMES, REST_KEYPOINTS
from .retarget_kinematics import (MUJOCO_MESH_FORMATS, Kinematics, UrdfModel, matrix_to_rpy,
                                  mesh_refs, parse_urdf, wrapped_urdf_text)

if TYPE_CHECKING:  # hands.py imports this module
    from .hands import RobotHand

TOLERANCE_DEG = 30.0  # how far a measured direction may be from the convention's axis
SNAP_DEG = 20.0  # a fix this close to a quarter-turn rotation is given as that rotation
MIN_MOTION_M = 0.005  # below this a flexion or spread is too small to tell a direction
AXIS_NAMES = ("x", "y", "z")


def axis_name(direction: np.ndarray) -> str:
    """Name the base-link axis closest to a direction, e.g. '+z' (or '-y')."""
    i = int(np.argmax(np.abs(direction)))
    return ("+" if direction[i] > 0 else "-") + AXIS_NAMES[i]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - float(v @ axis) * axis


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0))))


def rpy_of(matrix: np.ndarray) -> List[float]:
    """URDF roll-pitch-yaw of a rotation, rounded to 4 decimals (-0.0 written as 0)."""
    return [round(float(a), 4) + 0.0 for a in matrix_to_rpy(matrix)]


def _quarter_turns() -> np.ndarray:
    """Return the 24 rotations that map axes onto axes."""
    out = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.ndindex(2, 2, 2):
            m = np.zeros((3, 3))
            m[list(perm), [0, 1, 2]] = [1 - 2 * s for s in signs]
            if np.linalg.det(m) > 0:
                out.append(m)
    return np.array(out)


def _snapped(matrix: np.ndarray) -> np.ndarray:
    turns = _quarter_turns()
    best = turns[int(np.argmax(np.einsum("kij,ij->k", turns, matrix)))]
    angle = np.degrees(Rotation.from_matrix(best.T @ matrix).magnitude())
    return best if angle <= SNAP_DEG else matrix


@dataclass
class FrameCheck:
    """Measured zero-pose directions of one hand side in its wrist frame, and the verdict."""

    side: str
    base_link: str  # the URDF's root link the directions are named in
    fingers: np.ndarray  # unit, wrist -> fingertips
    palm: Optional[np.ndarray]  # unit, the way the fingers curl (should be -z)
    thumb_side: Optional[np.ndarray]  # unit (should be +y right, -y left)
    problems: List[str] = field(default_factory=list)
    notes: List[str] = field(default_factory=list)
    fix: Optional[Dict[str, List[float]]] = None  # the base_frame that fixes the problems

    @property
    def ok(self) -> bool:
        """True when the hand matches the convention."""
        return not self.problems

    def lines(self) -> List[str]:
        """Human-readable report lines."""
        def name(v: Optional[np.ndarray]) -> str:
            return "unknown" if v is None else f"{np.round(v, 3).tolist()} ({axis_name(v)})"

        expected_thumb = "+y" if self.side == "right" else "-y"
        out = [f"fingers point {name(self.fingers)}, expected +x",
               f"fingers curl towards {name(self.palm)}, expected -z (palm side)",
               f"thumb side {name(self.thumb_side)}, expected {expected_thumb}"]
        out += [f"problem: {p}" for p in self.problems] + [f"note: {n}" for n in self.notes]
        if self.fix is not None:
            out.append(f"fix: base_frame: {_flow(self.fix)}")
        return out

    def message(self) -> str:
        """One error message: the problems and the fix."""
        text = "; ".join(self.problems)
        if self.fix is not None:
            text += (f": add `base_frame: {_flow(self.fix)}` to the hand YAML (or "
                     f"`base_frame: {{{self.side}: {_flow(self.fix)}}}` for this side only)")
        return text + " (see docs/bring_your_own_hand.md; `hoigpt hand check` prints it)"


def _flow(fix: Dict[str, List[float]]) -> str:
    return "{" + ", ".join(f"{k}: [{', '.join(f'{v:g}' for v in vals)}]"
                           for k, vals in fix.items()) + "}"


def _finger_indices(hand: "RobotHand") -> Tuple[List[int], Optional[int]]:
    kps = hand.fingertip_keypoints
    thumb = kps.index("thumb_tip") if "thumb_tip" in kps else None
    fingers = [i for i, kp in enumerate(kps) if kp != "thumb_tip"]
    return (fingers or list(range(len(kps)))), thumb


def _thumb_side(hand: "RobotHand", tips: np.ndarray, fingers: List[int],
                thumb: Optional[int], x: np.ndarray) -> Optional[np.ndarray]:
    kps = hand.fingertip_keypoints
    if "index_tip" in kps and len(fingers) >= 2:
        index = kps.index("index_tip")
        far = max(fingers, key=lambda i: float(np.linalg.norm(tips[i] - tips[index])))
        lateral = tips[index] - tips[far]
    elif thumb is not None and thumb not in fingers:
        lateral = tips[thumb] - tips[fingers].mean(axis=0)
    else:
        return None
    lateral = _perp(lateral, x)
    return _unit(lateral) if np.linalg.norm(lateral) > MIN_MOTION_M else None


def _measure(hand: "RobotHand") -> Tuple[np.ndarray, Optional[np.ndarray],
                                         Optional[np.ndarray], int]:
    fingers, thumb = _finger_indices(hand)
    zero = hand.clip(np.zeros(hand.num_joints))
    mid = 0.5 * (hand.lower + hand.upper)
    tips0, tips_mid = hand.fingertip_positions(np.stack([zero, mid]))
    x = _unit(np.mean([_unit(t) for t in tips0[fingers]], axis=0))
    curl = _perp((tips_mid[fingers] - tips0[fingers]).mean(axis=0), x)
    palm = _unit(curl) if np.linalg.norm(curl) > MIN_MOTION_M else None
    return x, palm, _thumb_side(hand, tips0, fingers, thumb, x), len(fingers)


def _measured_frame(x: np.ndarray, palm: Optional[np.ndarray],
                    thumb_side: Optional[np.ndarray], sign: float) -> np.ndarray:
    """Columns: where the conventional wrist axes lie in the current wrist frame."""
    if palm is not None:
        z = _unit(_perp(-palm, x))
        y = np.cross(z, x)
    elif thumb_side is not None:
        y = _unit(_perp(sign * thumb_side, x))
        z = np.cross(x, y)
    else:  # roll unknown: the smallest turn that brings +x onto the fingers
        turn = Rotation.align_vectors([x], [[1.0, 0.0, 0.0]])[0].as_matrix()
        return turn
    return np.stack([x, y, z], axis=1)


def check_frame(hand: "RobotHand", current: Optional[np.ndarray] = None,
                base_link: str = "") -> FrameCheck:
    """Measure ``hand``'s zero-pose directions and judge them against the convention.

    ``current`` (4x4) is the base_frame the hand was loaded with (identity when none);
    a fix is given as the base_frame to use instead.
    """
    sign = 1.0 if hand.side == "right" else -1.0
    x, palm, thumb_side, n_fingers = _measure(hand)
    check = FrameCheck(hand.side, base_link or hand.base_link, x, palm, thumb_side)
    if _angle_deg(x, np.array([1.0, 0, 0])) > TOLERANCE_DEG:
        check.problems.append(f"fingers point along {axis_name(x)} of base link "
                              f"'{check.base_link}', not +x")
    elif palm is not None and _angle_deg(palm, np.array([0, 0, -1.0])) > TOLERANCE_DEG:
        check.problems.append(f"the fingers curl towards {axis_name(palm)} of base link "
                              f"'{check.base_link}', not -z (the palm side)")
    if palm is None:
        check.notes.append("no finger curls between zero pose and mid-range: the palm "
                           "side is taken from the thumb side")
    frame = _measured_frame(x, palm, thumb_side, sign)
    if check.problems:
        rot = (np.eye(3) if current is None else current[:3, :3]) @ _snapped(frame)
        check.fix = {"rpy": rpy_of(rot)}
        if current is not None and np.linalg.norm(current[:3, 3]) > 0:
            check.fix["xyz"] = [round(float(v), 6) for v in current[:3, 3]]
    _check_thumb(check, frame, thumb_side, sign, n_fingers)
    return check


def _check_thumb(check: FrameCheck, frame: np.ndarray, thumb_side: Optional[np.ndarray],
                 sign: float, n_fingers: int) -> None:
    if thumb_side is None or check.palm is None:
        return
    if float(sign * thumb_side @ frame[:, 1]) >= 0:
        return
    other = "left" if check.side == "right" else "right"
    text = (f"the thumb side is on the {other} hand's side ({axis_name(thumb_side)} of base "
            f"link '{check.base_link}'): is this the {other} hand's URDF? list it under "
            f"`urdf: {{{other}: ...}}`")
    if n_fingers >= 2:  # the finger order tells the hand's chirality
        check.problems.append(text)
        check.fix = None  # no rotation mirrors a hand
    else:
        check.notes.append(text)


def human_rest_tips(hand: "RobotHand") -> np.ndarray:
    """Return the human rest template's keypoints at ``hand``'s fingertips (F, 3)."""
    rest = REST_KEYPOINTS if hand.side == "right" else REST_KEYPOINTS * [1.0, -1.0, 1.0]
    return np.array([rest[KEYPOINT_NAMES.index(kp)] for kp in hand.fingertip_keypoints])


def derived_scaling(hand: "RobotHand") -> float:
    """Robot/human hand size: mean wrist-to-fingertip distance at zero pose, thumb aside.

    The robot's fingertips are measured in its wrist frame (the base_frame applied), the
    human's on the rest template, over the same fingertip keypoints.
    """
    fingers, _ = _finger_indices(hand)
    robot = hand.fingertip_positions(hand.clip(np.zeros(hand.num_joints))[None])[0]
    human = human_rest_tips(hand)
    ratio = (np.linalg.norm(robot[fingers], axis=1).mean()
             / np.linalg.norm(human[fingers], axis=1).mean())
    return round(float(ratio), 3)


# ------------------------------------------------------------------ base frame, meshes
WRIST_LINK = "hoigpt_wrist"  # root link of a hand served with a base_frame
FRAME_KEYS = ("xyz", "rpy", "link")


def hand_cache_dir() -> Path:
    """Return the folder for derived hand files (``resources.cache_dir("hands")``)."""
    return cache_dir("hands")


def _triple(value: Any, key: str, where: str) -> np.ndarray:
    try:
        out = np.array([float(v) for v in value], dtype=float)
    except (TypeError, ValueError):
        out = np.zeros(0)
    if out.shape != (3,):
        raise InvalidInput(f"{where}: base_frame.{key} must be 3 numbers, got {value!r}",
                           f"base_frame.{key}")
    return out


def _frame_spec(data: Dict[str, Any], yaml_path: str, side: str) -> Optional[Dict[str, Any]]:
    spec = data.get("base_frame")
    if spec is None:
        return None
    if isinstance(spec, dict) and spec and set(spec) <= {"right", "left"}:
        spec = spec.get(side)
        if spec is None:
            return None
    if not isinstance(spec, dict):
        raise InvalidInput(f"{yaml_path}: base_frame must be a mapping ({{xyz, rpy}}, "
                           f"{{link}} or {{right: ..., left: ...}}), got {spec!r}", "base_frame")
    for key in spec:
        if key not in FRAME_KEYS:
            raise InvalidInput(f"{yaml_path}: unknown key {key!r} in base_frame; valid: "
                               f"{', '.join(FRAME_KEYS)} (or right/left around them)",
                               f"base_frame.{key}")
    if "link" in spec and len(spec) > 1:
        raise InvalidInput(f"{yaml_path}: base_frame takes either link or xyz/rpy, not both",
                           "base_frame")
    return spec


def _link_frame(model: UrdfModel, link: Any, yaml_path: str) -> np.ndarray:
    if link not in model.links:
        raise InvalidInput(f"{yaml_path}: base_frame.link {link!r} not in {model.path}",
                           "base_frame.link")
    kin = Kinematics(model)
    moving = kin.ancestors(str(link))
    if moving:
        raise InvalidInput(f"{yaml_path}: base_frame.link {link!r} moves with joint(s) "
                           f"{', '.join(moving)}; it must be fixed to the root link",
                           "base_frame.link")
    return kin.forward(np.zeros((1, len(kin.actuated_joint_names))))[str(link)][0]


def base_frame_matrix(data: Dict[str, Any], yaml_path: str, model: UrdfModel,
                      side: str) -> Optional[np.ndarray]:
    """Return the YAML's wrist frame pose (4x4) in the root link's frame, or None."""
    spec = _frame_spec(data, yaml_path, side)
    if spec is None:
        return None
    if "link" in spec:
        return _link_frame(model, spec["link"], yaml_path)
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler(
        "xyz", _triple(spec.get("rpy", (0, 0, 0)), "rpy", yaml_path)).as_matrix()
    out[:3, 3] = _triple(spec.get("xyz", (0, 0, 0)), "xyz", yaml_path)
    return out


def apply_base_frame(data: Dict[str, Any], yaml_path: str, source: UrdfModel,
                     side: str) -> Tuple[str, UrdfModel, Optional[np.ndarray]]:
    """(URDF path, parsed model, base frame) to serve the hand from.

    Without a base_frame (or an identity one) that is the user's URDF; otherwise a cached
    copy whose new root :data:`WRIST_LINK` is the wrist frame.
    """
    frame = base_frame_matrix(data, yaml_path, source, side)
    if frame is None or np.allclose(frame, np.eye(4), atol=1e-9):
        return source.path, source, None
    if WRIST_LINK in source.links:
        raise InvalidInput(f"{source.path} already has a link {WRIST_LINK!r}", "urdf")
    source_path = os.path.abspath(source.path)
    key = (source_path, os.path.getmtime(source_path), tuple(np.round(frame, 12).ravel()),
           str(hand_cache_dir()))
    path = _wrapped_file(*key)
    if not os.path.isfile(path):  # the cache folder was cleaned since
        _wrapped_file.cache_clear()
        path = _wrapped_file(*key)
    return path, parse_urdf(path), frame


@functools.lru_cache(maxsize=64)
def _wrapped_file(source: str, mtime: float, frame: Tuple[float, ...], cache: str) -> str:
    """Write (once) the URDF with the wrist root; its name hashes its content."""
    text = wrapped_urdf_text(source, np.reshape(frame, (4, 4)), WRIST_LINK)
    digest = hashlib.sha1(text.encode("utf-8")).hexdigest()[:16]
    path = Path(cache) / digest / os.path.basename(source)
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        scratch = path.with_suffix(f".{os.getpid()}.tmp")
        scratch.write_text(text, encoding="utf-8")
        os.replace(scratch, path)  # concurrent loaders write the same bytes
    return str(path)


def check_meshes(urdf_path: str) -> List[str]:
    """Check every mesh the URDF names; return the visual-mesh problems.

    A missing collision mesh, or one in a format MuJoCo cannot read (COLLADA ``.dae``,
    ``.glb``, ...), raises InvalidInput naming the file; the same problems of a visual
    mesh only cost the renders their visual geometry, so they are returned.
    """
    visual = []
    for ref in mesh_refs(urdf_path):
        where = f"{ref.role} mesh of link {ref.link!r} in {urdf_path}"
        ext = os.path.splitext(ref.path)[1].lower()
        if not os.path.isfile(ref.path):
            problem = f"mesh file not found: {ref.path} ({where}, written {ref.filename!r})"
        elif ext not in MUJOCO_MESH_FORMATS:
            problem = (f"MuJoCo cannot read {ext or 'extension-less'} meshes: {ref.path} "
                       f"({where}); convert it to .stl or .obj (e.g. with trimesh: "
                       f"trimesh.load(path, force='mesh').export('{Path(ref.path).stem}.obj'))")
        else:
            continue
        if ref.role == "collision":
            raise InvalidInput(problem, "urdf")
        visual.append(problem)
    return visual


# ------------------------------------------------------------------------- grasp pose
GRASP_CURL = 0.6  # per finger, 0 flat .. 1 fist (core.hand.curl_angles)


def grasp_pose(hand: "RobotHand", curl: float = GRASP_CURL) -> Tuple[np.ndarray, float]:
    """Retarget a human power grasp: joints (J,) and the mean fingertip error (m)."""
    from ..core import hand as human
    from .retarget.dls import solve_dls
    from .retarget.filters import fingertip_errors

    rot = human.grasp_rotmats(np.full(5, curl), 0.0, hand.side)
    pose = human.full_pose(np.eye(3), rot)
    keypoints = np.asarray(human.hand_fk(np.zeros(3), pose, hand.side).keypoints)[None]
    q = solve_dls(hand, keypoints)
    return q[0], float(fingertip_errors(hand, q, keypoints)[0])
