"""Retargeting entry points: method choice, keypoints -> result, sequence -> results per side."""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Optional, Tuple, Union

import numpy as np

from ...core.errors import InvalidInput
from ...core.sequence import HOISequence
from ..hands import RobotHand, load_hand
from ..retarget_dex import DexRetargeter
from .options import WorldFitOptions
from .result import DEFAULT_METHOD, METHODS, RetargetResult, SIDE_CHOICES, VELOCITY_MARGIN
from .targets import (wrist_frame_keypoints, wrist_poses_from_transforms, _check_keypoints,
                      _sequence_fk)
from .dls import solve_dls
from .filters import bound_velocity, fingertip_errors, resample, resample_poses, zero_phase_lowpass
from .collisions import resolve_collisions
from .world_fit import fit_in_world, sequence_object, world_fingertip_errors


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
