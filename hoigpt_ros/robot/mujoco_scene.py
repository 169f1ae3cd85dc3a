"""MuJoCo scenes for replaying retargeted plans: robot hand(s), object and table (MjSpec).

The scene starts from the template ``sim/scenes/table_scene.xml`` (table plane at z = 0,
gravity, friction, lights, materials, integrator ``implicitfast`` at a 2 ms step) and adds:

* each robot hand from its URDF (``MjSpec.from_string`` with ``fusestatic`` off so the
  base and fingertip links stay bodies). URDF ``<mimic>`` tags arrive as joint equalities;
  every joint that is not a mimic follower gets a position actuator. The hand base gets a
  free joint and is welded to a mocap body that follows the retargeted wrist path.
* the object from its primitive parts: a mocap body (``object_mode='scripted'``, replayed
  kinematically along the plan) or a free body (``object_mode='free'``, dynamic). The
  moving parts of an articulated object sit in a child body on the hinge joint.

Hand bodies are gravity-compensated: the real wrist is held by an arm and the finger
servos of real hands hold their own weight, so gravity would only add a servo offset.
"""

from __future__ import annotations

import functools
import os

# Headless by default: mujoco picks its GL backend when first imported, and the replay
# video renders offscreen (EGL; use MUJOCO_GL=osmesa where EGL is missing).
os.environ.setdefault("MUJOCO_GL", "egl")
import xml.etree.ElementTree as ET  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Dict, List, Optional, Sequence  # noqa: E402

import numpy as np  # noqa: E402

from ..core.errors import HOIError, InvalidInput, UNKNOWN_HAND  # noqa: E402
from ..resources import share_path  # noqa: E402

import mujoco  # noqa: E402  (after numpy so import errors name mujoco clearly)

SCENE_TEMPLATE = "table_scene.xml"
OBJECT_MODES = ("scripted", "free", "none")
SIDES = ("left", "right")
# Geom categories used by the contact metrics (index into HandScene.geom_category).
CAT_OTHER, CAT_TABLE, CAT_OBJECT = -1, 0, 1
CAT_HAND = {"left": 2, "right": 3}
PRIMITIVE_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


# --------------------------------------------------------------------------- inputs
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


# --------------------------------------------------------------------------- outputs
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

    def make_data(self) -> Any:
        """Return a fresh ``mujoco.MjData`` for this scene."""
        return mujoco.MjData(self.model)


# --------------------------------------------------------------------------- resources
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
        from .hands import load_hand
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
    from ..core import objects  # imported late: the object library is optional here
    model = objects.object_from_spec(spec) if spec else objects.get_object(seq.object_id)
    return object_geometry(model, getattr(seq, "object_id", "") or "object")


# --------------------------------------------------------------------------- building
def _prepared_urdf(urdf_path: str) -> str:
    path = os.path.abspath(urdf_path)
    return _prepared_urdf_cached(path, os.path.getmtime(path))


@functools.lru_cache(maxsize=32)
def _prepared_urdf_cached(urdf_path: str, mtime: float) -> str:
    """URDF text with the MuJoCo compiler settings the scene relies on.

    ``fusestatic`` off keeps the base and fingertip links as bodies; ``discardvisual``
    drops visual-only geoms so every remaining geom is a collision geom.
    """
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot read URDF {urdf_path}: {exc}", "urdf") from exc
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.Element("mujoco")
        root.insert(0, ext)
    compiler = ext.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(ext, "compiler")
    compiler.set("fusestatic", "false")
    compiler.set("discardvisual", "true")
    compiler.set("balanceinertia", "true")
    return ET.tostring(root, encoding="unicode")


def _default_weld_data() -> np.ndarray:
    # The data vector's length changes between MuJoCo releases; take the MJCF default
    # (identity relative pose, torque scale 1) rather than writing the numbers by hand.
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="a" mocap="true"/><body name="b"><freejoint/>'
        '<geom size="0.01"/></body></worldbody><equality><weld body1="a" body2="b"/>'
        '</equality></mujoco>')
    return np.array(m.eq_data[0], dtype=np.float64)


def _root_link(hand_spec: Any, urdf_path: str) -> Any:
    bodies = [b for b in hand_spec.worldbody.bodies]
    if len(bodies) != 1:
        raise InvalidInput(f"{urdf_path} must have exactly one root link, has {len(bodies)}",
                           "urdf")
    return bodies[0]


def _style_hand(body: Any, settings: ActuatorSettings, options: SceneOptions,
                spec: Any) -> None:
    hand_default = spec.find_default("hand")
    for b in [body] + list(body.find_all(mujoco.mjtObj.mjOBJ_BODY)):
        b.gravcomp = 1.0
    for geom in body.find_all(mujoco.mjtObj.mjOBJ_GEOM):
        geom.friction = [options.friction * 1.2, 0.005, 0.0001]
        geom.condim = 4
        geom.material = hand_default.geom.material
        geom.contype, geom.conaffinity = 1, 1
        # Scripted replays step without contact forces, so a margin only widens what is
        # reported; a free replay keeps margin 0 so contacts act only on real touch.
        geom.margin = options.detection_margin if options.object_mode != "free" else 0.0
    for joint in body.find_all(mujoco.mjtObj.mjOBJ_JOINT):
        joint.armature = settings.armature
        # MuJoCo 4 stores damping as a polynomial (linear term first).
        joint.damping = [settings.damping] + [0.0] * (len(joint.damping) - 1)


def _add_hand(spec: Any, desc: HandDescription, options: SceneOptions) -> str:
    prefix = f"{desc.side}/"
    hand_spec = mujoco.MjSpec.from_string(_prepared_urdf(desc.urdf_path))
    hand_spec.meshdir = str(Path(desc.urdf_path).resolve().parent)
    spec.worldbody.add_body(name=f"{prefix}wrist_target", mocap=True)
    frame = spec.worldbody.add_frame()
    base = frame.attach_body(_root_link(hand_spec, desc.urdf_path), prefix, "")
    base.add_freejoint(name=f"{prefix}root")
    _style_hand(base, options.actuators, options, spec)
    weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name=f"{prefix}wrist_weld",
                             name1=f"{prefix}wrist_target", name2=base.name,
                             objtype=mujoco.mjtObj.mjOBJ_BODY)
    weld.data = _default_weld_data()
    weld.solref = [options.weld_timeconst, 1.0]
    return prefix


def _mimic_followers(spec: Any, prefix: str) -> Dict[str, tuple]:
    """Follower joint name -> (leader name, offset, multiplier) from joint equalities."""
    out = {}
    for eq in spec.equalities:
        if eq.type == mujoco.mjtEq.mjEQ_JOINT and eq.name1.startswith(prefix) and eq.name2:
            out[eq.name1] = (eq.name2, float(eq.data[0]), float(eq.data[1]))
    return out


def _add_hand_actuators(spec: Any, desc: HandDescription, prefix: str,
                        settings: ActuatorSettings) -> None:
    followers = _mimic_followers(spec, prefix)
    for name in desc.joint_names:
        joint = spec.joint(prefix + name)
        if joint is None:
            raise InvalidInput(f"joint {name!r} is not in {desc.urdf_path}", "joint_names")
        if prefix + name in followers:
            continue
        act = spec.add_actuator(name=prefix + name, target=prefix + name,
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=settings.kp)
        if settings.force_limit > 0:
            act.forcelimited = 1
            act.forcerange = [-settings.force_limit, settings.force_limit]


def _primitive_mass_weights(prims: List[Dict[str, Any]]) -> np.ndarray:
    vols = np.array([_primitive_volume(p) for p in prims], dtype=np.float64)
    vols = np.maximum(vols, 1e-9)
    return vols / vols.sum()


def _primitive_volume(prim: Dict[str, Any]) -> float:
    kind, size = prim["type"], np.asarray(prim.get("size", [0.0]), dtype=np.float64)
    if kind == "box":
        return float(8 * np.prod(size[:3]))
    if kind == "sphere":
        return float(4 / 3 * np.pi * size[0] ** 3)
    if kind == "cylinder":
        return float(np.pi * size[0] ** 2 * 2 * size[1])
    if kind == "capsule":
        return float(np.pi * size[0] ** 2 * 2 * size[1] + 4 / 3 * np.pi * size[0] ** 3)
    if kind == "ellipsoid":
        return float(4 / 3 * np.pi * np.prod(size[:3]))
    v = np.asarray(prim["vertices"], dtype=np.float64)[np.asarray(prim["faces"], dtype=int)]
    return float(abs(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()) / 6)


def _add_primitive(spec: Any, body: Any, prim: Dict[str, Any], index: int, mass: float,
                   moving: bool) -> None:
    kind = prim.get("type")
    if kind not in PRIMITIVE_TYPES:
        raise InvalidInput(f"unknown primitive type {kind!r} (part {index})", "object")
    geom = body.add_geom(default=spec.find_default("object"), name=f"object/part{index}",
                         type=PRIMITIVE_TYPES[kind], pos=list(prim.get("pos", [0, 0, 0])),
                         quat=list(prim.get("quat", [1, 0, 0, 0])), mass=mass)
    if moving:
        geom.material = "object_moving_mat"
    if kind == "mesh":
        mesh = spec.add_mesh(name=f"object/mesh{index}")
        mesh.uservert = np.asarray(prim["vertices"], dtype=np.float64).ravel().tolist()
        mesh.userface = np.asarray(prim["faces"], dtype=np.int32).ravel().tolist()
        geom.meshname = mesh.name
    else:
        size = list(np.asarray(prim["size"], dtype=np.float64).ravel()) + [0.0, 0.0]
        geom.size = size[:3]


def _add_object(spec: Any, obj: ObjectGeometry, mode: str) -> None:
    base = spec.worldbody.add_body(name="object/base", mocap=(mode == "scripted"))
    if mode == "free":
        base.add_freejoint(name="object/root")
    weights = _primitive_mass_weights(obj.primitives)
    moving_body = None
    for i, (prim, w) in enumerate(zip(obj.primitives, weights)):
        moving = prim.get("part", "base") == "moving" and obj.hinge is not None
        if moving and moving_body is None:
            moving_body = _add_hinge_body(base, obj.hinge)
        _add_primitive(spec, moving_body if moving else base, prim, i, obj.mass * w, moving)


def _add_hinge_body(base: Any, hinge: Dict[str, Any]) -> Any:
    body = base.add_body(name="object/moving")
    rng = hinge.get("range")
    joint = body.add_joint(name="object/hinge", type=mujoco.mjtJoint.mjJNT_HINGE,
                           axis=list(hinge.get("axis", [0, 0, 1])),
                           pos=list(hinge.get("origin", [0, 0, 0])))
    if rng is not None:
        joint.range = list(rng)
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    return body


def build_scene(hands: Sequence[HandDescription], obj: Optional[ObjectGeometry] = None,
                options: Optional[SceneOptions] = None) -> HandScene:
    """Compile a scene with ``hands`` (one per side), ``obj`` and the table plane."""
    options = options or SceneOptions()
    if options.object_mode not in OBJECT_MODES:
        raise InvalidInput(f"must be one of {OBJECT_MODES}, got {options.object_mode!r}",
                           "object_mode")
    sides = [h.side for h in hands]
    if len(set(sides)) != len(sides) or not set(sides) <= set(SIDES):
        raise InvalidInput(f"need at most one hand per side, got {sides}", "side")
    spec = mujoco.MjSpec.from_file(str(resource_dir("scenes") / SCENE_TEMPLATE))
    spec.option.timestep = options.timestep
    spec.geom("table").friction = [options.friction, 0.005, 0.0001]
    prefixes = {h.side: _add_hand(spec, h, options) for h in hands}
    for h in hands:
        _add_hand_actuators(spec, h, prefixes[h.side], options.actuators)
    if obj is not None and options.object_mode != "none":
        _add_object(spec, obj, options.object_mode)
    model = _compile(spec)
    _exclude_rest_self_contacts(spec, model, prefixes)
    model = _compile(spec)
    return _bind(model, hands, prefixes, obj, options)


def _compile(spec: Any) -> Any:
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo reports bad geometry/URDF content as ValueError
        raise InvalidInput(f"MuJoCo cannot compile the scene: {exc}", "scene") from exc


def _exclude_rest_self_contacts(spec: Any, model: Any, prefixes: Dict[str, str]) -> None:
    """Exclude hand body pairs that already touch in the neutral pose (structural overlap)."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    for j in range(model.njnt):
        if model.jnt_limited[j] and model.jnt_type[j] in (2, 3):  # slide / hinge
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = np.clip(0.0, lo, hi)
    mujoco.mj_fwdPosition(model, data)
    seen = set()
    for c in data.contact[:data.ncon] if data.ncon else []:
        b1, b2 = (model.body(model.geom_bodyid[g]).name for g in c.geom)
        same_hand = any(b1.startswith(p) and b2.startswith(p) for p in prefixes.values())
        if same_hand and c.dist < 0 and (b1, b2) not in seen:
            seen.add((b1, b2))
            spec.add_exclude(bodyname1=b1, bodyname2=b2)


def _bind(model: Any, hands: Sequence[HandDescription], prefixes: Dict[str, str],
          obj: Optional[ObjectGeometry], options: SceneOptions) -> HandScene:
    category = np.full(model.ngeom, CAT_OTHER, dtype=np.int64)
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    category[table] = CAT_TABLE
    bindings = {}
    for h in hands:
        bindings[h.side] = _bind_hand(model, h, prefixes[h.side])
        category[_subtree_geoms(model, bindings[h.side].base_body)] = CAT_HAND[h.side]
    obj_binding = None
    if obj is not None and options.object_mode != "none":
        obj_binding = _bind_object(model, obj, options.object_mode)
        category[_subtree_geoms(model, obj_binding.base_body)] = CAT_OBJECT
    return HandScene(model, bindings, obj_binding, table, category, options)


def _subtree_geoms(model: Any, root_body: int) -> np.ndarray:
    bodies = [b for b in range(model.nbody) if _is_descendant(model, b, root_body)]
    return np.flatnonzero(np.isin(model.geom_bodyid, bodies))


def _is_descendant(model: Any, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return root == 0


def _bind_hand(model: Any, desc: HandDescription, prefix: str) -> HandBinding:
    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)

    joint_ids = np.array([jid(n) for n in desc.joint_names], dtype=np.int64)
    act_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + n)
                        for n in desc.joint_names], dtype=np.int64)
    actuated = np.flatnonzero(act_ids >= 0)
    root = jid("root")
    base_body = int(model.jnt_bodyid[root])
    mocap_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{prefix}wrist_target")
    return HandBinding(
        description=desc, prefix=prefix, mocap_id=int(model.body_mocapid[mocap_body]),
        base_body=base_body, root_qpos=int(model.jnt_qposadr[root]), joint_ids=joint_ids,
        qpos_adr=model.jnt_qposadr[joint_ids].astype(np.int64),
        dof_adr=model.jnt_dofadr[joint_ids].astype(np.int64), actuated=actuated,
        actuator_ids=act_ids[actuated], mimic=_bind_mimic(model, base_body))


def _bind_mimic(model: Any, base_body: int) -> List[tuple]:
    """(follower qpos adr, leader qpos adr, offset, multiplier) for the hand's mimic joints."""
    out = []
    for e in range(model.neq):
        if model.eq_type[e] != mujoco.mjtEq.mjEQ_JOINT or model.eq_obj2id[e] < 0:
            continue
        follower, leader = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if _is_descendant(model, int(model.jnt_bodyid[follower]), base_body):
            out.append((int(model.jnt_qposadr[follower]), int(model.jnt_qposadr[leader]),
                        float(model.eq_data[e][0]), float(model.eq_data[e][1])))
    return out


def _bind_object(model: Any, obj: ObjectGeometry, mode: str) -> ObjectBinding:
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object/base")
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object/root")
    hinge = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object/hinge")
    return ObjectBinding(
        geometry=obj, mode=mode, base_body=body, mocap_id=int(model.body_mocapid[body]),
        free_qpos=int(model.jnt_qposadr[root]) if root >= 0 else -1,
        hinge_qpos=int(model.jnt_qposadr[hinge]) if hinge >= 0 else -1,
        hinge_dof=int(model.jnt_dofadr[hinge]) if hinge >= 0 else -1)


# --------------------------------------------------------------------------- state helpers
def set_hand_pose(scene: HandScene, data: Any, side: str, wrist_pos: np.ndarray,
                  wrist_quat_wxyz: np.ndarray, joints: np.ndarray) -> None:
    """Teleport a hand: base and mocap target at the wrist pose, joints at ``joints``."""
    hb = scene.hands[side]
    data.mocap_pos[hb.mocap_id] = wrist_pos
    data.mocap_quat[hb.mocap_id] = wrist_quat_wxyz
    data.qpos[hb.root_qpos:hb.root_qpos + 3] = wrist_pos
    data.qpos[hb.root_qpos + 3:hb.root_qpos + 7] = wrist_quat_wxyz
    q = np.asarray(joints, dtype=np.float64)
    data.qpos[hb.qpos_adr] = q
    for follower, leader, c0, c1 in hb.mimic:
        data.qpos[follower] = c0 + c1 * data.qpos[leader]
    data.qvel[hb.dof_adr] = 0.0
    data.qvel[scene.model.jnt_dofadr[scene.model.body_jntadr[hb.base_body]]
              + np.arange(6)] = 0.0
    data.ctrl[hb.actuator_ids] = q[hb.actuated]


def set_object_pose(scene: HandScene, data: Any, pos: np.ndarray, quat_wxyz: np.ndarray,
                    articulation: float = 0.0) -> None:
    """Place the object (mocap target when scripted, free joint when free)."""
    ob = scene.obj
    if ob is None:
        return
    if ob.mocap_id >= 0:
        data.mocap_pos[ob.mocap_id] = pos
        data.mocap_quat[ob.mocap_id] = quat_wxyz
    if ob.free_qpos >= 0:
        data.qpos[ob.free_qpos:ob.free_qpos + 3] = pos
        data.qpos[ob.free_qpos + 3:ob.free_qpos + 7] = quat_wxyz
        dof = scene.model.jnt_dofadr[scene.model.body_jntadr[ob.base_body]]
        data.qvel[dof:dof + 6] = 0.0
    if ob.hinge_qpos >= 0:
        data.qpos[ob.hinge_qpos] = articulation
        data.qvel[ob.hinge_dof] = 0.0


def object_state(scene: HandScene, data: Any) -> tuple:
    """Object (position (3,), quaternion w,x,y,z (4,), articulation) as simulated."""
    ob = scene.obj
    if ob is None:
        return np.zeros(3), np.array([1.0, 0, 0, 0]), 0.0
    art = float(data.qpos[ob.hinge_qpos]) if ob.hinge_qpos >= 0 else 0.0
    return data.xpos[ob.base_body].copy(), data.xquat[ob.base_body].copy(), art


def object_lowest_z(scene: HandScene, data: Any) -> float:
    """Lowest world z of the object's collision geoms (their bounding boxes; inf if none).

    Exact for boxes and spheres, a little low for tilted capsules/cylinders (their box
    corners) - a bound that only ever calls a resting object resting.
    """
    geoms = np.flatnonzero(scene.geom_category == CAT_OBJECT)
    if geoms.size == 0:
        return float("inf")
    aabb = scene.model.geom_aabb[geoms]  # (G, 6): centre, half sizes in the geom frame
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    centre_z = data.geom_xpos[geoms, 2] + np.einsum("gj,gj->g", rot[:, 2], aabb[:, :3])
    extent_z = np.einsum("gj,gj->g", np.abs(rot[:, 2]), aabb[:, 3:])
    return float(np.min(centre_z - extent_z))


# --------------------------------------------------------------------------- probe spheres
@dataclass
class ProbeSpheres:
    """Spheres inside a hand's collision geoms (their union lies inside the hand).

    A sphere of radius ``radius`` centred at ``local`` (in its geom's frame) penetrates an
    object by ``radius - sd(centre)``: a lower bound of the geom's true depth that, unlike
    MuJoCo's contact depth between two primitives, keeps growing as the geom goes deeper.
    """

    geoms: np.ndarray  # (P,) geom id
    local: np.ndarray  # (P, 3) centre in the geom frame
    radius: np.ndarray  # (P,)

    def world(self, data: Any) -> np.ndarray:
        """Sphere centres (P, 3) in the world at ``data``'s current kinematics."""
        mats = data.geom_xmat[self.geoms].reshape(-1, 3, 3)
        return data.geom_xpos[self.geoms] + np.einsum("pij,pj->pi", mats, self.local)


def _axis_points(half: float, radius: float) -> np.ndarray:
    """Centres along [-half + radius, half - radius] spaced at most ``radius`` apart."""
    reach = max(half - radius, 0.0)
    return np.linspace(-reach, reach, int(np.ceil(2 * reach / max(radius, 1e-6))) + 1)


def _geom_spheres(gtype: int, size: np.ndarray) -> tuple:
    """(centres (K, 3), radius) of spheres filling one primitive geom."""
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.zeros((1, 3)), float(size[0])
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r = float(size[0])
        z = _axis_points(float(size[1]) + r, r)
        return np.stack([0 * z, 0 * z, z], 1), r
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, half = float(size[0]), float(size[1])
        rho = min(r, half)
        z = _axis_points(half, rho)
        ring = r - rho
        if ring > 0.25 * rho:  # a flat disc: a ring of spheres reaches its rim
            ang = np.linspace(0, 2 * np.pi, max(6, int(np.ceil(2 * np.pi * ring / rho))),
                              endpoint=False)
            xy = np.r_[[[0.0, 0.0]], ring * np.stack([np.cos(ang), np.sin(ang)], 1)]
        else:
            xy = np.zeros((1, 2))
        pts = np.array([[x, y, zz] for x, y in xy for zz in z])
        return pts, rho
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        rho = float(np.min(size[:3]))
        axes = [_axis_points(float(h), rho) for h in size[:3]]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        return grid, rho
    return np.zeros((0, 3)), 0.0  # meshes/ellipsoids: covered by contact depth only


def probe_spheres(scene: HandScene, side: str) -> ProbeSpheres:
    """Probe spheres of one hand's collision geoms (see :class:`ProbeSpheres`)."""
    model = scene.model
    geoms, local, radius = [], [], []
    for g in np.flatnonzero(scene.geom_category == CAT_HAND[side]):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        pts, r = _geom_spheres(int(model.geom_type[g]), model.geom_size[g])
        if r <= 0 or len(pts) == 0:
            continue
        geoms += [g] * len(pts)
        local.append(pts)
        radius += [r] * len(pts)
    return ProbeSpheres(np.array(geoms, dtype=np.int64),
                        np.concatenate(local) if local else np.zeros((0, 3)),
                        np.array(radius, dtype=np.float64))
