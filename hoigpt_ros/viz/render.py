"""Headless rendering of HOI sequences with MuJoCo (GIF, MP4 or PNG).

Each sequence becomes a MuJoCo model built with ``MjSpec``: a checkered table plane at
z = 0, one mocap body per hand capsule (:func:`hoigpt_ros.core.hand.hand_capsules`;
left hand blue, right hand orange, brighter while in contact) and one per object
primitive (or mesh, or a cloud of small spheres when the sequence carries only
``object_points``). Nothing is simulated: every frame sets the mocap poses, runs
``mj_kinematics`` and renders offscreen from one fixed camera framing the whole
sequence. A side-by-side comparison renders a second sequence into its own panel with
the same camera.

The OpenGL context is made here rather than by ``mujoco.Renderer`` so the backend can
fall back: EGL first (``MUJOCO_GL`` defaults to ``egl``), then OSMesa.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported anywhere below

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..core import hand as hand_model  # noqa: E402
from ..core import rotations as rot  # noqa: E402
from ..core.errors import INTERNAL_ERROR, HOIError, InvalidInput  # noqa: E402
from ..core.sequence import HAND_SIDES, HOISequence  # noqa: E402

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


# ------------------------------------------------------------------ pose helpers
def _quat_wxyz(rotmats: np.ndarray) -> np.ndarray:
    q = rot.matrix_to_quaternion(rotmats)  # (x, y, z, w)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _matrix_from_wxyz(quat: np.ndarray) -> np.ndarray:
    q = np.asarray(quat, dtype=np.float64)
    return rot.quaternion_to_matrix(np.concatenate([q[..., 1:], q[..., :1]], axis=-1))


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


# ------------------------------------------------------------------ object tracks
def _object_model(seq: HOISequence):
    """Return the object library model of the sequence, or None (unknown id)."""
    try:
        from ..core import objects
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
    art = seq.object[:, 9].astype(np.float64)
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
    local_rot = _matrix_from_wxyz(np.array([[p["quat"] for p in prims]
                                            for prims in per_frame]))
    trans, rotmat, _ = _split_object(seq)
    pos = np.einsum("tij,tkj->tki", rotmat, local_pos) + trans[:, None]
    quat = _quat_wxyz(rotmat[:, None] @ local_rot)
    return prims0, pos, quat


def _split_object(seq: HOISequence):
    feat = seq.object.astype(np.float64)
    return feat[:, :3], rot.rotation_6d_to_matrix(feat[:, 3:9]), feat[:, 9]


# ------------------------------------------------------------------ scene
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
            body = self.body("object_points", trans, _quat_wxyz(rotmat))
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


# ------------------------------------------------------------------ OpenGL
def _backend_order() -> List[str]:
    preferred = os.environ.get("MUJOCO_GL", "egl").strip().lower()
    order = [preferred] if preferred in ("egl", "osmesa") else []
    return order + [b for b in ("egl", "osmesa") if b not in order]


def _preload_triton() -> None:
    """Load triton (torch's compiler, if installed) before any GL context exists.

    Mesa's EGL/OSMesa drivers load their own LLVM; importing triton's native library
    after a context was created crashes the process (seen with torch 2.15 + mesa), so a
    later first use of ``torch.optim`` would segfault. Loading it first is harmless.
    """
    if "triton" in sys.modules or importlib.util.find_spec("triton") is None:
        return
    try:
        importlib.import_module("triton")
    except Exception:  # a broken triton install must not stop rendering
        pass


def create_gl_context(width: int, height: int) -> Tuple[str, Any]:
    """Make an offscreen OpenGL context current (EGL, then OSMesa); ``(backend, ctx)``."""
    _preload_triton()
    errors = []
    for backend in _backend_order():
        try:
            module = importlib.import_module(f"mujoco.{backend}")
            context = module.GLContext(width, height)
            context.make_current()
            return backend, context
        except Exception as exc:  # each backend fails in its own way (OSError, GLError...)
            errors.append(f"{backend}: {type(exc).__name__}: {exc}")
    raise HOIError("no headless OpenGL backend works (" + "; ".join(errors) + "); install "
                   "EGL (libegl1) or OSMesa (libosmesa6)", "render", INTERNAL_ERROR)


class _Panel:
    """Offscreen rendering state for one scene (needs a current GL context)."""

    def __init__(self, scene: _Scene, camera: Any, width: int, height: int) -> None:
        self.scene, self.camera = scene, camera
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self.option = mujoco.MjvOption()
        self.perturb = mujoco.MjvPerturb()
        self.mjv_scene = mujoco.MjvScene(scene.model, maxgeom=max(1000, 2 * scene.model.ngeom))
        self.context = mujoco.MjrContext(scene.model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        self.pixels = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, t: int) -> np.ndarray:
        self.scene.set_frame(t)
        mujoco.mjv_updateScene(self.scene.model, self.scene.data, self.option, self.perturb,
                               self.camera, mujoco.mjtCatBit.mjCAT_ALL, self.mjv_scene)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.context)
        mujoco.mjr_render(self.viewport, self.mjv_scene, self.context)
        mujoco.mjr_readPixels(self.pixels, None, self.viewport, self.context)
        return np.flipud(self.pixels).copy()  # OpenGL rows start at the bottom

    def free(self) -> None:
        self.context.free()


def framing_camera(scenes: Sequence[_Scene], aspect: float) -> Any:
    """Return a fixed camera that sees every body of every scene over the whole sequence."""
    low = np.min([s.bounds[0] for s in scenes], axis=0)
    high = np.max([s.bounds[1] for s in scenes], axis=0)
    low, high = np.minimum(low, high), np.maximum(low, high)
    centre = (low + high) / 2.0
    radius = max(float(np.linalg.norm(high - low)) / 2.0 + 0.08, 0.15)
    fovy = np.radians(45.0)
    fit = radius / np.sin(fovy / 2.0) * (1.0 if aspect >= 1.0 else 1.0 / aspect)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = centre
    camera.distance = fit * 0.85
    camera.azimuth = 150.0
    camera.elevation = -35.0
    return camera


# ------------------------------------------------------------------ frames
def _check_size(width: int, height: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, (int, np.integer)) or not MIN_SIZE <= value <= MAX_SIZE:
            raise InvalidInput(f"must be an integer in [{MIN_SIZE}, {MAX_SIZE}], got {value!r}",
                               name)


def output_frame_indices(seq: HOISequence, fps: Optional[float] = None) -> np.ndarray:
    """Source frame of every output frame when playing ``seq`` at ``fps`` (default: its own)."""
    if fps is None:
        return np.arange(seq.num_frames)
    if not np.isfinite(fps) or fps <= 0:
        raise InvalidInput(f"must be > 0, got {fps}", "fps")
    count = max(1, int(round(seq.duration * fps)))
    src = np.round(np.arange(count) / fps * seq.fps).astype(int)
    return np.minimum(src, seq.num_frames - 1)


def _panel_widths(width: int, panels: int) -> List[int]:
    base = width // panels
    widths = [base] * panels
    widths[-1] += width - base * panels
    if base < MIN_SIZE:
        raise InvalidInput(f"too narrow for {panels} panels", "width")
    return widths


def iter_frames(seqs: Sequence[HOISequence], frames: Sequence[Sequence[int]], width: int,
                height: int, progress: bool = False,
                info: Optional[Dict[str, Any]] = None) -> Iterator[np.ndarray]:
    """Yield (height, width, 3) uint8 images; panel ``i`` shows ``seqs[i]`` at ``frames[i]``.

    Panels sit side by side and share one camera; ``info['backend']`` receives the
    OpenGL backend used.
    """
    _check_size(width, height)
    widths = _panel_widths(width, len(seqs))
    scenes = [build_scene(s.validate(), w, height) for s, w in zip(seqs, widths)]
    camera = framing_camera(scenes, widths[0] / height)
    count = max(len(f) for f in frames)
    backend, context = create_gl_context(max(widths), height)
    if info is not None:
        info["backend"] = backend
    panels = []
    try:
        panels = [_Panel(s, camera, w, height) for s, w in zip(scenes, widths)]
        steps = range(count)
        if progress:
            from tqdm import tqdm
            steps = tqdm(steps, desc="render", unit="frame")
        for i in steps:
            images = [p.render(int(f[min(i, len(f) - 1)])) for p, f in zip(panels, frames)]
            yield np.concatenate(images, axis=1)
    finally:
        for panel in panels:
            panel.free()
        context.free()


def render_images(seq: HOISequence, frames: Optional[Sequence[int]] = None,
                  width: int = 640, height: int = 480,
                  other: Optional[HOISequence] = None) -> np.ndarray:
    """Render frames (default all) of ``seq`` (and ``other`` beside it) -> (N, H, W, 3)."""
    frames = list(range(seq.num_frames)) if frames is None else [int(f) for f in frames]
    for f in frames:
        if not 0 <= f < seq.num_frames:
            raise InvalidInput(f"frame {f} outside [0, {seq.num_frames})", "frames")
    seqs = [seq] + ([other] if other is not None else [])
    per_panel = [frames] + ([[min(f, other.num_frames - 1) for f in frames]]
                            if other is not None else [])
    return np.stack(list(iter_frames(seqs, per_panel, width, height)))


# ------------------------------------------------------------------ files
def output_format(path: str) -> str:
    """Return the format of ``path`` from its extension (gif, mp4 or png)."""
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise InvalidInput(f"extension must be one of {', '.join(FORMATS)}, got {path!r}",
                           "out")
    return ext


def _mp4_writer(path: str, fps: float):
    import imageio.v2 as imageio
    try:
        import imageio_ffmpeg  # noqa: F401  (the plugin imageio uses for MP4)
    except ImportError as exc:
        raise InvalidInput("MP4 output needs the imageio-ffmpeg package; write a .gif or "
                           ".png instead", "out") from exc
    return imageio.get_writer(path, fps=fps, codec="libx264", quality=7,
                              macro_block_size=1)


def render_to_file(seq: HOISequence, out: str, other: Optional[HOISequence] = None,
                   fps: Optional[float] = None, width: int = 640, height: int = 480,
                   strip: int = 1, progress: bool = True) -> RenderResult:
    """Render ``seq`` (and ``other`` side by side) to ``out`` (.gif, .mp4 or .png).

    ``fps`` is the output frame rate (default the sequence's; frames are resampled in
    time). A PNG holds the middle frame, or ``strip`` evenly spaced frames next to each
    other (each ``width`` x ``height``).
    """
    kind = output_format(out)
    _check_size(width, height)
    if int(strip) < 1:
        raise InvalidInput(f"must be >= 1, got {strip}", "strip")
    seqs = [seq] + ([other] if other is not None else [])
    rate = float(fps) if fps is not None else float(seq.fps)
    frames = [output_frame_indices(s, rate if fps is not None or s is not seq else None)
              for s in seqs]
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    info: Dict[str, Any] = {}
    if kind == "png":
        count = _write_png(seqs, frames, out, width, height, int(strip), info)
    else:
        count = _write_movie(seqs, frames, out, kind, rate, width, height, progress, info)
    return RenderResult(out, count, width * (int(strip) if kind == "png" else 1), height,
                        info.get("backend", ""))


def _write_png(seqs, frames, out: str, width: int, height: int, strip: int,
               info: Dict[str, Any]) -> int:
    import imageio.v2 as imageio
    longest = max(len(f) for f in frames)
    picks = (np.array([longest // 2]) if strip == 1
             else np.linspace(0, longest - 1, strip).round().astype(int))
    chosen = [[f[min(p, len(f) - 1)] for p in picks] for f in frames]
    images = list(iter_frames(seqs, chosen, width, height, info=info))
    imageio.imwrite(out, np.concatenate(images, axis=1))
    return len(images)


def _write_movie(seqs, frames, out: str, kind: str, fps: float, width: int, height: int,
                 progress: bool, info: Dict[str, Any]) -> int:
    import imageio.v2 as imageio
    if kind == "mp4":
        writer = _mp4_writer(out, fps)
    else:  # the pillow GIF plugin takes the frame duration in milliseconds
        writer = imageio.get_writer(out, mode="I", duration=1000.0 / fps, loop=0)
    count = 0
    try:
        for image in iter_frames(seqs, frames, width, height, progress, info):
            writer.append_data(image)
            count += 1
    finally:
        writer.close()
    return count
