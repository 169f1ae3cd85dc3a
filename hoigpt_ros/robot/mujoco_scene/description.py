"""What a scene is made of: hand descriptions (from URDFs), object geometry, settings."""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import mujoco

from ...core.errors import HOIError, InvalidInput, UNKNOWN_HAND
from ...resources import share_path


SCENE_TEMPLATE = "table_scene.xml"


OBJECT_MODES = ("scripted", "free", "none")


SIDES = ("left", "right")


# Geom categories used by the contact metrics (index into HandScene.geom_category).
CAT_OTHER, CAT_TABLE, CAT_OBJECT = -1, 0, 1


CAT_HAND = {"left": 2, "right": 3}


# Geom group of a hand's collision geoms in a scene built with ``SceneOptions.visual``
# (the URDF importer puts visual geoms in group 1).
COLLISION_GROUP = 3


# Two links of one hand whose collision geometry is closer than this at zero pose are
# structural neighbours (meshes that overlap or touch at a joint): the pair is excluded.
REST_TOUCH_M = 0.001


PRIMITIVE_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


@dataclass
class HandDescription:
    """What the scene needs to know about one robot hand (joint order = plan order)."""

    name: str
    side: str
    urdf_path: str
    joint_names: List[str]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray  # rad/s; inf where the URDF gives none


@dataclass
class ObjectGeometry:
    """An object as primitive parts in its own frame (origin at base centre, z up)."""

    primitives: List[Dict[str, Any]]
    hinge: Optional[Dict[str, Any]] = None  # {axis, origin, range} in the object frame
    mass: float = 0.2  # kg
    name: str = "object"
    # The exact shape (``core.objects.ObjectModel``: ``signed_distance(points_local,
    # articulation)``) when the object came from the library; None for bare primitives.
    sdf_model: Any = None


@dataclass
class ActuatorSettings:
    """Position-servo and joint settings of the finger joints."""

    kp: float = 5.0  # N m / rad
    damping: float = 0.1  # N m s / rad (joint damping, integrated implicitly)
    armature: float = 0.001  # kg m^2 (rotor inertia; keeps light links stable)
    force_limit: float = 0.0  # N m; 0 keeps the URDF effort limit


@dataclass
class SceneOptions:
    """Scene-wide settings (see config/verification.yaml ``simulation``)."""

    timestep: float = 0.002
    object_mode: str = "scripted"
    detection_margin: float = 0.01  # m; contacts closer than this are reported
    friction: float = 1.0
    weld_timeconst: float = 0.01  # s; stiffness of the wrist weld to its mocap target
    actuators: ActuatorSettings = field(default_factory=ActuatorSettings)
    # Keep the URDFs' <visual> geometry (renders): visual geoms never collide, and the
    # collision geoms move to COLLISION_GROUP so a renderer can hide them.
    visual: bool = False


@dataclass
class HandBinding:
    """Model indices of one hand inside a compiled scene."""

    description: HandDescription
    prefix: str
    mocap_id: int
    base_body: int
    root_qpos: int  # qpos address of the base free joint (7 numbers)
    joint_ids: np.ndarray  # model joint id per description.joint_names
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuated: np.ndarray  # indices into joint_names that have an actuator
    actuator_ids: np.ndarray  # actuator id per ``actuated`` entry
    mimic: List[tuple] = field(default_factory=list)  # (follower adr, leader adr, c0, c1)


@dataclass
class ObjectBinding:
    """Model indices of the object inside a compiled scene."""

    geometry: ObjectGeometry
    mode: str
    base_body: int
    mocap_id: int  # -1 unless scripted
    free_qpos: int  # -1 unless free
    hinge_qpos: int  # -1 unless articulated
    hinge_dof: int


@dataclass
class HandScene:
    """A compiled scene and the index maps the replay needs."""

    model: Any  # mujoco.MjModel
    hands: Dict[str, HandBinding]
    obj: Optional[ObjectBinding]
    table_geom: int
    geom_category: np.ndarray  # (ngeom,) CAT_* per geom
    options: SceneOptions
    # side -> the hand's body pairs (prefixed names) that never collide: they touch at zero
    # pose (excluded in the model). Parent/child pairs are filtered by MuJoCo itself (bodies
    # on fixed joints count as their parent). Self-contacts are only reported for the rest.
    excluded_pairs: Dict[str, List[Tuple[str, str]]] = field(default_factory=dict)

    def make_data(self) -> Any:
        """Return a fresh ``mujoco.MjData`` for this scene."""
        return mujoco.MjData(self.model)


def resource_dir(*parts: str) -> Path:
    """Locate a folder of the shipped ``sim/`` tree (source checkout or installed share)."""
    return share_path("sim", *parts)


def _urdf_joint_table(urdf_path: str) -> Dict[str, Dict[str, Any]]:
    """Joint name -> {type, lower, upper, velocity, mimic} from a URDF file."""
    if not os.path.exists(urdf_path):
        raise InvalidInput(f"no such URDF: {urdf_path}", "urdf")
    path = os.path.abspath(urdf_path)
    return {k: dict(v) for k, v in _joint_table_cached(path, os.path.getmtime(path)).items()}


@functools.lru_cache(maxsize=32)
def _joint_table_cached(urdf_path: str, mtime: float) -> Dict[str, Dict[str, Any]]:
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot read URDF {urdf_path}: {exc}", "urdf") from exc
    table = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        mimic = joint.find("mimic")
        get = (lambda key, default: float(limit.get(key, default))) if limit is not None \
            else (lambda key, default: float(default))
        table[joint.get("name")] = dict(
            type=joint.get("type"), lower=get("lower", "nan"), upper=get("upper", "nan"),
            velocity=get("velocity", "inf") or float("inf"),
            mimic=mimic.get("joint") if mimic is not None else None)
    return table


def hand_from_urdf(urdf_path: str, side: str = "right", name: str = "") -> HandDescription:
    """Describe a hand straight from a URDF: every moving, non-mimic joint in file order."""
    table = _urdf_joint_table(urdf_path)
    names = [n for n, j in table.items()
             if j["type"] in ("revolute", "prismatic", "continuous") and not j["mimic"]]
    if not names:
        raise InvalidInput(f"{urdf_path} has no actuated joints", "urdf")
    return _description(name or Path(urdf_path).stem, side, urdf_path, names, table)


def _description(name: str, side: str, urdf_path: str, names: Sequence[str],
                 table: Dict[str, Dict[str, Any]]) -> HandDescription:
    missing = [n for n in names if n not in table]
    if missing:
        raise InvalidInput(f"joints {missing} are not in {urdf_path}", "joint_names")
    lower = np.array([table[n]["lower"] for n in names], dtype=np.float64)
    upper = np.array([table[n]["upper"] for n in names], dtype=np.float64)
    vel = np.array([table[n]["velocity"] for n in names], dtype=np.float64)
    lower = np.where(np.isfinite(lower), lower, -np.inf)
    upper = np.where(np.isfinite(upper), upper, np.inf)
    vel = np.where(vel > 0, vel, np.inf)
    return HandDescription(name, side, str(urdf_path), list(names), lower, upper, vel)


def describe_hand(hand: Any, side: str = "right") -> HandDescription:
    """Normalise a hand: a :class:`HandDescription`, a ``RobotHand``, a URDF path or a name.

    Names (``allegro``, ``leap``, ...) and hand YAML files go through
    ``hoigpt_ros.robot.hands.load_hand``.
    """
    if side not in SIDES:
        raise InvalidInput(f"must be 'left' or 'right', got {side!r}", "side")
    if isinstance(hand, HandDescription):
        return hand
    if isinstance(hand, (str, os.PathLike)) and str(hand).endswith(".urdf"):
        if not os.path.exists(hand):
            raise InvalidInput(f"no such URDF: {hand}", "hand")
        return hand_from_urdf(str(hand), side)
    if isinstance(hand, (str, os.PathLike)):
        hand = _load_named_hand(str(hand), side)
    return _from_robot_hand(hand, side)


def _load_named_hand(name: str, side: str) -> Any:
    try:
        from ..hands import load_hand
    except ImportError as exc:  # the hand library is not installed in this build
        raise HOIError(f"hand library unavailable: {exc}", "hand", UNKNOWN_HAND) from exc
    return load_hand(name, side)


def _from_robot_hand(hand: Any, side: str) -> HandDescription:
    urdf = str(getattr(hand, "urdf_path", "") or "")
    if not urdf or not os.path.exists(urdf):
        raise HOIError(f"hand {getattr(hand, 'name', hand)!r} has no URDF at {urdf!r}",
                       "hand", UNKNOWN_HAND)
    table = _urdf_joint_table(urdf)
    names = list(getattr(hand, "joint_names", []) or [])
    desc = _description(str(getattr(hand, "name", Path(urdf).stem)),
                        str(getattr(hand, "side", side) or side), urdf, names, table)
    # The hand library's limits win over the URDF's (its YAML may narrow them).
    for key, attr in (("lower", "lower"), ("upper", "upper"), ("velocity", "velocity_limit")):
        value = getattr(hand, attr, None)
        if value is not None and np.shape(value) == (len(names),):
            setattr(desc, key, np.where(np.asarray(value, dtype=np.float64) > 0, value, np.inf)
                    if key == "velocity" else np.asarray(value, dtype=np.float64))
    return desc


def object_geometry(obj: Any, name: str = "object") -> ObjectGeometry:
    """Normalise an object: an :class:`ObjectGeometry` or a ``core.objects.ObjectModel``."""
    if isinstance(obj, ObjectGeometry):
        return obj
    prims = obj.primitives(0.0) if callable(getattr(obj, "primitives", None)) \
        else getattr(obj, "primitives", None)
    if not prims:
        raise InvalidInput(f"object {name!r} has no primitive parts", "object")
    hinge = getattr(obj, "hinge", None)
    return ObjectGeometry(primitives=[dict(p) for p in prims],
                          hinge=dict(hinge) if hinge else None,
                          mass=float(getattr(obj, "mass", 0.2) or 0.2),
                          name=str(getattr(obj, "id", "") or getattr(obj, "name", name)),
                          sdf_model=obj if callable(getattr(obj, "signed_distance", None))
                          else None)


def object_for_sequence(seq: Any) -> Optional[ObjectGeometry]:
    """Return the object of a sequence (``meta["object_spec"]`` or ``object_id``), or None."""
    spec = (getattr(seq, "meta", None) or {}).get("object_spec")
    if not spec and not getattr(seq, "object_id", ""):
        return None
    from ...core import objects  # imported late: the object library is optional here
    model = objects.object_from_spec(spec) if spec else objects.get_object(seq.object_id)
    return object_geometry(model, getattr(seq, "object_id", "") or "object")
