"""The render scene of HOI sequences: hand capsules and object parts as mocap bodies."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Tuple

import mujoco
import numpy as np

from ...core import hand as hand_model
from ...core import rotations as rot
from ...core.errors import INTERNAL_ERROR, HOIError, InvalidInput
from ...core.sequence import ARTICULATION, HAND_SIDES, HOISequence, split_object_feature


FORMATS = ("gif", "mp4", "png")


HAND_RGBA = {"left": (0.25, 0.50, 0.95, 1.0), "right": (0.95, 0.50, 0.20, 1.0)}


CONTACT_GAIN = 1.35  # colour multiplier while the hand touches the object


OBJECT_RGBA = {"base": (0.55, 0.70, 0.55, 1.0), "moving": (0.75, 0.75, 0.45, 1.0)}


POINT_RGBA = (0.45, 0.65, 0.45, 1.0)


POINT_RADIUS = 0.004


MAX_POINTS = 600


MIN_SIZE, MAX_SIZE = 16, 4096


_GEOM_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
               "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
               "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID}


@dataclass
class RenderResult:
    """What :func:`render_to_file` wrote."""

    path: str
    frames: int
    width: int
    height: int
    backend: str


def _quat_z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) turning local +z onto ``direction`` (..., 3)."""
    length = np.linalg.norm(direction, axis=-1, keepdims=True)
    d = direction / np.maximum(length, 1e-12)
    q = np.concatenate([1.0 + d[..., 2:3], -d[..., 1:2], d[..., 0:1],
                        np.zeros_like(d[..., :1])], axis=-1)
    flipped = q[..., 0] < 1e-9  # direction = -z: any half turn about a horizontal axis
    q[flipped] = np.array([0.0, 1.0, 0.0, 0.0])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _hidden_frames(seq: HOISequence, side_index: int) -> np.ndarray:
    """(T,) bool: hands flagged absent (``meta['hand_absent']``) or with a null pose."""
    hidden = np.zeros(seq.num_frames, dtype=bool)
    absent = seq.meta.get("hand_absent")
    if absent is not None:
        flags = np.asarray(absent, dtype=bool)
        if flags.shape == (seq.num_frames, 2):
            hidden |= flags[:, side_index]
    d6 = seq.hand(HAND_SIDES[side_index])[:, 3:].reshape(seq.num_frames, -1, 6)
    hidden |= np.linalg.norm(d6[..., :3], axis=-1).min(axis=-1) < 1e-6
    return hidden


def _object_model(seq: HOISequence):
    """Return the object library model of the sequence, or None (unknown id)."""
    try:
        from ...core import objects
    except ImportError:  # pragma: no cover - the library ships with the package
        return None
    spec = seq.meta.get("object_spec")
    try:
        if spec:
            return objects.object_from_spec(spec)
        if seq.object_id and seq.object_id in objects.list_objects():
            return objects.get_object(seq.object_id)
    except HOIError:
        return None
    return None


def _articulations(model: Any, seq: HOISequence) -> np.ndarray:
    art = seq.object[:, ARTICULATION].astype(np.float64)
    if not getattr(model, "articulated", False):
        return np.zeros_like(art)
    low, high = model.articulation_range
    return np.clip(art, low, high)


PartPoses = Tuple[List[Dict[str, Any]], np.ndarray, np.ndarray]


def _object_part_poses(model: Any, seq: HOISequence) -> PartPoses:
    """Primitives (at frame 0) and their world poses pos (T, K, 3), quat (T, K, 4)."""
    art = _articulations(model, seq)
    prims0 = model.primitives(float(art[0]))
    if getattr(model, "articulated", False):
        per_frame = [model.primitives(float(a)) for a in art]
    else:
        per_frame = [prims0] * len(art)
    local_pos = np.array([[p["pos"] for p in prims] for prims in per_frame])  # (T, K, 3)
    local_rot = rot.quaternion_wxyz_to_matrix(np.array([[p["quat"] for p in prims]
                                                        for prims in per_frame]))
    trans, rotmat, _ = _split_object(seq)
    pos = np.einsum("tij,tkj->tki", rotmat, local_pos) + trans[:, None]
    quat = rot.matrix_to_quaternion_wxyz(rotmat[:, None] @ local_rot)
    return prims0, pos, quat


def _split_object(seq: HOISequence):
    return split_object_feature(seq.object.astype(np.float64))


@dataclass
class _Scene:
    """A compiled model of one sequence and the per-frame mocap poses."""

    model: Any
    data: Any
    pos: np.ndarray  # (T, B, 3) mocap positions
    quat: np.ndarray  # (T, B, 4)
    hand_geoms: Dict[str, np.ndarray] = field(default_factory=dict)
    hand_rgba: Dict[str, np.ndarray] = field(default_factory=dict)  # (T, 4) per side
    bounds: Tuple[np.ndarray, np.ndarray] = (np.zeros(3), np.zeros(3))

    def set_frame(self, t: int) -> None:
        """Pose every mocap body and hand colour for frame ``t``."""
        self.data.mocap_pos[:] = self.pos[t]
        self.data.mocap_quat[:] = self.quat[t]
        for side, geoms in self.hand_geoms.items():
            self.model.geom_rgba[geoms] = self.hand_rgba[side][t]
        mujoco.mj_kinematics(self.model, self.data)


class _SceneBuilder:
    """Accumulates mocap bodies and their pose tracks into an ``MjSpec``."""

    def __init__(self, width: int, height: int) -> None:
        self.spec = mujoco.MjSpec()
        self.spec.visual.global_.offwidth = width
        self.spec.visual.global_.offheight = height
        self.spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        self.spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
        self.pos: List[np.ndarray] = []  # (T, 3) per body
        self.quat: List[np.ndarray] = []
        self.geom_names: Dict[str, List[str]] = {}
        self._table()

    def _table(self) -> None:
        self.spec.add_texture(name="table", type=mujoco.mjtTexture.mjTEXTURE_2D,
                              builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                              rgb1=[0.82, 0.82, 0.80], rgb2=[0.72, 0.72, 0.70],
                              width=256, height=256)
        material = self.spec.add_material(name="table", texrepeat=[10, 10])
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table"
        self.spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.01],
                                     material="table", contype=0, conaffinity=0)
        # no shadows: they halve the frame rate of software (llvmpipe) GL
        self.spec.worldbody.add_light(pos=[0.3, -0.3, 2.0], dir=[-0.15, 0.15, -1.0],
                                      castshadow=False, diffuse=[0.7, 0.7, 0.7])
        self.spec.worldbody.add_light(pos=[-0.5, 0.5, 1.5], dir=[0.3, -0.3, -1.0],
                                      castshadow=False, diffuse=[0.3, 0.3, 0.3])

    def body(self, name: str, pos: np.ndarray, quat: np.ndarray):
        """Add a mocap body that follows ``pos`` (T, 3) / ``quat`` (T, 4)."""
        self.pos.append(pos)
        self.quat.append(quat)
        return self.spec.worldbody.add_body(name=name, mocap=True)

    def geom(self, body: Any, group: str, **kwargs: Any) -> None:
        """Add a visual-only geom to ``body``; ``group`` collects names for recolouring."""
        name = f"{group}_{sum(len(v) for v in self.geom_names.values())}"
        self.geom_names.setdefault(group, []).append(name)
        body.add_geom(name=name, contype=0, conaffinity=0, **kwargs)

    def add_hand(self, seq: HOISequence, side: str) -> None:
        """Capsule bodies of one hand."""
        k = HAND_SIDES.index(side)
        fk = hand_model.hand_fk_from_feature(seq.hand(side).astype(np.float64), side,
                                             float(seq.hand_scale[k]))
        p0, p1, radii = hand_model.capsule_endpoints(fk)
        half = np.median(np.linalg.norm(p1 - p0, axis=-1), axis=0) / 2.0  # rigid bones
        quat = _quat_z_to(p1 - p0)
        centre = (p0 + p1) / 2.0
        for c, name in enumerate(hand_model.CAPSULE_NAMES):
            body = self.body(f"{side}_{name}", centre[:, c], quat[:, c])
            self.geom(body, side, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      size=[float(radii[c]), max(float(half[c]), 1e-4), 0.0],
                      rgba=HAND_RGBA[side])

    def add_object(self, seq: HOISequence) -> bool:
        """Object bodies from the object library, else from ``object_points``."""
        model = _object_model(seq)
        if model is not None:
            prims, pos, quat = _object_part_poses(model, seq)
            for k, prim in enumerate(prims):
                body = self.body(f"object_{k}", pos[:, k], quat[:, k])
                self._object_geom(body, prim, k)
            return True
        if seq.object_points is not None and len(seq.object_points):
            trans, rotmat, _ = _split_object(seq)
            body = self.body("object_points", trans, rot.matrix_to_quaternion_wxyz(rotmat))
            points = seq.object_points
            stride = max(1, int(np.ceil(len(points) / MAX_POINTS)))
            for p in points[::stride]:
                self.geom(body, "object", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                          size=[POINT_RADIUS, 0, 0], pos=[float(v) for v in p],
                          rgba=POINT_RGBA)
            return True
        return False

    def _object_geom(self, body: Any, prim: Dict[str, Any], k: int) -> None:
        rgba = OBJECT_RGBA.get(prim.get("part", "base"), OBJECT_RGBA["base"])
        if prim["type"] == "mesh":
            mesh = self.spec.add_mesh(name=f"object_mesh_{k}")
            mesh.uservert = np.asarray(prim["vertices"], dtype=np.float64).ravel().tolist()
            mesh.userface = np.asarray(prim["faces"], dtype=np.int64).ravel().tolist()
            self.geom(body, "object", type=mujoco.mjtGeom.mjGEOM_MESH,
                      meshname=f"object_mesh_{k}", rgba=rgba)
            return
        if prim["type"] not in _GEOM_TYPES:
            raise InvalidInput(f"unsupported primitive type {prim['type']!r}", "object")
        size = np.zeros(3)
        values = np.asarray(prim["size"], dtype=np.float64).ravel()[:3]
        size[:len(values)] = values
        self.geom(body, "object", type=_GEOM_TYPES[prim["type"]], size=size.tolist(),
                  rgba=rgba)

    def build(self, seq: HOISequence) -> _Scene:
        """Compile the model and return the scene with its tracks."""
        try:
            model = self.spec.compile()
        except Exception as exc:  # MuJoCo reports compile errors as ValueError
            raise HOIError(f"cannot build the render scene: {exc}", "scene",
                           INTERNAL_ERROR) from exc
        data = mujoco.MjData(model)
        pos = np.stack(self.pos, axis=1) if self.pos else np.zeros((seq.num_frames, 0, 3))
        quat = np.stack(self.quat, axis=1) if self.quat else np.zeros((seq.num_frames, 0, 4))
        scene = _Scene(model, data, pos, quat)
        for k, side in enumerate(HAND_SIDES):
            names = self.geom_names.get(side, [])
            scene.hand_geoms[side] = np.array(
                [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names])
            scene.hand_rgba[side] = _hand_colours(seq, k, side)
        scene.bounds = (pos.reshape(-1, 3).min(axis=0), pos.reshape(-1, 3).max(axis=0))
        return scene


def _hand_colours(seq: HOISequence, k: int, side: str) -> np.ndarray:
    rgba = np.tile(np.asarray(HAND_RGBA[side]), (seq.num_frames, 1))
    touching = np.asarray(seq.contact, dtype=bool)[:, k]
    rgba[touching, :3] = np.minimum(rgba[touching, :3] * CONTACT_GAIN, 1.0)
    rgba[_hidden_frames(seq, k), 3] = 0.0  # MuJoCo skips geoms with alpha 0
    return rgba


def build_scene(seq: HOISequence, width: int, height: int) -> _Scene:
    """Build the MuJoCo scene of ``seq`` (both hands and the object) at a panel size."""
    builder = _SceneBuilder(width, height)
    for side in HAND_SIDES:
        builder.add_hand(seq, side)
    builder.add_object(seq)
    return builder.build(seq)
