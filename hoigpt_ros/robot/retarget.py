"""Retargeting of MANO-style hand trajectories to robot hand joint trajectories.

Pipeline per hand side: human keypoints (T, 21, 3) in MANO order (``core.hand``) are
expressed in the human wrist frame, scaled by the hand's ``scaling`` and mapped onto the
robot links named in its YAML (the robot base frame is the wrist frame); a solver turns
them into actuated joint values; then a zero-phase low-pass (the one-pole filter with the
hand's ``low_pass_alpha`` run forward and backward, so it adds no lag), a per-joint velocity
bound and an optional resampling to ``rate_hz``. The wrist's 6-DoF world pose is a separate
output (the robot hand's base is meant to be placed there by an arm or a mocap body).

Methods
    ``dls``: this project's batched whole-trajectory solver — damped Gauss-Newton on the
    weighted keypoint residuals with numpy FK of the URDF, every frame at once, joint
    limits by projection, a warm start from a coarse pass over every 8th frame, and a
    light smoothness prior toward each frame's neighbours.
    ``dex_position`` / ``dex_vector`` / ``dex_dexpilot``: dex-retargeting's per-frame
    SLSQP (``retarget_dex``), fed the same keypoints, post-processed the same way.
``DEFAULT_METHOD`` is ``dls`` because it beat ``dex_position`` and ``dex_vector`` on both
speed and fingertip error in the same run (``hoigpt bench retarget``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Union

import numpy as np
import yaml
from scipy.signal import lfilter
from scipy.spatial.transform import Rotation, Slerp

from ..core.errors import InvalidInput
from ..core.hand import KEYPOINT_NAMES, NUM_KEYPOINTS, hand_fk_from_feature
from ..core.sequence import HOISequence
from .hands import RobotHand, load_hand
from .retarget_dex import DEX_TYPES, DexRetargeter

METHODS = ("dls",) + tuple(DEX_TYPES)
DEFAULT_METHOD = "dls"
SIDE_CHOICES = ("right", "left", "both")
RESULT_FORMAT = 1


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


def sequence_keypoints(seq: HOISequence, side: str):
    """Wrist-frame keypoints (T, 21, 3) and world wrist poses (T, 7) of one side of ``seq``."""
    index = 0 if side == "left" else 1
    fk = hand_fk_from_feature(np.asarray(seq.hand(side), dtype=np.float64), side,
                              float(seq.hand_scale[index]))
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
        hess = np.einsum("tki,tkj->tij", jw, jw) + opts.damping * eye
        grad = np.einsum("tki,tk->ti", jw, res)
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
    """Limit each step to ``max_velocity * dt`` (forward pass; keeps values within limits)."""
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


# ---------------------------------------------------------------------------- entry points
def _check_method(method: Optional[str]) -> str:
    method = method or DEFAULT_METHOD
    if method not in METHODS:
        raise InvalidInput(f"unknown method {method!r}; one of {', '.join(METHODS)}", "method")
    return method


def solve(hand: RobotHand, keypoints: np.ndarray, method: Optional[str] = None,
          init: Optional[np.ndarray] = None) -> np.ndarray:
    """Raw joint values (T, J) from a solver, before filtering (see :data:`METHODS`)."""
    method = _check_method(method)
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

    ``wrist_poses`` (T, 7) world wrist poses (identity if omitted); ``rate_hz`` resamples the
    output (default: ``fps``); ``init`` (J,) seeds the solver (e.g. the last pose of the
    previous chunk).
    """
    method = _check_method(method)
    kp = _check_keypoints(keypoints)
    if not np.isfinite(fps) or fps <= 0:
        raise InvalidInput(f"must be > 0, got {fps}", "fps")
    count = kp.shape[0]
    poses = _wrist_poses(wrist_poses, count)
    raw = solve(hand, kp, method, init)
    q = hand.clip(zero_phase_lowpass(raw, hand.low_pass_alpha))
    q = bound_velocity(q, hand.velocity_limit, 1.0 / fps)
    times = np.arange(count) / float(fps)
    rate = float(rate_hz) if rate_hz is not None else float(fps)
    if not np.isfinite(rate) or rate <= 0:
        raise InvalidInput(f"must be > 0, got {rate_hz}", "rate_hz")
    if rate != fps and count > 1:
        new_times = np.arange(0.0, times[-1] + 1e-9, 1.0 / rate)
        q, kp = resample(times, q, new_times), resample(times, kp, new_times)
        poses, times = resample_poses(times, poses, new_times), new_times
    velocities = np.gradient(q, times, axis=0) if len(times) > 1 else np.zeros_like(q)
    return RetargetResult(hand.name, hand.side, method, list(hand.joint_names), q, velocities,
                          times, poses, fingertip_errors(hand, q, kp),
                          meta={"fps_in": float(fps), "rate_hz": rate,
                                "scaling": hand.scaling, "urdf": os.path.basename(
                                    hand.urdf_path)})


def _wrist_poses(wrist_poses: Optional[np.ndarray], count: int) -> np.ndarray:
    if wrist_poses is None:
        return np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (count, 1))
    poses = np.asarray(wrist_poses, dtype=np.float64)
    if poses.shape != (count, 7) or not np.isfinite(poses).all():
        raise InvalidInput(f"expected finite ({count}, 7), got {poses.shape}", "wrist_poses")
    return poses


def _hand_for_side(hand: Union[str, RobotHand], side: str) -> RobotHand:
    if isinstance(hand, RobotHand):
        return hand if hand.side == side else load_hand(hand.yaml_path, side)
    return load_hand(hand, side)


def retarget_sequence(seq: HOISequence, hand: Union[str, RobotHand], side: str = "right",
                      method: Optional[str] = None,
                      rate_hz: Optional[float] = None) -> Dict[str, RetargetResult]:
    """Retarget one or both hands of ``seq``; returns ``{side: RetargetResult}``.

    ``hand`` is a shipped hand name, a hand YAML path, or a loaded :class:`RobotHand`.
    """
    if side not in SIDE_CHOICES:
        raise InvalidInput(f"must be one of {', '.join(SIDE_CHOICES)}, got {side!r}", "side")
    if not isinstance(seq, HOISequence) or seq.num_frames < 1:
        raise InvalidInput("expected an HOISequence with at least one frame", "seq")
    out = {}
    for one in (("right", "left") if side == "both" else (side,)):
        keypoints, poses = sequence_keypoints(seq, one)
        out[one] = retarget_keypoints(keypoints, _hand_for_side(hand, one), method,
                                      float(seq.fps), poses, rate_hz)
    return out
