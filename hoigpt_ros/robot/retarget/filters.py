"""Post-processing of joint trajectories: zero-phase low-pass, velocity bound, resampling."""

from __future__ import annotations

from typing import Sequence, Tuple, Union

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.signal import lfilter

from ...core import rotations as rot
from ...core.hand import KEYPOINT_NAMES
from ..hands import RobotHand


def zero_phase_lowpass(q: np.ndarray, alpha: float) -> np.ndarray:
    """One-pole low-pass ``y = a x + (1 - a) y_prev`` forward then backward (no lag)."""
    if alpha >= 1.0 or q.shape[0] < 2:
        return q
    b, a = [alpha], [1.0, alpha - 1.0]
    forward = lfilter(b, a, q, axis=0, zi=(1 - alpha) * q[:1])[0]
    return lfilter(b, a, forward[::-1], axis=0, zi=(1 - alpha) * forward[-1:])[0][::-1]


def bound_velocity(q: np.ndarray, max_velocity: np.ndarray,
                   dt: Union[float, np.ndarray]) -> np.ndarray:
    """Limit each step to ``max_velocity * dt`` (forward pass; keeps values within limits).

    ``dt`` is one interval for all steps or (T - 1,) intervals (a time-scaled timeline).
    Callers pass :data:`VELOCITY_MARGIN` times the limit: the gate's velocity check then has
    headroom for the later resampling and central-difference velocities.
    """
    out = q.copy()
    steps = np.broadcast_to(np.asarray(dt, dtype=np.float64), (max(out.shape[0] - 1, 0),))
    limit = np.asarray(max_velocity)
    for t in range(1, out.shape[0]):
        bound = limit * steps[t - 1]
        out[t] = out[t - 1] + np.clip(out[t] - out[t - 1], -bound, bound)
    return out


def reach_fixes(motion: np.ndarray, fixes: np.ndarray, max_velocity: np.ndarray,
                dt: Union[float, np.ndarray]) -> np.ndarray:
    """``motion`` (T, J) with per-frame corrections ``fixes`` (T, J) reached in time.

    Each corrected frame gets ``motion + fix``; around it the joint leaves the motion and
    comes back along lines of slope ``max_velocity`` (J,) in absolute terms (the upper
    envelope of the raised targets, the lower one of the lowered ones), so where the motion
    stays within that bound the result does too, and every fix is reached however fast the
    motion itself goes (a ramp relative to the motion is cut short where the motion already
    uses the bound). Where a raised and a lowered fix overlap, the lowered one wins.
    """
    if motion.shape[0] < 2:
        return motion + fixes
    steps = np.broadcast_to(np.asarray(dt, dtype=np.float64), (motion.shape[0] - 1,))
    falls = steps[:, None] * np.asarray(max_velocity, dtype=np.float64)[None]
    target = motion + fixes
    raised = _cone_envelope(np.where(fixes > 0, target, -np.inf), falls)
    lowered = -_cone_envelope(np.where(fixes < 0, -target, -np.inf), falls)
    return np.minimum(np.maximum(motion, raised), lowered)


def _cone_envelope(values: np.ndarray, falls: np.ndarray) -> np.ndarray:
    """``max_s (values_s - fall between t and s)`` for (T, J) values (``-inf``: none)."""
    out = values.copy()
    for t in range(1, out.shape[0]):
        out[t] = np.maximum(out[t], out[t - 1] - falls[t - 1])
    for t in range(out.shape[0] - 2, -1, -1):
        out[t] = np.maximum(out[t], out[t + 1] - falls[t])
    return out


def stretch_factors(motions: Sequence[Tuple[np.ndarray, np.ndarray]], dt: float, mode: str,
                    window: int, max_factor: float) -> np.ndarray:
    """Per-interval time stretch (T - 1,) >= 1 that lets every ``(q, max_velocity)`` follow.

    ``q`` (T, J) are trajectories on one clock of interval ``dt``; an interval needs
    ``max_j |dq_j| / (max_velocity_j dt)``. ``uniform``: the largest need everywhere;
    ``segment``: a running maximum over ``window`` intervals, averaged over as many (never
    below the need, smooth), clipped to ``max_factor``.
    """
    count = motions[0][0].shape[0]
    if count < 2:
        return np.ones(0)
    need = np.ones(count - 1)
    for q, limit in motions:
        steps = np.abs(np.diff(q, axis=0)) / (np.asarray(limit)[None] * dt)
        need = np.maximum(need, steps.max(axis=1, initial=0.0))
    if mode == "uniform":
        factors = np.full(count - 1, need.max())
    else:
        size = max(1, int(window) | 1)  # odd: centred windows, so the average covers the need
        factors = uniform_filter1d(maximum_filter1d(need, size, mode="nearest"), size,
                                   mode="nearest")
    return np.clip(factors, 1.0, max_factor)


def resample(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (T, ...) ``values`` along time."""
    flat = values.reshape(values.shape[0], -1)
    cols = [np.interp(new_times, times, flat[:, i]) for i in range(flat.shape[1])]
    return np.stack(cols, axis=1).reshape((len(new_times),) + values.shape[1:])


def resample_poses(times: np.ndarray, poses: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Resample (T, 7) poses: linear translation, slerp rotation."""
    if len(times) < 2:
        return np.repeat(poses[:1], len(new_times), axis=0)
    clipped = np.clip(new_times, times[0], times[-1])
    return np.concatenate([resample(times, poses[:, :3], clipped),
                           rot.slerp_quaternions(clipped, times, poses[:, 3:])], axis=1)


def fingertip_errors(hand: RobotHand, q: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """(T,) mean distance (m) between robot fingertips and scaled human fingertips."""
    tips = hand.fingertip_positions(q)
    idx = [KEYPOINT_NAMES.index(k) for k in hand.fingertip_keypoints]
    return np.linalg.norm(tips - hand.targets(keypoints)[:, idx], axis=-1).mean(axis=1)
