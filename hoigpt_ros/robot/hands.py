"""Robot hand descriptions: a YAML config next to a URDF (one per side).

YAML schema (``config/hands/<hand>.yaml``; a user's file in the same schema works as is;
docs/bring_your_own_hand.md walks through writing one)::

    name: allegro                 # required, the hand's name
    urdf:                         # required: one URDF per side (paths relative to the YAML)
      right: ../../sim/hands/allegro_right.urdf
      left: ../../sim/hands/allegro_left.urdf
    base_link: palm               # required: the URDF's root link
    base_frame: {rpy: [0, -1.5708, 0], xyz: [0, 0, 0]}   # optional: the wrist frame's pose
                                  # in base_link's frame (URDF origin convention), or
                                  # {link: NAME}: a link fixed to the root whose frame is the
                                  # wrist; per side as {right: {...}, left: {...}}. The wrist
                                  # frame: x wrist->fingertips, y pinky->thumb on the right
                                  # hand, palm facing -z; the left hand mirrored. A hand
                                  # whose zero pose does not match is refused with the fix.
    fingertips: [link_3.0_tip, ...]   # required: fingertip links (error is measured here)
    keypoint_links:               # required: human keypoint (core.hand.KEYPOINT_NAMES) ->
      index_tip: link_3.0_tip     # robot link; the targets of retargeting
      index_pip: link_2.0
    keypoint_weights: {}          # optional weight per keypoint (default: tips 1, others 0.02)
    scaling: 1.34                 # optional robot/human size ratio applied to the keypoints
                                  # (default: derived from the URDF, hand_check.derived_scaling)
    low_pass_alpha: 0.5           # optional, 0 < alpha <= 1 (1 = no filtering)
    max_velocity: 4.0             # optional rad/s bound, min'd with each URDF velocity limit
    hold_joints: {WRJ1: 0.0}      # optional: joints kept at a value (not retargeted)
    finger_bases:                 # optional: human finger base keypoint -> robot link at the
      index_mcp: link_0.0         # finger's first joint; the finger's targets are shifted so
      thumb_cmc: link_12.0        # that the scaled human base lands on the robot's (robots
                                  # space their fingers unlike a human hand)
    dex_retargeting: {}           # optional extra keys passed to dex-retargeting's config
    default_method: dls           # optional: the retargeting method used when none is asked
                                  # for (one of RETARGET_METHODS; default FALLBACK_METHOD).
                                  # The shipped hands' values come from the same-run
                                  # `hoigpt bench retarget`: dls where it beats dex-retargeting
                                  # position and vector on both speed and fingertip error,
                                  # else the dex method with the lowest error.

Unknown keys are errors. Every link and joint the YAML names is checked against the URDF,
and every mesh the URDF names against the file system; a URDF that does not parse, a
missing link, joint or mesh file, a collision mesh MuJoCo cannot read, or an unknown hand
name raise InvalidInput naming it. With a ``base_frame`` the hand is served from a copy of
the URDF with the wrist frame as a new root link (``WRIST_LINK``), cached under
``hand_check.hand_cache_dir()``, so FK, MuJoCo and dex-retargeting all see the convention.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Dict, List, Optional

import numpy as np
import yaml

from ..core.errors import UNKNOWN_HAND, HOIError, InvalidInput
from ..core.hand import KEYPOINT_NAMES
from ..resources import share_path
from .retarget_kinematics import Kinematics, UrdfModel, parse_urdf

SIDES = ("right", "left")
# The retargeting methods (``robot.retarget.METHODS``): this project's batched solver, then
# the dex-retargeting optimisers (``robot.retarget_dex.DEX_TYPES``).
RETARGET_METHODS = ("dls", "dex_position", "dex_vector", "dex_dexpilot")
# Used by a hand YAML without ``default_method`` (e.g. a user's hand, not yet benchmarked):
# the batched solver, which won on both speed and error on most shipped hands.
FALLBACK_METHOD = "dls"
DEFAULT_TIP_WEIGHT, DEFAULT_OTHER_WEIGHT = 1.0, 0.02
HANDS_DIR_ENV = "HOIGPT_HANDS_DIR"


def hands_config_dirs() -> List[str]:
    """Folders searched for ``<hand>.yaml``: $HOIGPT_HANDS_DIR, the source tree, ament share."""
    dirs = []
    if os.environ.get(HANDS_DIR_ENV):
        dirs.append(os.environ[HANDS_DIR_ENV])
    dirs.append(str(share_path("config", "hands", must_exist=False)))
    return [d for d in dirs if os.path.isdir(d)]


def list_hands() -> List[str]:
    """Names of the shipped (and $HOIGPT_HANDS_DIR) hands, sorted."""
    names = set()
    for folder in hands_config_dirs():
        names.update(os.path.splitext(os.path.basename(p))[0]
                     for p in glob.glob(os.path.join(folder, "*.yaml")))
    return sorted(names)


@dataclass
class RobotHand:
    """One side of a robot hand, ready for retargeting.

    ``joint_names`` are the actuated joints (the trajectory's columns, URDF tree order);
    ``all_joint_names`` include mimic joints. Limits and velocities are per actuated joint.
    """

    name: str
    side: str
    urdf_path: str
    yaml_path: str
    base_link: str
    joint_names: List[str]
    all_joint_names: List[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    fingertip_links: List[str]
    keypoint_links: Dict[str, str]
    keypoint_weights: Dict[str, float]
    scaling: float = 1.0
    low_pass_alpha: float = 1.0
    hold_joints: Dict[str, float] = field(default_factory=dict)
    mimic: Dict[str, tuple] = field(default_factory=dict)
    dex_retargeting: Dict[str, Any] = field(default_factory=dict)
    finger_bases: Dict[str, str] = field(default_factory=dict)
    default_method: str = FALLBACK_METHOD
    model: Optional[UrdfModel] = field(default=None, repr=False)
    # The user's URDF; ``urdf_path`` is a cached copy with the wrist root when the YAML
    # has a ``base_frame`` (else the same file).
    source_urdf_path: str = ""
    scaling_source: str = "yaml"  # or "derived" (hand_check.derived_scaling)
    visual_problems: List[str] = field(default_factory=list)  # unreadable visual meshes
    frame_check: Any = field(default=None, repr=False)  # hand_check.FrameCheck at load

    @cached_property
    def kinematics(self) -> Kinematics:
        """Batched numpy FK of the URDF (free variables = ``joint_names``)."""
        return Kinematics(self.model if self.model is not None else parse_urdf(self.urdf_path))

    @property
    def num_joints(self) -> int:
        """Number of actuated joints J."""
        return len(self.joint_names)

    @property
    def keypoint_indices(self) -> np.ndarray:
        """MANO-order indices of the human keypoints in ``keypoint_links`` (dict order)."""
        return np.array([KEYPOINT_NAMES.index(k) for k in self.keypoint_links], dtype=int)

    @property
    def fingertip_keypoints(self) -> List[str]:
        """The human keypoint mapped to each fingertip link (same order)."""
        by_link = {link: kp for kp, link in self.keypoint_links.items()}
        return [by_link[link] for link in self.fingertip_links]

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Clamp (..., J) joint values into the limits."""
        return np.clip(q, self.lower, self.upper)

    def neutral(self) -> np.ndarray:
        """Return a mid-range pose (held joints at their values), shape (J,)."""
        q = 0.5 * (self.lower + self.upper)
        for joint, value in self.hold_joints.items():
            q[self.joint_names.index(joint)] = value
        return q

    @cached_property
    def target_offsets(self) -> np.ndarray:
        """(21, 3) shift added to the scaled human keypoints (``finger_bases``; else zero).

        Every keypoint of a finger moves by ``robot base link (rest) - scaling * human base
        keypoint (rest template)``; the wrist and unaligned fingers do not move.
        """
        from ..core.hand import REST_KEYPOINTS

        offsets = np.zeros((len(KEYPOINT_NAMES), 3))
        if not self.finger_bases:
            return offsets
        rest_q = self.clip(np.zeros(self.num_joints))[None]
        robot = self.kinematics.link_positions(rest_q, list(self.finger_bases.values()))[0]
        rest = REST_KEYPOINTS if self.side == "right" else REST_KEYPOINTS * [1.0, -1.0, 1.0]
        for (kp, _), target in zip(self.finger_bases.items(), robot):
            finger = kp.split("_")[0]
            shift = target - self.scaling * rest[KEYPOINT_NAMES.index(kp)]
            for i, name in enumerate(KEYPOINT_NAMES):
                if name.startswith(finger + "_"):
                    offsets[i] = shift
        return offsets

    def targets(self, keypoints: np.ndarray) -> np.ndarray:
        """Scale and shift wrist-frame human keypoints (T, 21, 3) into the robot base frame."""
        return self.scaling * keypoints + self.target_offsets

    def fingertip_positions(self, q: np.ndarray) -> np.ndarray:
        """(T, F, 3) fingertip positions in the base frame for (T, J) joint values."""
        return self.kinematics.link_positions(q, self.fingertip_links)


# ---------------------------------------------------------------------------- loading
KEYS = ("name", "urdf", "base_link", "base_frame", "fingertips", "keypoint_links",
        "keypoint_weights", "scaling", "low_pass_alpha", "max_velocity", "hold_joints",
        "finger_bases", "dex_retargeting", "default_method")
REQUIRED_KEYS = ("name", "urdf", "base_link", "fingertips", "keypoint_links")
XML_SUFFIXES = (".urdf", ".xml", ".xacro", ".sdf")
BYO_DOC = "docs/bring_your_own_hand.md"


def _resolve_yaml(name_or_path: str) -> str:
    looks_like_path = (name_or_path.endswith((".yaml", ".yml") + XML_SUFFIXES)
                       or os.sep in name_or_path)
    if looks_like_path:
        if not os.path.isfile(name_or_path):
            raise InvalidInput(f"no such hand config file: {name_or_path}", "hand")
        return os.path.abspath(name_or_path)
    for folder in hands_config_dirs():
        path = os.path.join(folder, f"{name_or_path}.yaml")
        if os.path.isfile(path):
            return path
    raise HOIError(f"unknown robot hand {name_or_path!r}; known: {', '.join(list_hands())} "
                   "(or pass a path to a hand YAML)", "hand", UNKNOWN_HAND)


def _not_a_urdf(path: str, text: str) -> None:
    if path.lower().endswith(XML_SUFFIXES) or text.lstrip().startswith("<"):
        kind = "a URDF" if "<robot" in text else "an XML file"
        raise InvalidInput(f"{path} is {kind}, not a hand YAML; pass the hand YAML that "
                           f"points at it (see {BYO_DOC})", "hand")


def _check_keys(path: str, data: Dict[str, Any]) -> None:
    import difflib

    for key in data:
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InvalidInput(f"{path}: unknown key {key!r}{hint}; valid keys: "
                               f"{', '.join(KEYS)}", str(key))
    for key in REQUIRED_KEYS:
        if key not in data:
            raise InvalidInput(f"{path}: missing required key {key!r}", key)


def _read_yaml(path: str) -> Dict[str, Any]:
    try:
        with open(path, "r", encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInput(f"cannot read hand config {path}: {exc}", "hand") from None
    _not_a_urdf(path, text)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InvalidInput(f"cannot read hand config {path}: {exc}", "hand") from None
    if not isinstance(data, dict):
        raise InvalidInput(f"{path}: expected a mapping of hand keys at the top level "
                           f"(see {BYO_DOC})", "hand")
    _check_keys(path, data)
    return data


def _urdf_for_side(data: Dict[str, Any], yaml_path: str, side: str) -> str:
    urdf = data["urdf"]
    rel = urdf.get(side) if isinstance(urdf, dict) else urdf
    if not rel:
        raise InvalidInput(f"{yaml_path}: no URDF for side {side!r}", "urdf")
    path = rel if os.path.isabs(rel) else os.path.join(os.path.dirname(yaml_path), rel)
    path = os.path.normpath(path)
    if not os.path.isfile(path):
        raise InvalidInput(f"{yaml_path}: URDF file not found: {path}", "urdf")
    return path


def _check_names(yaml_path: str, model: UrdfModel, data: Dict[str, Any]) -> None:
    links = set(model.links)
    named_links = [("base_link", data["base_link"])]
    named_links += [("fingertips", link) for link in data["fingertips"]]
    named_links += [(f"keypoint_links.{k}", v) for k, v in data["keypoint_links"].items()]
    named_links += [(f"finger_bases.{k}", v)
                    for k, v in (data.get("finger_bases") or {}).items()]
    for key, link in named_links:
        if link not in links:
            raise InvalidInput(f"{yaml_path}: link {link!r} not in {model.path}", key)
    if data["base_link"] != model.root:
        raise InvalidInput(f"{yaml_path}: base_link {data['base_link']!r} must be the URDF "
                           f"root link {model.root!r}", "base_link")
    for kp in list(data["keypoint_links"]) + list(data.get("finger_bases") or {}):
        if kp not in KEYPOINT_NAMES:
            raise InvalidInput(f"{yaml_path}: unknown human keypoint {kp!r}; one of "
                               f"{', '.join(KEYPOINT_NAMES)}", "keypoint_links")
    for tip in data["fingertips"]:
        if tip not in data["keypoint_links"].values():
            raise InvalidInput(f"{yaml_path}: fingertip {tip!r} is mapped to no keypoint",
                               "fingertips")
    actuated = {j.name for j in model.moving_joints if j.mimic is None}
    for joint in (data.get("hold_joints") or {}):
        if joint not in actuated:
            raise InvalidInput(f"{yaml_path}: joint {joint!r} is not an actuated joint of "
                               f"{model.path}", "hold_joints")


def _number(data: Dict[str, Any], key: str, default: float, low: float, high: float,
            yaml_path: str) -> float:
    value = data.get(key, default)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{yaml_path}: not a number: {value!r}", key) from None
    if not low < value <= high:
        raise InvalidInput(f"{yaml_path}: {value} outside ({low}, {high}]", key)
    return value


def _default_method(data: Dict[str, Any], yaml_path: str) -> str:
    method = data.get("default_method", FALLBACK_METHOD)
    if method not in RETARGET_METHODS:
        raise InvalidInput(f"{yaml_path}: unknown method {method!r}; one of "
                           f"{', '.join(RETARGET_METHODS)}", "default_method")
    return str(method)


def _limits(model: UrdfModel, kin: Kinematics, data: Dict[str, Any], urdf_path: str,
            yaml_path: str) -> tuple:
    by_name = {j.name: j for j in model.moving_joints}
    lower = np.array([by_name[n].lower for n in kin.actuated_joint_names])
    upper = np.array([by_name[n].upper for n in kin.actuated_joint_names])
    if not (np.isfinite(lower).all() and np.isfinite(upper).all() and (lower <= upper).all()):
        raise InvalidInput(f"{urdf_path}: every actuated joint needs finite limits with "
                           "lower <= upper", "urdf")
    max_velocity = _number(data, "max_velocity", 4.0, 0.0, 1e3, yaml_path)
    velocity = np.minimum([by_name[n].velocity for n in kin.actuated_joint_names], max_velocity)
    return lower, upper, velocity


def load_hand(name_or_path: str, side: str = "right", check_frame: bool = True) -> RobotHand:
    """Load a shipped hand by name (see :func:`list_hands`) or a hand YAML by path.

    ``check_frame`` refuses a hand whose zero pose does not match the wrist-frame
    convention (InvalidInput naming the ``base_frame`` fix); ``hoigpt hand check`` loads
    with it off to report the measurement. The measurement is ``hand.frame_check``.
    """
    from . import hand_check

    if side not in SIDES:
        raise InvalidInput(f"must be 'right' or 'left', got {side!r}", "side")
    yaml_path = _resolve_yaml(str(name_or_path))
    data = _read_yaml(yaml_path)
    source_urdf = _urdf_for_side(data, yaml_path, side)
    source = parse_urdf(source_urdf)
    _check_names(yaml_path, source, data)
    visual_problems = hand_check.check_meshes(source_urdf)
    urdf_path, model, base_to_wrist = hand_check.apply_base_frame(data, yaml_path, source,
                                                                  side)
    kin = Kinematics(model)
    lower, upper, velocity = _limits(model, kin, data, urdf_path, yaml_path)
    weights = {kp: float((data.get("keypoint_weights") or {}).get(
        kp, DEFAULT_TIP_WEIGHT if kp.endswith("_tip") else DEFAULT_OTHER_WEIGHT))
        for kp in data["keypoint_links"]}
    hand = RobotHand(
        name=str(data["name"]), side=side, urdf_path=urdf_path, yaml_path=yaml_path,
        base_link=model.root, joint_names=list(kin.actuated_joint_names),
        all_joint_names=list(kin.all_joint_names), lower=lower, upper=upper,
        velocity_limit=velocity, fingertip_links=list(data["fingertips"]),
        keypoint_links=dict(data["keypoint_links"]), keypoint_weights=weights,
        low_pass_alpha=_number(data, "low_pass_alpha", 1.0, 0.0, 1.0, yaml_path),
        hold_joints={k: float(v) for k, v in (data.get("hold_joints") or {}).items()},
        mimic={j.name: j.mimic for j in model.moving_joints if j.mimic is not None},
        dex_retargeting=dict(data.get("dex_retargeting") or {}),
        finger_bases=dict(data.get("finger_bases") or {}),
        default_method=_default_method(data, yaml_path), model=model,
        source_urdf_path=source_urdf, visual_problems=visual_problems)
    hand.__dict__["kinematics"] = kin  # reuse the one built for validation
    hand.frame_check = hand_check.check_frame(hand, base_to_wrist, source.root)
    if check_frame and not hand.frame_check.ok:
        raise InvalidInput(f"{yaml_path} ({side} hand): {hand.frame_check.message()}",
                           "base_frame")
    if "scaling" in data:
        hand.scaling = _number(data, "scaling", 1.0, 0.0, 100.0, yaml_path)
    else:
        hand.scaling, hand.scaling_source = hand_check.derived_scaling(hand), "derived"
    return hand
