"""Retargeting of MANO-style hand trajectories to robot hand joint trajectories.

Pipeline per hand side: human keypoints (T, 21, 3) in MANO order (``core.hand``) are
expressed in the human wrist frame, scaled by the hand's ``scaling`` and mapped onto the
robot links named in its YAML (the robot base frame is the wrist frame); a solver turns
them into actuated joint values; then a zero-phase low-pass (the one-pole filter with the
hand's ``low_pass_alpha`` run forward and backward, so it adds no lag), a per-joint velocity
bound (at :data:`VELOCITY_MARGIN` of the limit) and an optional resampling to ``rate_hz``.

:func:`retarget_sequence` then (``world_fit``, the default) makes the result object-aware in
the world (:func:`fit_in_world`): the robot is larger than the human hand but the object is
not, so it solves joints *and* a per-frame base offset that put the robot fingertips where
the human fingertips are in the world (fingertip spheres onto the object where the human
touches it), keeps the thicker robot fingers apart, and pushes the base out of any
remaining object/table penetration. ``wrist_poses`` is then the robot *base* pose (the human
wrist rotation, translated): where an arm or a mocap body must put the hand's root link.

Methods
    ``dls``: this project's batched whole-trajectory solver — damped Gauss-Newton on the
    weighted keypoint residuals with numpy FK of the URDF, every frame at once, joint
    limits by projection, a warm start from a coarse pass over every 8th frame, and a
    light smoothness prior toward each frame's neighbours.
    ``dex_position`` / ``dex_vector`` / ``dex_dexpilot``: dex-retargeting's per-frame
    SLSQP (``retarget_dex``), fed the same keypoints, post-processed the same way.
With ``method=None`` each hand uses its YAML's ``default_method`` (``hands.py``), chosen by
the issue's rule from the same-run ``hoigpt bench retarget``: ``dls`` where it beats
``dex_position`` and ``dex_vector`` on both speed and fingertip error (keypoint and
world-fit paths), otherwise the dex-retargeting method with the lowest error.
``DEFAULT_METHOD`` (``dls``) is only the fallback of a YAML without the key.
"""

from __future__ import annotations

import functools
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import yaml
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation, Slerp

from ..core.errors import HOIError, InvalidInput
from ..core.geometry import object_transform, signed_distance_world, to_object_frame
from ..core.hand import KEYPOINT_NAMES, NUM_KEYPOINTS, hand_fk_from_feature
from ..core.sequence import HOISequence
from .hands import FALLBACK_METHOD, RETARGET_METHODS, RobotHand, load_hand
from .retarget_dex import DexRetargeter

METHODS = RETARGET_METHODS
DEFAULT_METHOD = FALLBACK_METHOD
SIDE_CHOICES = ("right", "left", "both")
RESULT_FORMAT = 1
# The velocity bound sits below the limit so that resampling and the central differences
# of the reported velocities cannot land on (or over) the limit the gate checks.
VELOCITY_MARGIN = 0.9


# ---------------------------------------------------------------------------- result
@dataclass
class RetargetResult:
    """A robot hand joint trajectory for one side.

    ``positions``/``velocities`` (T, J) rad and rad/s in ``joint_names`` order,
    ``time_from_start`` (T,) s, ``wrist_poses`` (T, 7) world ``[x, y, z, qx, qy, qz, qw]``,
    ``fingertip_error_m`` (T,) mean distance between the robot fingertips and the scaled
    human fingertips (robot base frame).
    """

    hand: str
    side: str
    method: str
    joint_names: List[str]
    positions: np.ndarray
    velocities: np.ndarray
    time_from_start: np.ndarray
    wrist_poses: np.ndarray
    fingertip_error_m: np.ndarray
    meta: Dict[str, Any] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        """Number of trajectory points T."""
        return int(self.positions.shape[0])

    @property
    def mean_fingertip_error_mm(self) -> float:
        """Mean fingertip error over the trajectory in millimetres."""
        return float(np.mean(self.fingertip_error_m) * 1e3) if self.num_frames else 0.0

    @property
    def max_joint_velocity(self) -> float:
        """Largest absolute joint velocity (rad/s)."""
        return float(np.abs(self.velocities).max()) if self.velocities.size else 0.0

    def summary(self) -> str:
        """One line: frames, mean fingertip error (mm), max joint velocity."""
        return (f"{self.hand} {self.side} [{self.method}]: {self.num_frames} frames, "
                f"mean fingertip error {self.mean_fingertip_error_mm:.2f} mm, "
                f"max joint velocity {self.max_joint_velocity:.3f} rad/s")

    def to_dict(self) -> Dict[str, Any]:
        """Plain lists/scalars (YAML/JSON friendly)."""
        return {"format": RESULT_FORMAT, "hand": self.hand, "side": self.side,
                "method": self.method, "joint_names": list(self.joint_names),
                "positions": self.positions.tolist(), "velocities": self.velocities.tolist(),
                "time_from_start": self.time_from_start.tolist(),
                "wrist_poses": self.wrist_poses.tolist(),
                "fingertip_error_m": self.fingertip_error_m.tolist(), "meta": dict(self.meta)}

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "RetargetResult":
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(hand=str(data["hand"]), side=str(data["side"]),
                       method=str(data["method"]), joint_names=list(data["joint_names"]),
                       **{k: np.asarray(data[k], dtype=np.float64).reshape(shape(data))
                          for k, shape in _ARRAY_SHAPES.items()},
                       meta=dict(data.get("meta") or {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInput(f"not a retargeting result: {exc}", "result") from None

    def save(self, path: str) -> str:
        """Write ``.npz`` or ``.yaml``; returns the path."""
        ext = os.path.splitext(path)[1].lower()
        if ext == ".npz":
            data = self.to_dict()
            arrays = {k: np.asarray(data.pop(k)) for k in _ARRAY_SHAPES}
            np.savez(path, header=np.array(yaml.safe_dump(data)), **arrays)
        elif ext in (".yaml", ".yml"):
            with open(path, "w", encoding="utf-8") as fh:
                yaml.safe_dump(self.to_dict(), fh, sort_keys=False)
        else:
            raise InvalidInput(f"unsupported extension {ext!r} (use .npz or .yaml)", "out")
        return path

    @classmethod
    def load(cls, path: str) -> "RetargetResult":
        """Read a file written by :meth:`save`."""
        if not os.path.isfile(path):
            raise InvalidInput(f"no such file: {path}", "path")
        if path.lower().endswith(".npz"):
            with np.load(path, allow_pickle=False) as npz:
                data = yaml.safe_load(str(npz["header"]))
                data.update({k: npz[k] for k in _ARRAY_SHAPES})
        else:
            with open(path, "r", encoding="utf-8") as fh:
                data = yaml.safe_load(fh)
        if not isinstance(data, dict):
            raise InvalidInput(f"{path}: not a retargeting result", "path")
        return cls.from_dict(data)


def _frames(data: Dict[str, Any]) -> int:
    return len(data["time_from_start"])


_ARRAY_SHAPES = {
    "positions": lambda d: (_frames(d), len(d["joint_names"])),
    "velocities": lambda d: (_frames(d), len(d["joint_names"])),
    "time_from_start": lambda d: (_frames(d),),
    "wrist_poses": lambda d: (_frames(d), 7),
    "fingertip_error_m": lambda d: (_frames(d),),
}


# ---------------------------------------------------------------------------- inputs
def wrist_frame_keypoints(keypoints: np.ndarray, wrist_transforms: np.ndarray) -> np.ndarray:
    """Express world keypoints (T, 21, 3) in the wrist frames (T, 4, 4)."""
    rot, trans = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    return np.einsum("tji,tkj->tki", rot, keypoints - trans[:, None, :])


def wrist_poses_from_transforms(wrist_transforms: np.ndarray) -> np.ndarray:
    """(T, 7) ``[x, y, z, qx, qy, qz, qw]`` from (T, 4, 4)."""
    quat = Rotation.from_matrix(wrist_transforms[:, :3, :3]).as_quat()
    return np.concatenate([wrist_transforms[:, :3, 3], quat], axis=1)


def _sequence_fk(seq: HOISequence, side: str) -> Any:
    index = 0 if side == "left" else 1
    return hand_fk_from_feature(np.asarray(seq.hand(side), dtype=np.float64), side,
                                float(seq.hand_scale[index]))


def sequence_keypoints(seq: HOISequence, side: str):
    """Wrist-frame keypoints (T, 21, 3) and world wrist poses (T, 7) of one side of ``seq``."""
    fk = _sequence_fk(seq, side)
    transforms = np.asarray(fk.transforms)[:, 0]
    return (wrist_frame_keypoints(np.asarray(fk.keypoints), transforms),
            wrist_poses_from_transforms(transforms))


def _check_keypoints(keypoints: Any) -> np.ndarray:
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3) or kp.shape[0] < 1:
        raise InvalidInput(f"expected (T, {NUM_KEYPOINTS}, 3), got {kp.shape}", "keypoints")
    if not np.isfinite(kp).all():
        raise InvalidInput("contains NaN or infinite values", "keypoints")
    return kp


def robot_targets(keypoints: np.ndarray, hand: RobotHand) -> np.ndarray:
    """Targets (T, K, 3) of the hand's ``keypoint_links`` (dict order), robot base frame."""
    return hand.targets(keypoints)[:, hand.keypoint_indices]


# ---------------------------------------------------------------------------- solver
@dataclass
class DLSOptions:
    """Knobs of the batched damped least-squares solver."""

    iterations: int = 12
    coarse_iterations: int = 40
    coarse_stride: int = 8
    damping: float = 1e-4  # Levenberg term added to J^T W J (units of m^2/rad^2)
    smoothness: float = 1e-3  # weight of (q_t - mean(q_t-1, q_t+1)), Jacobi-style
    max_step: float = 0.4  # rad per iteration and joint
    tolerance: float = 1e-7  # stop when every frame's weighted squared error change is below


def _dls_iterations(hand: RobotHand, targets: np.ndarray, q: np.ndarray, iterations: int,
                    opts: DLSOptions, smooth: bool) -> np.ndarray:
    kin, links = hand.kinematics, list(hand.keypoint_links.values())
    weights = np.sqrt(np.array([hand.keypoint_weights[k] for k in hand.keypoint_links]))
    w = np.repeat(weights, 3)  # (3K,)
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    eye = np.eye(hand.num_joints)
    last_cost = np.inf
    for _ in range(iterations):
        pos, jac = kin.positions_and_jacobian(q, links)
        res = (targets - pos).reshape(q.shape[0], -1) * w
        jw = jac.reshape(q.shape[0], -1, hand.num_joints) * w[None, :, None] * free
        jw_t = jw.transpose(0, 2, 1)
        hess = jw_t @ jw + opts.damping * eye  # batched BLAS (einsum is slower here)
        grad = (jw_t @ res[..., None])[..., 0]
        if smooth and q.shape[0] > 2:
            neighbours = q.copy()
            neighbours[1:-1] = 0.5 * (q[:-2] + q[2:])
            hess = hess + opts.smoothness * eye
            grad = grad + opts.smoothness * (neighbours - q)
        step = np.linalg.solve(hess, grad[..., None])[..., 0] * free
        q = hand.clip(q + np.clip(step, -opts.max_step, opts.max_step))
        cost = float((res ** 2).sum())
        if abs(last_cost - cost) < opts.tolerance * q.shape[0]:
            break
        last_cost = cost
    return q


def solve_dls(hand: RobotHand, keypoints: np.ndarray, init: Optional[np.ndarray] = None,
              options: Optional[DLSOptions] = None) -> np.ndarray:
    """Joint values (T, J) for wrist-frame human keypoints (T, 21, 3), all frames at once.

    A coarse pass solves every ``coarse_stride``-th frame from ``init`` (default: the
    neutral pose) and its result, interpolated in time, warm-starts the full pass.
    """
    opts = options or DLSOptions()
    targets = robot_targets(keypoints, hand)
    count = targets.shape[0]
    start = hand.clip(np.asarray(init, dtype=np.float64) if init is not None
                      else hand.neutral())
    for joint, value in hand.hold_joints.items():
        start[..., hand.joint_names.index(joint)] = value
    coarse_idx = np.unique(np.r_[np.arange(0, count, max(opts.coarse_stride, 1)), count - 1])
    coarse = _dls_iterations(hand, targets[coarse_idx],
                             np.tile(start, (len(coarse_idx), 1)), opts.coarse_iterations,
                             opts, smooth=False)
    frames = np.arange(count)
    q0 = np.stack([np.interp(frames, coarse_idx, coarse[:, j])
                   for j in range(hand.num_joints)], axis=1)
    return _dls_iterations(hand, targets, q0, opts.iterations, opts, smooth=True)


# ---------------------------------------------------------------------------- post-processing
def zero_phase_lowpass(q: np.ndarray, alpha: float) -> np.ndarray:
    """One-pole low-pass ``y = a x + (1 - a) y_prev`` forward then backward (no lag)."""
    if alpha >= 1.0 or q.shape[0] < 2:
        return q
    b, a = [alpha], [1.0, alpha - 1.0]
    forward = lfilter(b, a, q, axis=0, zi=(1 - alpha) * q[:1])[0]
    return lfilter(b, a, forward[::-1], axis=0, zi=(1 - alpha) * forward[-1:])[0][::-1]


def bound_velocity(q: np.ndarray, max_velocity: np.ndarray, dt: float) -> np.ndarray:
    """Limit each step to ``max_velocity * dt`` (forward pass; keeps values within limits).

    Callers pass :data:`VELOCITY_MARGIN` times the limit: the gate's velocity check then has
    headroom for the later resampling and central-difference velocities.
    """
    out = q.copy()
    bound = np.asarray(max_velocity) * dt
    for t in range(1, out.shape[0]):
        out[t] = out[t - 1] + np.clip(out[t] - out[t - 1], -bound, bound)
    return out


def resample(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) ``values`` along time."""
    flat = values.reshape(values.shape[0], -1)
    cols = [np.interp(new_times, times, flat[:, i]) for i in range(flat.shape[1])]
    return np.stack(cols, axis=1).reshape((len(new_times),) + values.shape[1:])


def resample_poses(times: np.ndarray, poses: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Resample (T, 7) poses: linear translation, slerp rotation."""
    if len(times) < 2:
        return np.repeat(poses[:1], len(new_times), axis=0)
    slerp = Slerp(times, Rotation.from_quat(poses[:, 3:]))
    clipped = np.clip(new_times, times[0], times[-1])
    return np.concatenate([resample(times, poses[:, :3], clipped),
                           slerp(clipped).as_quat()], axis=1)


def fingertip_errors(hand: RobotHand, q: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """(T,) mean distance (m) between robot fingertips and scaled human fingertips."""
    tips = hand.fingertip_positions(q)
    idx = [KEYPOINT_NAMES.index(k) for k in hand.fingertip_keypoints]
    return np.linalg.norm(tips - hand.targets(keypoints)[:, idx], axis=-1).mean(axis=1)


# ---------------------------------------------------------------------------- world fit
# A robot hand is larger than a human one (Allegro ~1.4x) but the object is not, so with
# its base at the human wrist the scaled fingers reach through the object. The world fit
# therefore solves, per frame, the joints *and* a base offset d (wrist frame) so that the
# robot fingertips land where the human fingertips are in the world (moved out of the
# object, and spread where robot fingers are too thick to sit as close as human ones); a
# finger-finger clearance term keeps the thicker robot fingers apart, and a collision
# proxy read from the URDF then pushes the base out of any remaining object/table
# penetration.
@dataclass
class WorldFitOptions:
    """Knobs of the object-aware world-space fit (lengths in m)."""

    iterations: int = 10
    offset_damping: float = 1e-3  # Levenberg term on the base offset d
    offset_smoothness: float = 1.0  # weight of (d_t - mean(d_t-1, d_t+1)), Jacobi-style
    posture_weight: float = 1e-4  # pull toward the shape-preserving (scaled) solution
    max_step: float = 0.3  # rad per iteration and joint
    max_offset_step: float = 0.05  # m per iteration
    contact_band_m: float = 0.02  # human tips closer than this to the object are contacts
    fade_band_m: float = 0.02  # the fingertip-radius shift fades out over this much more
    push_iterations: int = 3  # collision push-out passes
    push_margin_m: float = 0.002  # clearance added to each push (m)
    tolerated_depth_m: float = 0.004  # proxy penetration left alone (m)
    tip_surface_offset_m: float = 0.0  # extra clearance of contact tips off the surface (m)
    contact_squeeze_m: float = 0.001  # contact spheres sit this far into the surface (m)
    tip_gap_m: float = 0.003  # clearance between neighbouring robot fingertip spheres (m)
    pull_band_m: float = 0.015  # gaps to the object closed where the labels say contact (m)
    separation_passes: int = 3  # spread-then-unpenetrate passes over the tip targets
    clearance_weight: float = 3.0  # finger-finger clearance residuals vs fingertip ones
    resolve_iterations: int = 6  # collision-resolution passes on joints and base offset
    object_depth_goal_m: float = 0.002  # proxy spheres pressed deeper are pushed out (m)
    self_gap_goal_m: float = 0.002  # clearance sought between spheres of two fingers (m)
    resolve_damping: float = 1e-4  # Levenberg term of the resolution steps
    resolve_offset_damping: float = 1e-3  # ... on the base offset (joints move first)


@dataclass
class CollisionProxy:
    """Spheres standing in for a hand's URDF collision geometry: link, centre, radius."""

    links: List[str]
    centers: np.ndarray  # (P, 3) in each link's frame
    radii: np.ndarray  # (P,)


def _collision_points(geom: ET.Element, origin: np.ndarray) -> List[Tuple[np.ndarray, float]]:
    """Sphere centres/radii covering one URDF collision primitive (in the link frame)."""
    def place(local: np.ndarray) -> np.ndarray:
        return origin[:3, :3] @ local + origin[:3, 3]

    sphere, cyl, box = geom.find("sphere"), geom.find("cylinder"), geom.find("box")
    if sphere is not None:
        return [(place(np.zeros(3)), float(sphere.get("radius", "0")))]
    if cyl is not None:
        radius, length = float(cyl.get("radius", "0")), float(cyl.get("length", "0"))
        count = max(2, int(np.ceil(length / max(radius, 1e-3))) + 1)
        return [(place(np.array([0.0, 0.0, z])), radius)
                for z in np.linspace(-length / 2, length / 2, count)]
    if box is not None:  # a grid on each face, zero radius
        size = np.array([float(v) for v in box.get("size", "0 0 0").split()])
        grid = np.stack(np.meshgrid(*[np.linspace(-0.5, 0.5, 5)] * 3, indexing="ij"),
                        -1).reshape(-1, 3)
        surface = grid[np.abs(grid).max(axis=1) >= 0.5 - 1e-9] * size
        return [(place(p), 0.0) for p in surface]
    return []


@functools.lru_cache(maxsize=16)
def collision_proxy(urdf_path: str) -> CollisionProxy:
    """Sphere proxy of every ``<collision>`` sphere/cylinder/box in the URDF."""
    from .retarget_kinematics import _origin
    try:
        root = ET.parse(urdf_path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot parse URDF {urdf_path}: {exc}", "urdf") from None
    links, centers, radii = [], [], []
    for link in root.findall("link"):
        for coll in link.findall("collision"):
            geom = coll.find("geometry")
            if geom is None:
                continue
            for center, radius in _collision_points(geom, _origin(coll, "collision")):
                links.append(link.get("name", ""))
                centers.append(center)
                radii.append(radius)
    return CollisionProxy(links, np.reshape(centers, (-1, 3)), np.asarray(radii))


def proxy_points(hand: RobotHand, q: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Proxy sphere centres (T, P, 3) in the base frame for joints (T, J), and radii (P,)."""
    proxy = collision_proxy(hand.urdf_path)
    frames = hand.kinematics.forward(q)
    rot = np.stack([frames[n][:, :3, :3] for n in proxy.links], axis=1)
    trans = np.stack([frames[n][:, :3, 3] for n in proxy.links], axis=1)
    return np.einsum("tpij,pj->tpi", rot, proxy.centers) + trans, proxy.radii


@functools.lru_cache(maxsize=32)
def _finger_radius_cached(urdf_path: str, yaml_path: str, side: str) -> float:
    hand = load_hand(yaml_path, side)
    proxy = collision_proxy(urdf_path)
    tips = hand.fingertip_positions(hand.neutral()[None])[0]
    centers, _ = proxy_points(hand, hand.neutral()[None])
    gap = np.abs(np.linalg.norm(centers[0][:, None] - tips[None], axis=-1)
                 - proxy.radii[:, None])  # ~0 for a sphere whose surface holds the tip
    best = np.argmin(np.where(proxy.radii[:, None] > 0, gap, np.inf), axis=0)
    return float(np.max(proxy.radii[best])) if proxy.radii.max(initial=0) > 0 else 0.0


def finger_radius(hand: RobotHand) -> float:
    """Radius (m) of the robot fingertip spheres (the proxy sphere at each fingertip)."""
    return _finger_radius_cached(hand.urdf_path, hand.yaml_path, hand.side)


def sequence_object(seq: HOISequence) -> Optional[Any]:
    """Return the ``core.objects`` model of ``seq`` (``meta['object_spec']``/``object_id``)."""
    from ..core import objects
    spec = (seq.meta or {}).get("object_spec")
    if spec:
        return objects.object_from_spec(spec)
    if seq.object_id:
        try:
            return objects.get_object(seq.object_id)
        except (HOIError, KeyError):  # not a library object: fit without object awareness
            return None
    return None


def contact_aware_tips(tips_world: np.ndarray, radius: float, obj: Any,
                       obj_feats: Optional[np.ndarray],
                       opts: WorldFitOptions) -> np.ndarray:
    """Robot fingertip targets (T, F, 3) in the world from human fingertips.

    Both fingertip points are the ends of the fingers, so a target is the human tip,
    moved out of the object when the human tip is inside it and, near the object, a
    further ``opts.tip_surface_offset_m`` along the normal; tips closer together than two
    robot finger radii (``radius``) are spread apart; none goes below the table.
    """
    offset = opts.tip_surface_offset_m
    out = tips_world.copy()
    has_object = obj is not None and obj_feats is not None
    if has_object:
        sd, _, normal = signed_distance_world(obj, tips_world, obj_feats)
        sd = np.asarray(sd)
        fade = np.clip((opts.contact_band_m + opts.fade_band_m - sd) / opts.fade_band_m,
                       0.0, 1.0)
        out = out + np.asarray(normal) * (offset * fade + np.clip(-sd, 0.0, None))[..., None]
    # Human fingertips sit closer together than robot fingertip spheres can: spread them
    # to one robot tip diameter apart (else the robot fingers collide), then back out of
    # the object where spreading pushed a tip in.
    for _ in range(opts.separation_passes):
        out = separate_points(out, 2.0 * radius + opts.tip_gap_m)
        if has_object:
            sd, _, normal = signed_distance_world(obj, out, obj_feats)
            out = out + np.asarray(normal) * np.clip(-np.asarray(sd), 0.0, None)[..., None]
    out[..., 2] = np.maximum(out[..., 2], offset)
    return out


def pad_contact_targets(tips_world: np.ndarray, radius: float, obj: Any,
                        obj_feats: Optional[np.ndarray], opts: WorldFitOptions
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """Fingertip-sphere centre targets (T, F, 3, world) and their weights (T, F) in [0, 1].

    Where a human fingertip touches the object (within ``contact_band_m``, fading out over
    ``fade_band_m``) the robot fingertip sphere should touch it too: its centre goes to the
    surface point nearest the human tip, ``radius - contact_squeeze_m`` out along the normal.
    """
    if obj is None or obj_feats is None or radius <= 0:
        return tips_world.copy(), np.zeros(tips_world.shape[:2])
    sd, _, normal = signed_distance_world(obj, tips_world, obj_feats)
    sd, normal = np.asarray(sd), np.asarray(normal)
    weight = np.clip((opts.contact_band_m + opts.fade_band_m - sd) / opts.fade_band_m, 0, 1)
    centers = tips_world + normal * (radius - opts.contact_squeeze_m - sd)[..., None]
    return centers, weight


def separate_points(points: np.ndarray, min_distance: float) -> np.ndarray:
    """Push every pair of (T, F, 3) points closer than ``min_distance`` apart, half each."""
    diff = points[:, :, None] - points[:, None, :]  # (T, F, F, 3)
    dist = np.linalg.norm(diff, axis=-1)
    deficit = np.where(dist > 1e-9, np.clip(min_distance - dist, 0.0, None), 0.0)
    direction = diff / np.maximum(dist, 1e-9)[..., None]
    return points + 0.5 * np.einsum("tfg,tfgi->tfi", deficit, direction)


def finger_chains(hand: RobotHand, depth: int = 3) -> List[List[str]]:
    """Per fingertip: the tip link and its ``depth`` parent links (tip first)."""
    parent = {j.child: j.parent for j in hand.kinematics.model.joints}
    chains = []
    for tip in hand.fingertip_links:
        chain = [tip]
        while len(chain) <= depth and chain[-1] in parent \
                and parent[chain[-1]] != hand.kinematics.model.root:
            chain.append(parent[chain[-1]])
        chains.append(chain)
    return chains


@functools.lru_cache(maxsize=32)
def _finger_pair_matrix(chain_lengths: Tuple[int, ...]) -> np.ndarray:
    """Difference weights (P, L) of every pair of bone points on different fingers.

    Each finger's chain (tip first, ``chain_lengths`` links) is sampled at its links and a
    third and two thirds along each bone; row ``p`` of the result maps the chains' link
    positions (L, 3), concatenated, to ``point_a - point_b`` of pair ``p``. Built once per
    chain layout so the solver's iterations are two matrix products.
    """
    total = int(sum(chain_lengths))
    rows, finger = [], []
    start = 0
    for f, length in enumerate(chain_lengths):
        for i in range(length):
            for w in ((0.0, 1 / 3, 2 / 3) if i + 1 < length else (0.0,)):
                row = np.zeros(total)
                row[start + i] += 1 - w
                row[start + min(i + 1, length - 1)] += w
                rows.append(row)
                finger.append(f)
        start += length
    samples, finger = np.stack(rows), np.array(finger)
    ia, ib = np.triu_indices(len(finger), 1)
    keep = finger[ia] != finger[ib]
    return samples[ia[keep]] - samples[ib[keep]]


def _finger_clearance_terms(pos: np.ndarray, jac: np.ndarray, chains: List[List[str]],
                            min_distance: float, weight: float
                            ) -> Tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton (hessian (T, J, J), gradient (T, J)) pushing fingers apart.

    Residual per pair of bone points on different fingers: ``min_distance - |pa - pb|``
    where positive (robot fingers are thicker than human ones and would collide).
    ``pos``/``jac`` are the positions/Jacobians of the chains' links, concatenated.
    """
    pairs = _finger_pair_matrix(tuple(len(c) for c in chains))  # (P, L)
    diff = pairs @ pos  # (T, P, 3)
    dist = np.linalg.norm(diff, axis=-1)
    count, joints = pos.shape[0], jac.shape[-1]
    hess, grad = np.zeros((count, joints, joints)), np.zeros((count, joints))
    t, p = np.nonzero(dist < min_distance)  # only the violated pairs cost anything
    if t.size == 0:
        return hess, grad
    res = (min_distance - dist[t, p]) * weight
    unit = diff[t, p] / np.maximum(dist[t, p], 1e-9)[:, None]
    # d(pa - pb)/dq of each violated pair: its pair row applied to that frame's Jacobians.
    pair_jac = (pairs[p][:, None, :] @ jac[t].reshape(t.size, pairs.shape[1], -1))
    row = (unit[:, None, :] @ pair_jac.reshape(t.size, 3, joints))[:, 0] * weight
    # np.nonzero returns t sorted, so per-frame sums are contiguous segments.
    frames, starts = np.unique(t, return_index=True)
    hess[frames] = np.add.reduceat(row[:, :, None] * row[:, None, :], starts, axis=0)
    grad[frames] = np.add.reduceat(row * res[:, None], starts, axis=0)
    return hess, grad


def solve_world_fit(hand: RobotHand, q_shape: np.ndarray, tip_targets: np.ndarray,
                    options: Optional[WorldFitOptions] = None,
                    pad_targets: Optional[np.ndarray] = None,
                    pad_weight: Optional[np.ndarray] = None
                    ) -> Tuple[np.ndarray, np.ndarray]:
    """Joints (T, J) and base offsets (T, 3) putting the fingertips on ``tip_targets``.

    ``tip_targets`` (T, F, 3) are in the (unshifted) base frame; ``q_shape`` is the
    shape-preserving solution, used as start and as a weak posture prior. Damped
    Gauss-Newton on ``[q, d]`` with the offset smoothed over neighbouring frames.
    ``pad_targets`` (T, F, 3, same frame) are targets of the fingertip sphere centres,
    blended in with ``pad_weight`` (T, F) (the fingertip point keeps ``1 - pad_weight``).
    """
    opts = options or WorldFitOptions()
    count, joints = q_shape.shape
    tips = len(hand.fingertip_links)
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    q = q_shape.copy()
    chains = finger_chains(hand)
    links = [n for chain in chains for n in chain]
    tip_rows = np.cumsum([0] + [len(c) for c in chains[:-1]])  # each chain starts at its tip
    radius = finger_radius(hand)
    rest = hand.kinematics.link_positions(hand.neutral()[None], links)[0]
    pad_frac = radius / np.linalg.norm(rest[tip_rows] - rest[tip_rows + 1], axis=1).clip(1e-6)
    w_pad = np.zeros((count, tips)) if pad_weight is None else np.asarray(pad_weight)
    pad_targets = tip_targets if pad_targets is None else pad_targets
    w_rows = np.sqrt(np.concatenate([1.0 - w_pad, w_pad], axis=1))[..., None]  # (T, 2F, 1)
    targets2 = np.concatenate([tip_targets, pad_targets], axis=1)
    clearance = 2.0 * finger_radius(hand) + opts.tip_gap_m
    d = (tip_targets - hand.fingertip_positions(q)).mean(axis=1)
    jac_d = np.tile(np.eye(3), (2 * tips, 1))[None] * np.repeat(w_rows, 3, axis=1)
    reg = np.diag(np.r_[np.full(joints, 1e-6 + opts.posture_weight),
                        np.full(3, opts.offset_damping + opts.offset_smoothness)])
    for _ in range(opts.iterations):
        pos_all, jac_all = hand.kinematics.positions_and_jacobian(q, links)
        frac = pad_frac[None, :, None]
        pos = np.concatenate([pos_all[:, tip_rows], pos_all[:, tip_rows] + frac * (
            pos_all[:, tip_rows + 1] - pos_all[:, tip_rows])], axis=1)
        jac = np.concatenate([jac_all[:, tip_rows], jac_all[:, tip_rows] + frac[..., None] * (
            jac_all[:, tip_rows + 1] - jac_all[:, tip_rows])], axis=1) * w_rows[..., None]
        res = ((targets2 - pos - d[:, None]) * w_rows).reshape(count, -1)
        full = np.concatenate([jac.reshape(count, -1, joints) * free, jac_d], axis=2)
        full_t = full.transpose(0, 2, 1)
        hess = full_t @ full + reg  # batched BLAS, much faster than einsum here
        grad = (full_t @ res[..., None])[..., 0]
        neighbours = d.copy()
        if count > 2:
            neighbours[1:-1] = 0.5 * (d[:-2] + d[2:])
        grad[:, :joints] += opts.posture_weight * (q_shape - q)
        c_hess, c_grad = _finger_clearance_terms(pos_all, jac_all, chains, clearance,
                                                 opts.clearance_weight)
        hess[:, :joints, :joints] += c_hess * np.outer(free, free)
        grad[:, :joints] += c_grad * free
        grad[:, joints:] += opts.offset_smoothness * (neighbours - d)
        step = np.linalg.solve(hess, grad[..., None])[..., 0]
        q = hand.clip(q + np.clip(step[:, :joints] * free, -opts.max_step, opts.max_step))
        d = d + np.clip(step[:, joints:], -opts.max_offset_step, opts.max_offset_step)
    return q, d


def _object_bounds(obj: Any, obj_feats: np.ndarray) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Object-frame box (lo, hi) holding the object at every articulation of the sequence."""
    art = np.asarray(object_transform(obj_feats)[2], dtype=np.float64).reshape(-1)
    stride = max(len(art) // 16, 1)
    samples = np.unique(np.r_[np.linspace(art.min(), art.max(), 9), art[::stride]])
    try:
        boxes = [obj.bounding_box(float(a)) for a in samples]
    except (NotImplementedError, AttributeError, HOIError):
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def proxy_signed_distance(obj: Any, world: np.ndarray, obj_feats: np.ndarray,
                          reach: float) -> Tuple[np.ndarray, np.ndarray]:
    """Signed distance (T, P) and normal (T, P, 3) of world points (T, P, 3) to the object.

    Only points within ``reach`` of the object's bounding box are queried exactly (most
    of a hand's collision spheres are far from the object); the others get their distance
    to that box, a lower bound of the true distance, and a zero normal. Callers use the
    result only where it is below ``reach``, so the answer there is exact.
    """
    bounds = _object_bounds(obj, obj_feats)
    if bounds is None:
        sd, _, normal = signed_distance_world(obj, world, obj_feats)
        return np.asarray(sd), np.asarray(normal)
    local = to_object_frame(world, obj_feats)
    outside = np.maximum(np.maximum(bounds[0] - local, local - bounds[1]), 0.0)
    sd = np.linalg.norm(outside, axis=-1)
    normal = np.zeros(world.shape)
    t, p = np.nonzero(sd <= reach)
    if t.size:
        near_sd, _, near_normal = signed_distance_world(obj, world[t, p][:, None],
                                                        obj_feats[t])
        sd[t, p] = np.asarray(near_sd)[:, 0]
        normal[t, p] = np.asarray(near_normal)[:, 0]
    return sd, normal


def _penetration_push(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                      obj: Any, obj_feats: Optional[np.ndarray],
                      opts: WorldFitOptions) -> np.ndarray:
    """World translation (T, 3) that lifts the proxy out of its deepest penetration."""
    centers, radii = proxy_points(hand, q)
    world = np.einsum("tij,tpj->tpi", rot_w, centers) + pos_w[:, None]
    push = np.zeros((q.shape[0], 3))
    table = radii - world[..., 2]  # (T, P) depth below the table plane
    if obj is not None and obj_feats is not None:
        reach = float(radii.max(initial=0.0)) + opts.tolerated_depth_m + 0.01
        sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
        depth = radii - sd
        worst = np.argmax(depth, axis=1)
        rows = np.arange(q.shape[0])
        amount = depth[rows, worst] - opts.tolerated_depth_m
        on = amount > 0
        push[on] = np.asarray(normal)[rows, worst][on] * (amount[on, None]
                                                          + opts.push_margin_m)
    lift = table.max(axis=1) - opts.tolerated_depth_m
    push[:, 2] = np.maximum(push[:, 2], np.where(lift > 0, lift + opts.push_margin_m, 0.0))
    return push


def _contact_pull(hand: RobotHand, q: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                  obj: Any, obj_feats: Optional[np.ndarray], contact: np.ndarray,
                  opts: WorldFitOptions) -> np.ndarray:
    """World translation (T, 3) closing a small gap to the object where the human touches it.

    Humans often hold with finger sides or the palm, which the fingertip targets do not
    place; where the labels say contact and the nearest proxy sphere is within
    ``pull_band_m`` of the surface, the base moves that gap (less ``contact_squeeze_m``)
    towards it.
    """
    pull = np.zeros((q.shape[0], 3))
    if obj is None or obj_feats is None or not contact.any():
        return pull
    centers, radii = proxy_points(hand, q)
    world = np.einsum("tij,tpj->tpi", rot_w, centers) + pos_w[:, None]
    reach = float(radii.max(initial=0.0)) + opts.pull_band_m + 0.01
    sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
    gap = sd - radii
    rows = np.arange(q.shape[0])
    nearest = np.argmin(gap, axis=1)
    amount = gap[rows, nearest] + opts.contact_squeeze_m
    on = contact & (amount > 0) & (amount < opts.pull_band_m)
    pull[on] = -np.asarray(normal)[rows, nearest][on] * amount[on, None]
    return pull


# Collision resolution on the robot's own collision proxy. The fingertip targets and the
# finger-finger clearance act on bone lines; the pushes above move the base only. Where a
# hand wraps an object (or pinches it) the robot's longer fingers still pass through it
# or through each other, and no base translation can fix both sides. So, at the frames
# where some proxy sphere is too deep in the object, the table or another finger, damped
# Gauss-Newton steps on the joints *and* the base offset move exactly those spheres out.
@dataclass
class ProxyLayout:
    """Per-hand constants of the proxy: joint ancestry, finger pairs that may collide."""

    ancestry: np.ndarray  # (P, n_all) 1 where a moving joint moves the sphere's link
    pair_a: np.ndarray  # (Q,) sphere index of each cross-finger pair
    pair_b: np.ndarray  # (Q,)


def _finger_of_links(hand: RobotHand) -> Dict[str, str]:
    """Link -> the first link below the root on its branch (its finger; root -> '')."""
    parent = {j.child: j.parent for j in hand.kinematics.model.joints}
    root = hand.kinematics.model.root
    out = {root: ""}
    for link in parent:
        top = link
        while parent.get(top, root) != root:
            top = parent[top]
        out[link] = top
    return out


@functools.lru_cache(maxsize=32)
def _proxy_layout_cached(urdf_path: str, yaml_path: str, side: str) -> ProxyLayout:
    hand = load_hand(yaml_path, side)
    kin = hand.kinematics
    proxy = collision_proxy(urdf_path)
    moving = {n: i for i, n in enumerate(kin.all_joint_names)}
    ancestry = np.zeros((len(proxy.links), len(moving)))
    for p, link in enumerate(proxy.links):
        ancestry[p, [moving[j] for j in kin.ancestors(link)]] = 1.0
    finger = _finger_of_links(hand)
    owner = np.array([finger.get(link, "") for link in proxy.links])
    ia, ib = np.triu_indices(len(owner), 1)
    keep = (owner[ia] != owner[ib]) & (owner[ia] != "") & (owner[ib] != "") \
        & (proxy.radii[ia] > 0) & (proxy.radii[ib] > 0)
    ia, ib = ia[keep], ib[keep]
    # Link pairs already touching at the zero pose are structural (the gate excludes them).
    centers, radii = proxy_points(hand, hand.clip(np.zeros(hand.num_joints))[None])
    gap = np.linalg.norm(centers[0, ia] - centers[0, ib], axis=-1) - radii[ia] - radii[ib]
    links = np.array(proxy.links)
    touching = {(a, b) for a, b in zip(links[ia][gap < 0], links[ib][gap < 0])}
    keep = np.array([(a, b) not in touching and (b, a) not in touching
                     for a, b in zip(links[ia], links[ib])], dtype=bool)
    return ProxyLayout(ancestry, ia[keep], ib[keep])


def _joint_axes(hand: RobotHand, q: np.ndarray) -> Tuple[Dict[str, np.ndarray], ...]:
    """FK frames, and every moving joint's world axis and origin (T, n_all, 3) at ``q``."""
    kin = hand.kinematics
    frames = kin.forward(q)
    joints = [kin.model.joint(n) for n in kin.all_joint_names]
    jframes = np.stack([frames["@" + j.name] for j in joints], axis=1)  # (T, n_all, 4, 4)
    axes = np.einsum("tnij,nj->tni", jframes[..., :3, :3], np.stack([j.axis for j in joints]))
    return frames, axes, jframes[..., :3, 3]


def point_jacobian(hand: RobotHand, axes: np.ndarray, origins: np.ndarray,
                   centers: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """Jacobians (K, 3, J) of proxy sphere centres (K, 3) w.r.t. the actuated joints.

    ``axes``/``origins`` (K, n_all, 3) are the joint axes and origins of each row's frame
    (:func:`_joint_axes`), ``spheres`` (K,) the proxy index of each centre.
    """
    kin = hand.kinematics
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    cols = np.cross(axes, centers[:, None] - origins)  # (K, n_all, 3)
    prismatic = np.array([kin.model.joint(n).kind == "prismatic"
                          for n in kin.all_joint_names])
    cols[:, prismatic] = axes[:, prismatic]
    cols = cols * layout.ancestry[spheres][..., None]
    return np.einsum("kni,nj->kij", cols, kin.coupling)


def _violations(hand: RobotHand, q: np.ndarray, world: np.ndarray, rot_w: np.ndarray,
                obj: Any, obj_feats: Optional[np.ndarray], opts: WorldFitOptions
                ) -> Tuple[np.ndarray, ...]:
    """Object/table (T, P) and self (T, Q) excess depths, and the object normals (T, P, 3)."""
    proxy = collision_proxy(hand.urdf_path)
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    radii = proxy.radii
    obj_excess = np.full(world.shape[:2], -np.inf)
    normal = np.zeros(world.shape)
    if obj is not None and obj_feats is not None:
        reach = float(radii.max(initial=0.0)) + 0.01
        sd, normal = proxy_signed_distance(obj, world, obj_feats, reach)
        obj_excess = radii - sd - opts.object_depth_goal_m
    table_excess = radii - world[..., 2] - opts.object_depth_goal_m
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b over the finger spheres: one batched matrix product
    # instead of gathering (T, Q, 3) differences (Q is thousands of pairs).
    if len(layout.pair_a) == 0:  # no finger pairs can collide (e.g. a 1-DoF-finger hand)
        return obj_excess, table_excess, np.zeros((len(world), 0)), normal
    used, local = np.unique(np.r_[layout.pair_a, layout.pair_b], return_inverse=True)
    pts = world[:, used] - world[:, used].mean(axis=1, keepdims=True)
    sq_norm = np.einsum("tpi,tpi->tp", pts, pts)
    gram = pts @ pts.transpose(0, 2, 1)
    la, lb = local[:len(layout.pair_a)], local[len(layout.pair_a):]
    flat = la * len(used) + lb
    sq = sq_norm[:, la] + sq_norm[:, lb] - 2.0 * gram.reshape(len(world), -1)[:, flat]
    dist = np.sqrt(np.clip(sq, 0.0, None))
    self_excess = radii[layout.pair_a] + radii[layout.pair_b] + opts.self_gap_goal_m - dist
    return obj_excess, table_excess, self_excess, normal


def _resolution_step(hand: RobotHand, q: np.ndarray, d: np.ndarray, rot_w: np.ndarray,
                     excess: Tuple[np.ndarray, ...],
                     opts: WorldFitOptions) -> Tuple[np.ndarray, np.ndarray]:
    """One damped Gauss-Newton step (on frames ``q``/``d`` given) out of the excesses."""
    obj_excess, table_excess, self_excess, normal = excess
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    proxy = collision_proxy(hand.urdf_path)
    count, joints = q.shape
    free = np.array([n not in hand.hold_joints for n in hand.joint_names], dtype=float)
    frames, axes, origins = _joint_axes(hand, q)
    rot = np.stack([frames[n][:, :3, :3] for n in proxy.links], axis=1)
    trans = np.stack([frames[n][:, :3, 3] for n in proxy.links], axis=1)
    centers = np.einsum("tpij,pj->tpi", rot, proxy.centers) + trans

    def rows_of(t: np.ndarray, p: np.ndarray, direction: np.ndarray,
                with_offset: bool) -> np.ndarray:
        jac = point_jacobian(hand, axes[t], origins[t], centers[t, p], p) * free
        rows = np.einsum("ki,kij->kj", direction, jac)
        return np.concatenate([rows, direction * float(with_offset)], axis=1)

    up = np.einsum("tji,j->ti", rot_w, np.array([0.0, 0.0, 1.0]))
    terms = []
    for depth_excess, direction in ((obj_excess, None), (table_excess, up)):
        t, p = np.nonzero(depth_excess > 0)
        local = (np.einsum("kji,kj->ki", rot_w[t], normal[t, p]) if direction is None
                 else direction[t])
        terms.append((t, rows_of(t, p, local, True), depth_excess[t, p]))
    t, k = np.nonzero(self_excess > 0)
    a, b = layout.pair_a[k], layout.pair_b[k]
    diff = centers[t, a] - centers[t, b]
    unit = diff / np.linalg.norm(diff, axis=-1).clip(1e-9)[:, None]
    terms.append((t, rows_of(t, a, unit, False) - rows_of(t, b, unit, False),
                  self_excess[t, k]))
    t = np.concatenate([x[0] for x in terms])
    order = np.argsort(t, kind="stable")
    rows = np.concatenate([x[1] for x in terms])[order]
    res = np.concatenate([x[2] for x in terms])[order]
    t = t[order]
    hess = np.tile(np.diag(np.r_[np.full(joints, opts.resolve_damping),
                                 np.full(3, opts.resolve_offset_damping)]), (count, 1, 1))
    grad = np.zeros((count, joints + 3))
    if t.size:  # rows sorted by frame: per-frame sums are contiguous segments
        hit, starts = np.unique(t, return_index=True)
        hess[hit] += np.add.reduceat(rows[:, :, None] * rows[:, None, :], starts, axis=0)
        grad[hit] = np.add.reduceat(rows * res[:, None], starts, axis=0)
    step = np.linalg.solve(hess, grad[..., None])[..., 0]
    q = hand.clip(q + np.clip(step[:, :joints] * free, -opts.max_step, opts.max_step))
    return q, d + np.clip(step[:, joints:], -opts.max_offset_step, opts.max_offset_step)


def resolve_collisions(hand: RobotHand, q: np.ndarray, d: np.ndarray, rot_w: np.ndarray,
                       pos_w: np.ndarray, obj: Any = None,
                       obj_feats: Optional[np.ndarray] = None,
                       options: Optional[WorldFitOptions] = None
                       ) -> Tuple[np.ndarray, np.ndarray]:
    """Joints (T, J) and base offsets (T, 3, wrist frame) with the proxy out of collisions.

    Only frames where a proxy sphere is deeper than ``object_depth_goal_m`` in the object
    or the table, or two fingers' spheres are closer than ``self_gap_goal_m``, change.
    The midpoints between frames are checked too (a player interpolates the plan, and a
    fast hand can pass through a small object between two clear frames): a step that
    clears a midpoint is applied to both of its frames.
    """
    opts = options or WorldFitOptions()
    q, d = q.copy(), d.copy()
    feats = None if obj_feats is None else np.asarray(obj_feats, dtype=np.float64)
    count = q.shape[0]
    check = np.arange(2 * count - 1)  # states to test: all at first, then those that moved
    for _ in range(opts.resolve_iterations):
        states = [None if x is None else x[check]
                  for x in _with_midpoints(q, d, rot_w, pos_w, feats)]
        centers, _ = proxy_points(hand, states[0])
        world = np.einsum("tij,tpj->tpi", states[2], centers + states[1][:, None]) \
            + states[3][:, None]
        excess = _violations(hand, states[0], world, states[2], obj, states[4], opts)
        hit = np.flatnonzero(np.max([np.max(e, axis=1, initial=-np.inf) for e in excess[:3]],
                                    axis=0) > 0)
        if hit.size == 0:
            break
        bad = check[hit]
        q_new, d_new = _resolution_step(hand, states[0][hit], states[1][hit],
                                        states[2][hit], tuple(e[hit] for e in excess), opts)
        states = [x[hit] for x in states[:2]]
        dq, dd = q_new - states[0], d_new - states[1]
        step_q, step_d, votes = np.zeros_like(q), np.zeros_like(d), np.zeros(count)
        mid = bad >= count
        for shift in (0, 1):  # midpoint k lies between frames k and k + 1
            idx = np.where(mid, bad - count + shift, bad)
            use = mid | (shift == 0)
            np.add.at(step_q, idx[use], dq[use])
            np.add.at(step_d, idx[use], dd[use])
            np.add.at(votes, idx[use], 1.0)
        # A frame gets the mean of its own step and those of its neighbouring midpoints.
        step_q, step_d = (x / votes.clip(1.0)[:, None] for x in (step_q, step_d))
        q = hand.clip(q + np.clip(step_q, -opts.max_step, opts.max_step))
        d = d + np.clip(step_d, -opts.max_offset_step, opts.max_offset_step)
        moved = np.flatnonzero(votes > 0)  # a moved frame and its two midpoints
        check = np.unique(np.r_[moved, count + moved, count + moved - 1])
        check = check[(check >= 0) & (check < 2 * count - 1) & (check != count - 1)]
    return q, d


def _with_midpoints(q: np.ndarray, d: np.ndarray, rot_w: np.ndarray, pos_w: np.ndarray,
                    feats: Optional[np.ndarray]) -> Tuple[Any, ...]:
    """Frames then the T - 1 midpoints between them: q, d, rot_w, pos_w, object features.

    Midpoint rotations are the earlier frame's (the check needs only nearby points) and
    object features are averaged (``rotation_6d_to_matrix`` re-orthonormalises).
    """
    def mid(x: Optional[np.ndarray]) -> Optional[np.ndarray]:
        return None if x is None else np.concatenate([x, 0.5 * (x[:-1] + x[1:])])

    return mid(q), mid(d), np.concatenate([rot_w, rot_w[:-1]]), mid(pos_w), mid(feats)


def fit_in_world(hand: RobotHand, q_shape: np.ndarray, keypoints_world: np.ndarray,
                 wrist_transforms: np.ndarray, obj: Any = None,
                 obj_feats: Optional[np.ndarray] = None,
                 options: Optional[WorldFitOptions] = None,
                 contact: Optional[np.ndarray] = None) -> Dict[str, np.ndarray]:
    """Object-aware joints and robot base poses for one hand (see the section comment).

    Returns ``q`` (T, J), ``base_offset`` (T, 3, wrist frame), ``tip_targets`` (T, F, 3,
    world), ``base_transforms`` (T, 4, 4, world) and ``push`` (T, 3, world; the part of the
    offset that removed proxy penetration).
    """
    opts = options or WorldFitOptions()
    rot_w, pos_w = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    tip_idx = [KEYPOINT_NAMES.index(k) for k in hand.fingertip_keypoints]
    targets = contact_aware_tips(keypoints_world[:, tip_idx], finger_radius(hand), obj,
                                 obj_feats, opts)
    local = np.einsum("tji,tkj->tki", rot_w, targets - pos_w[:, None])
    pads, pad_weight = pad_contact_targets(keypoints_world[:, tip_idx], finger_radius(hand),
                                           obj, obj_feats, opts)
    pads_local = np.einsum("tji,tkj->tki", rot_w, pads - pos_w[:, None])
    q, d = solve_world_fit(hand, q_shape, local, opts, pads_local, pad_weight)
    d = zero_phase_lowpass(d, hand.low_pass_alpha)
    if contact is not None:
        pull = _contact_pull(hand, q, rot_w, pos_w + np.einsum("tij,tj->ti", rot_w, d), obj,
                             obj_feats, np.asarray(contact, dtype=bool), opts)
        d = d + zero_phase_lowpass(np.einsum("tji,tj->ti", rot_w, pull), hand.low_pass_alpha)
    push_total = np.zeros_like(d)
    for _ in range(opts.push_iterations):
        push = _penetration_push(hand, q, rot_w, pos_w + np.einsum("tij,tj->ti", rot_w, d),
                                 obj, obj_feats, opts)
        if not np.any(push):
            break
        push_total += push
        d = d + np.einsum("tji,tj->ti", rot_w, push)
    base = wrist_transforms.copy()
    base[:, :3, 3] = pos_w + np.einsum("tij,tj->ti", rot_w, d)
    return {"q": q, "base_offset": d, "tip_targets": targets, "base_transforms": base,
            "push": push_total}


def world_fingertip_errors(hand: RobotHand, q: np.ndarray, base_transforms: np.ndarray,
                           tip_targets: np.ndarray) -> np.ndarray:
    """(T,) mean distance (m) between the robot fingertips and their world targets."""
    tips = hand.fingertip_positions(q)
    world = (np.einsum("tij,tkj->tki", base_transforms[:, :3, :3], tips)
             + base_transforms[:, None, :3, 3])
    return np.linalg.norm(world - tip_targets, axis=-1).mean(axis=1)


# ---------------------------------------------------------------------------- entry points
def resolve_method(method: Optional[str], hand: Optional[RobotHand] = None) -> str:
    """Return ``method``, else ``hand.default_method``, else :data:`DEFAULT_METHOD`; checked."""
    if not method:
        method = hand.default_method if hand is not None else DEFAULT_METHOD
    if method not in METHODS:
        raise InvalidInput(f"unknown method {method!r}; one of {', '.join(METHODS)}", "method")
    return method


def solve(hand: RobotHand, keypoints: np.ndarray, method: Optional[str] = None,
          init: Optional[np.ndarray] = None) -> np.ndarray:
    """Raw joint values (T, J) from a solver, before filtering (see :data:`METHODS`)."""
    method = resolve_method(method, hand)
    kp = _check_keypoints(keypoints)
    if method == "dls":
        return solve_dls(hand, kp, init)
    start = hand.clip(init if init is not None else hand.neutral())
    return hand.clip(DexRetargeter(hand, method).solve(hand.targets(kp), start))


def retarget_keypoints(keypoints: Any, hand: RobotHand, method: Optional[str] = None,
                       fps: float = 30.0, wrist_poses: Optional[np.ndarray] = None,
                       rate_hz: Optional[float] = None,
                       init: Optional[np.ndarray] = None) -> RetargetResult:
    """Retarget wrist-frame human keypoints (T, 21, 3, MANO order) onto ``hand``.

    Shape-preserving only (scaled keypoints, robot base at the human wrist): no object.
    ``wrist_poses`` (T, 7) world wrist poses (identity if omitted); ``rate_hz`` resamples the
    output (default: ``fps``); ``init`` (J,) seeds the solver (e.g. the last pose of the
    previous chunk).
    """
    method = resolve_method(method, hand)
    kp = _check_keypoints(keypoints)
    fps = _check_rate(fps, "fps")
    poses = _wrist_poses(wrist_poses, kp.shape[0])
    q = _filtered(hand, solve(hand, kp, method, init), fps)
    return _finish(hand, method, q, fps, poses, fingertip_errors(hand, q, kp), rate_hz,
                   {"frame": "wrist"})


def _check_rate(value: Any, name: str) -> float:
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"must be a number > 0, got {value!r}", name) from None
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidInput(f"must be > 0, got {value}", name)
    return rate


def _filtered(hand: RobotHand, raw: np.ndarray, fps: float) -> np.ndarray:
    """Zero-phase low-pass, limits, then the velocity bound (below the limit)."""
    q = hand.clip(zero_phase_lowpass(raw, hand.low_pass_alpha))
    return bound_velocity(q, VELOCITY_MARGIN * hand.velocity_limit, 1.0 / fps)


def _finish(hand: RobotHand, method: str, q: np.ndarray, fps: float, poses: np.ndarray,
            errors: np.ndarray, rate_hz: Optional[float],
            meta: Dict[str, Any]) -> RetargetResult:
    """Resample to ``rate_hz`` (default ``fps``), add velocities, build the result."""
    count = q.shape[0]
    times = np.arange(count) / fps
    rate = _check_rate(rate_hz, "rate_hz") if rate_hz is not None else fps
    if rate != fps and count > 1:
        new_times = np.arange(0.0, times[-1] + 1e-9, 1.0 / rate)
        q, errors = resample(times, q, new_times), np.interp(new_times, times, errors)
        poses, times = resample_poses(times, poses, new_times), new_times
    velocities = np.gradient(q, times, axis=0) if len(times) > 1 else np.zeros_like(q)
    return RetargetResult(hand.name, hand.side, method, list(hand.joint_names), q, velocities,
                          times, poses, errors,
                          meta=dict(meta, fps_in=fps, rate_hz=rate, scaling=hand.scaling,
                                    urdf=os.path.basename(hand.urdf_path)))


def _wrist_poses(wrist_poses: Optional[np.ndarray], count: int) -> np.ndarray:
    if wrist_poses is None:
        return np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (count, 1))
    poses = np.asarray(wrist_poses, dtype=np.float64)
    if poses.shape != (count, 7) or not np.isfinite(poses).all():
        raise InvalidInput(f"expected finite ({count}, 7), got {poses.shape}", "wrist_poses")
    return poses


def _resolved(hand: RobotHand, q: np.ndarray, fit: Dict[str, np.ndarray],
              wrist_transforms: np.ndarray, obj: Any, obj_feats: np.ndarray,
              options: Optional[WorldFitOptions], fps: float
              ) -> Tuple[np.ndarray, np.ndarray]:
    """Resolve the proxy's collisions of filtered joints; joints and base transforms.

    Runs after the filters (which would otherwise blur the per-frame corrections back into
    the object); the velocity bound is applied again (it can undo part of a correction).
    """
    rot_w, pos_w = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    q, d = resolve_collisions(hand, q, fit["base_offset"], rot_w, pos_w, obj, obj_feats,
                              options)
    q = bound_velocity(q, VELOCITY_MARGIN * hand.velocity_limit, 1.0 / fps)
    base = wrist_transforms.copy()
    base[:, :3, 3] = pos_w + np.einsum("tij,tj->ti", rot_w, d)
    return q, base


def _hand_for_side(hand: Union[str, RobotHand], side: str) -> RobotHand:
    if isinstance(hand, RobotHand):
        return hand if hand.side == side else load_hand(hand.yaml_path, side)
    return load_hand(hand, side)


def retarget_sequence(seq: HOISequence, hand: Union[str, RobotHand], side: str = "right",
                      method: Optional[str] = None, rate_hz: Optional[float] = None,
                      world_fit: bool = True,
                      options: Optional[WorldFitOptions] = None,
                      cancel: Optional[Callable[[], None]] = None
                      ) -> Dict[str, RetargetResult]:
    """Retarget one or both hands of ``seq``; returns ``{side: RetargetResult}``.

    ``hand`` is a shipped hand name, a hand YAML path, or a loaded :class:`RobotHand`;
    ``method`` ``None`` uses the hand's ``default_method``. With ``world_fit`` (default)
    the result is object-aware (:func:`fit_in_world`): its
    ``wrist_poses`` are the robot *base* poses (the human wrist rotation, translated so the
    robot fingertips meet the human fingertips in the world) and ``fingertip_error_m`` is
    measured in the world against those targets; ``meta['base_offset_mean_m']`` says how
    far the base moved. Without it, the base is the human wrist and the error is measured
    against the scaled keypoints (:func:`retarget_keypoints`). ``cancel`` (if given) is
    called before each hand and between the solve, world-fit and collision stages, and
    stops the work by raising.
    """
    def check() -> None:
        if cancel is not None:
            cancel()

    if side not in SIDE_CHOICES:
        raise InvalidInput(f"must be one of {', '.join(SIDE_CHOICES)}, got {side!r}", "side")
    if not isinstance(seq, HOISequence) or seq.num_frames < 1:
        raise InvalidInput("expected an HOISequence with at least one frame", "seq")
    if method:
        resolve_method(method)  # a bad name fails before any hand is loaded
    fps = _check_rate(seq.fps, "seq.fps")
    obj = sequence_object(seq) if world_fit else None
    out = {}
    for one in (("right", "left") if side == "both" else (side,)):
        check()
        robot = _hand_for_side(hand, one)
        used = resolve_method(method, robot)
        fk = _sequence_fk(seq, one)
        transforms = np.asarray(fk.transforms)[:, 0]
        keypoints = wrist_frame_keypoints(np.asarray(fk.keypoints), transforms)
        if not world_fit:
            out[one] = retarget_keypoints(keypoints, robot, used, fps,
                                          wrist_poses_from_transforms(transforms), rate_hz)
            continue
        q_shape = _filtered(robot, solve(robot, keypoints, used), fps)
        check()
        fit = fit_in_world(robot, q_shape, np.asarray(fk.keypoints), transforms, obj,
                           np.asarray(seq.object, dtype=np.float64), options,
                           np.asarray(seq.contact, dtype=bool)[:, 0 if one == "left" else 1])
        q = _filtered(robot, fit["q"], fps)
        check()
        q, fit["base_transforms"] = _resolved(robot, q, fit, transforms, obj,
                                              np.asarray(seq.object, dtype=np.float64),
                                              options, fps)
        errors = world_fingertip_errors(robot, q, fit["base_transforms"], fit["tip_targets"])
        meta = {"frame": "world_fit", "object_aware": obj is not None,
                "base_offset_mean_m": float(np.linalg.norm(fit["base_offset"], axis=1).mean()),
                "penetration_push_max_m": float(np.linalg.norm(fit["push"], axis=1).max())}
        out[one] = _finish(robot, used, q, fps,
                           wrist_poses_from_transforms(fit["base_transforms"]), errors,
                           rate_hz, meta)
    return out
