"""Build and compile the MuJoCo scene: the hands, their servos and welds, the object."""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import mujoco

from ...core.errors import InvalidInput
from .convex import convex_parts, mass_shares
from .description import (ActuatorSettings, CAT_HAND, CAT_OBJECT, CAT_OTHER, CAT_TABLE,
                          HandBinding, HandDescription, HandScene, OBJECT_MODES, ObjectBinding,
                          ObjectGeometry, PRIMITIVE_TYPES, SCENE_TEMPLATE, SIDES, SceneOptions,
                          resource_dir)
from .description import COLLISION_GROUP, REST_TOUCH_M


def _prepared_urdf(urdf_path: str, visual: bool = False) -> str:
    path = os.path.abspath(urdf_path)
    return _prepared_urdf_cached(path, os.path.getmtime(path), visual)


@functools.lru_cache(maxsize=32)
def _prepared_urdf_cached(urdf_path: str, mtime: float, visual: bool) -> str:
    """URDF text with the MuJoCo compiler settings the scene relies on.

    ``fusestatic`` off keeps the base and fingertip links as bodies; ``discardvisual``
    drops visual-only geoms (unless ``visual``) so the gate's geoms are collision geoms.
    Mesh file names become absolute (``package://`` resolved) and ``strippath`` is off, so
    meshes in sub-folders load, and two files of one name in two folders stay apart.
    """
    from ..retarget_kinematics import MUJOCO_MESH_FORMATS, resolve_mesh_path

    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot read URDF {urdf_path}: {exc}", "urdf") from exc
    for mesh in root.iter("mesh"):
        mesh.set("filename", resolve_mesh_path(urdf_path, mesh.get("filename", "")))
    for link in root.iter("link"):  # a visual MuJoCo cannot load is left out, not fatal
        for element in link.findall("visual"):
            if any(not os.path.isfile(m.get("filename")) or os.path.splitext(
                    m.get("filename"))[1].lower() not in MUJOCO_MESH_FORMATS
                   for m in element.iter("mesh")):
                link.remove(element)
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.Element("mujoco")
        root.insert(0, ext)
    compiler = ext.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(ext, "compiler")
    compiler.set("fusestatic", "false")
    compiler.set("discardvisual", "false" if visual else "true")
    compiler.set("balanceinertia", "true")
    compiler.set("strippath", "false")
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
        if options.visual and geom.contype == 0 and geom.conaffinity == 0:
            geom.material = hand_default.geom.material  # a URDF <visual>: drawn only
            continue
        if options.visual:
            geom.group = COLLISION_GROUP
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
    hand_spec = _hand_spec(desc.urdf_path, options.visual)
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


def _hand_spec(urdf_path: str, visual: bool) -> Any:
    try:
        hand_spec = mujoco.MjSpec.from_string(_prepared_urdf(urdf_path, visual))
    except ValueError as exc:  # MuJoCo's URDF importer
        raise InvalidInput(f"MuJoCo cannot read {urdf_path}: {exc}", "urdf") from exc
    hand_spec.meshdir = str(Path(urdf_path).resolve().parent)
    return hand_spec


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
    if kind == "mesh":  # one geom per convex part: MuJoCo collides each geom's hull
        parts = convex_parts(prim["vertices"], prim["faces"])
        for k, ((verts, faces), share) in enumerate(zip(parts, mass_shares(parts))):
            part = geom if k == 0 else body.add_geom(
                default=spec.find_default("object"), name=f"object/part{index}_{k}",
                type=geom.type, pos=list(geom.pos), quat=list(geom.quat),
                material=geom.material)
            mesh = spec.add_mesh(name=f"object/mesh{index}_{k}")
            mesh.uservert = verts.ravel().tolist()
            mesh.userface = faces.ravel().tolist()
            part.meshname, part.mass = mesh.name, mass * share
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
    excluded = _exclude_rest_self_contacts(spec, model, prefixes)
    model = _compile(spec)
    scene = _bind(model, hands, prefixes, obj, options)
    scene.excluded_pairs = excluded
    return scene


def _compile(spec: Any) -> Any:
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo reports bad geometry/URDF content as ValueError
        raise InvalidInput(f"MuJoCo cannot compile the scene: {exc}{_mesh_file_hint(spec, exc)}",
                           "scene") from exc


def _mesh_file_hint(spec: Any, exc: Exception) -> str:
    """Name the file behind a mesh that MuJoCo reports by its element name only."""
    text = str(exc)
    for mesh in spec.meshes:
        if mesh.file and f"'{mesh.name}'" in text and mesh.file not in text:
            return f" (mesh {mesh.name!r} is the file {mesh.file})"
    return ""


def _zero_pose(model: Any) -> Any:
    """Pose the hands at zero (joints at 0 within their limits, mimics following)."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    for j in range(model.njnt):
        if model.jnt_limited[j] and model.jnt_type[j] in (2, 3):  # slide / hinge
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = np.clip(0.0, lo, hi)
    for e in range(model.neq):  # URDF <mimic>: follower = c0 + c1 * leader
        if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and model.eq_obj2id[e] >= 0:
            c0, c1 = model.eq_data[e][:2]
            leader = data.qpos[model.jnt_qposadr[model.eq_obj2id[e]]]
            data.qpos[model.jnt_qposadr[model.eq_obj1id[e]]] = c0 + c1 * leader
    mujoco.mj_fwdPosition(model, data)
    return data


def _exclude_rest_self_contacts(spec: Any, model: Any,
                                prefixes: Dict[str, str]) -> Dict[str, List[tuple]]:
    """Exclude hand body pairs closer than REST_TOUCH_M at zero pose; return them per side.

    Real hands' collision meshes overlap or touch where neighbouring links meet (e.g. two
    knuckle housings): such a pair is in contact by construction, never by the motion.
    """
    model.geom_margin[:] = np.maximum(model.geom_margin, REST_TOUCH_M)  # free mode has 0
    data = _zero_pose(model)
    out: Dict[str, List[tuple]] = {side: [] for side in prefixes}
    for c in data.contact[:data.ncon] if data.ncon else []:
        b1, b2 = sorted(model.body(model.geom_bodyid[g]).name for g in c.geom)
        for side, prefix in prefixes.items():
            if (b1.startswith(prefix) and b2.startswith(prefix) and c.dist < REST_TOUCH_M
                    and (b1, b2) not in out[side]):
                out[side].append((b1, b2))
                spec.add_exclude(bodyname1=b1, bodyname2=b2)
    return out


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
