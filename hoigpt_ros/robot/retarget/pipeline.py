"""Retargeting entry points: keypoints -> result, sequence -> results per side.

Both take a :class:`~.solvers.RetargetConfig` (or the keyword options it is built from):
it builds the hand's :class:`~.solvers.KeypointSolver`; the stages then pass the solver,
the :class:`~.result.WorldFit` and a :class:`_Stage` per side.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Tuple, Union

import numpy as np
from threadpoolctl import ThreadpoolController

from ...core.errors import InvalidInput
from ...core.sequence import HOISequence
from ..hands import RobotHand, load_hand
from .options import TimeScaling, WorldFitOptions
from .result import RetargetResult, SIDE_CHOICES, VELOCITY_MARGIN, WorldFit
from .solvers import (KeypointSolver, RetargetConfig, check_method, check_rate,
                      check_time_scaling)
from .targets import (wrist_frame_keypoints, wrist_poses_from_transforms, _check_keypoints,
                      _sequence_fk)
from .filters import (bound_velocity, fingertip_errors, reach_fixes, resample,
                      resample_poses, stretch_factors, zero_phase_lowpass)
from .collisions import close_contact_gaps, resolve_collisions
from .world_fit import fit_in_world, sequence_object, world_fingertip_errors

# The solvers' matrices are small (tens of joints, a few hundred spheres per frame): BLAS
# threads cost more to start than they give (the world path ran 20-30% faster with one
# thread than with two on a 2-core machine). Limited only while a sequence is retargeted.
SOLVER_BLAS_THREADS = 1


def resolve_method(method: Optional[str], hand: Optional[RobotHand] = None) -> str:
    """Return ``method``, else ``hand.default_method``, else ``dls``; checked."""
    return RetargetConfig(method=method).method_for(hand)


def solve(hand: RobotHand, keypoints: np.ndarray, method: Optional[str] = None,
          init: Optional[np.ndarray] = None) -> np.ndarray:
    """Raw joint values (T, J) from ``method``'s solver, before filtering (see ``METHODS``)."""
    return RetargetConfig(method=method).build_solver(hand).solve(keypoints, init)


def retarget_keypoints(keypoints: Any, hand: RobotHand, method: Optional[str] = None,
                       fps: float = 30.0, wrist_poses: Optional[np.ndarray] = None,
                       rate_hz: Optional[float] = None,
                       init: Optional[np.ndarray] = None,
                       time_scaling: Union[str, TimeScaling, None] = "off",
                       config: Optional[RetargetConfig] = None) -> RetargetResult:
    """Retarget wrist-frame human keypoints (T, 21, 3, MANO order) onto ``hand``.

    Shape-preserving only (scaled keypoints, robot base at the human wrist): no object.
    ``wrist_poses`` (T, 7) world wrist poses (identity if omitted); ``rate_hz`` resamples the
    output (default: ``fps``); ``init`` (J,) seeds the solver (e.g. the last pose of the
    previous chunk). ``time_scaling`` (:class:`TimeScaling` or its mode) is off by default
    here: chunks of a stream keep the stream's clock. ``config`` replaces ``method``,
    ``rate_hz`` and ``time_scaling`` (its world-fit settings do not apply here).
    """
    if config is None:
        config = RetargetConfig(method=method, rate_hz=rate_hz,
                                time_scaling=check_time_scaling(time_scaling))
    else:
        _only_config(method, rate_hz, time_scaling != "off")
    kp = _check_keypoints(keypoints)
    fps = check_rate(fps, "fps")
    solver = config.build_solver(hand)
    poses = _wrist_poses(wrist_poses, kp.shape[0])
    q = _filtered(hand, solver.solve(kp, init), fps, config.time_scaling.mode == "off")
    stage = _Stage(hand, solver, q, q, poses,
                   functools.partial(fingertip_errors, hand, keypoints=kp), {"frame": "wrist"})
    return _finish_all({hand.side: stage}, fps, config.rate_hz,
                       config.time_scaling)[hand.side]


def _only_config(method: Optional[str], rate_hz: Optional[float], *others: bool) -> None:
    """Refuse keyword options beside a ``config`` (it would silently win over them)."""
    if method or rate_hz is not None or any(others):
        raise InvalidInput("pass either config or the keyword options (method, rate_hz, "
                           "world_fit, options, time_scaling), not both", "config")


@dataclass
class _Stage:
    """One side, solved on the sequence's clock, before time scaling and the last bound."""

    hand: RobotHand
    solver: KeypointSolver
    motion: np.ndarray  # (T, J) the human-driven motion whose speed the timeline must allow
    q: np.ndarray  # (T, J) the joints to release (motion + per-frame collision fixes)
    poses: np.ndarray  # (T, 7) world base poses
    errors: Callable[[np.ndarray], np.ndarray]  # joints -> (T,) fingertip errors
    meta: Dict[str, Any]


def _finish_all(stages: Dict[str, _Stage], fps: float, rate_hz: Optional[float],
                scaling: TimeScaling) -> Dict[str, RetargetResult]:
    """Time-scale every side on one shared timeline, bound velocities, build the results.

    The sides share the object, so they share the timeline: each interval is stretched by
    the most any side needs (:func:`stretch_factors` on the human-driven motions).
    """
    dt = 1.0 / fps
    factors = np.ones(max(next(iter(stages.values())).q.shape[0] - 1, 0))
    if scaling.mode != "off":
        factors = stretch_factors(
            [(s.motion, VELOCITY_MARGIN * s.hand.velocity_limit) for s in stages.values()],
            dt, scaling.mode, int(round(scaling.window_s * fps)), scaling.max_factor)
    scaled = bool(np.any(factors > 1.0 + 1e-9))
    times = np.r_[0.0, np.cumsum(factors * dt)]
    source = np.arange(len(times)) * dt
    info = {"mode": scaling.mode, "factor": float(times[-1] / source[-1]) if scaled else 1.0,
            "max_factor": float(factors.max(initial=1.0)),
            "capped": bool(np.any(factors >= scaling.max_factor)) and scaled,
            "duration_s": float(times[-1]), "source_duration_s": float(source[-1])}
    out = {}
    for side, stage in stages.items():
        limit = VELOCITY_MARGIN * stage.hand.velocity_limit
        # the collision fixes (resolved joints minus the human-driven motion), reached in time
        fixed = reach_fixes(stage.motion, stage.q - stage.motion, limit, factors * dt)
        q = bound_velocity(stage.hand.clip(fixed), limit, factors * dt)
        out[side] = _finish(stage.hand, stage.solver.method, q, fps, stage.poses, stage.errors(q),
                            rate_hz, dict(stage.meta, time_scaling=info),
                            times if scaled else None)
    return out


def _filtered(hand: RobotHand, raw: np.ndarray, fps: float, bound: bool = True) -> np.ndarray:
    """Zero-phase low-pass, limits, then (``bound``) the velocity bound (below the limit).

    A plan that will be time-scaled skips the bound here: its timeline is stretched to the
    speed the motion needs instead (:func:`_finish_all`), then bounded once.
    """
    q = hand.clip(zero_phase_lowpass(raw, hand.low_pass_alpha))
    return bound_velocity(q, VELOCITY_MARGIN * hand.velocity_limit, 1.0 / fps) if bound \
        else q


def _finish(hand: RobotHand, method: str, q: np.ndarray, fps: float, poses: np.ndarray,
            errors: np.ndarray, rate_hz: Optional[float], meta: Dict[str, Any],
            times: Optional[np.ndarray] = None) -> RetargetResult:
    """Resample to ``rate_hz`` (default ``fps``), add velocities, build the result.

    ``times`` (T,) is a time-scaled timeline of the frames (default: the sequence's clock);
    the result is then resampled onto a uniform grid and carries each point's
    ``source_time``.
    """
    count = q.shape[0]
    source = np.arange(count) / fps
    clock = source if times is None else times
    rate = check_rate(rate_hz, "rate_hz") if rate_hz is not None else fps
    if (rate != fps or times is not None) and count > 1:
        new_times = np.arange(0.0, clock[-1] + 1e-9, 1.0 / rate)
        q, errors = resample(clock, q, new_times), np.interp(new_times, clock, errors)
        poses, source = resample_poses(clock, poses, new_times), np.interp(new_times, clock,
                                                                           source)
        clock = new_times
    velocities = np.gradient(q, clock, axis=0) if len(clock) > 1 else np.zeros_like(q)
    return RetargetResult(hand.name, hand.side, method, list(hand.joint_names), q, velocities,
                          clock, poses, errors,
                          meta=dict(meta, fps_in=fps, rate_hz=rate, scaling=hand.scaling,
                                    urdf=os.path.basename(hand.urdf_path)),
                          source_time=None if times is None else source)


def _wrist_poses(wrist_poses: Optional[np.ndarray], count: int) -> np.ndarray:
    if wrist_poses is None:
        return np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (count, 1))
    poses = np.asarray(wrist_poses, dtype=np.float64)
    if poses.shape != (count, 7) or not np.isfinite(poses).all():
        raise InvalidInput(f"expected finite ({count}, 7), got {poses.shape}", "wrist_poses")
    return poses


def _resolved(hand: RobotHand, q: np.ndarray, fit: WorldFit,
              wrist_transforms: np.ndarray, obj: Any, obj_feats: np.ndarray,
              options: Optional[WorldFitOptions], contact: Optional[np.ndarray] = None
              ) -> Tuple[np.ndarray, np.ndarray]:
    """Resolve the proxy's collisions of filtered joints; joints and base transforms.

    Runs after the filters (which would otherwise blur the per-frame corrections back into
    the object); the velocity bound is applied again afterwards, on the final timeline
    (:func:`_finish_all`; it can undo part of a correction). With ``contact`` (T,) labels,
    the gaps the resolution left where the human touches are closed
    (:func:`~.collisions.close_contact_gaps`).
    """
    rot_w, pos_w = wrist_transforms[:, :3, :3], wrist_transforms[:, :3, 3]
    q, d = resolve_collisions(hand, q, fit.base_offset, rot_w, pos_w, obj, obj_feats,
                              options)
    base = wrist_transforms.copy()
    base[:, :3, 3] = pos_w + np.einsum("tij,tj->ti", rot_w, d)
    if contact is not None and obj is not None:
        base[:, :3, 3] += close_contact_gaps(hand, q, rot_w, base[:, :3, 3], obj, obj_feats,
                                             contact, options)
    return q, base


def _hand_for_side(hand: Union[str, RobotHand], side: str) -> RobotHand:
    if isinstance(hand, RobotHand):
        return hand if hand.side == side else load_hand(hand.yaml_path, side)
    return load_hand(hand, side)


def retarget_sequence(seq: HOISequence, hand: Union[str, RobotHand], side: str = "right",
                      method: Optional[str] = None, rate_hz: Optional[float] = None,
                      world_fit: bool = True,
                      options: Optional[WorldFitOptions] = None,
                      cancel: Optional[Callable[[], None]] = None,
                      time_scaling: Union[str, TimeScaling, None] = None,
                      config: Optional[RetargetConfig] = None
                      ) -> Dict[str, RetargetResult]:
    """Retarget one or both hands of ``seq``; returns ``{side: RetargetResult}``.

    ``hand`` is a shipped hand name, a hand YAML path, or a loaded :class:`RobotHand`;
    ``method`` ``None`` uses the hand's ``default_method``. With ``world_fit`` (default)
    the result is object-aware (:func:`fit_in_world`): its
    ``wrist_poses`` are the robot *base* poses (the human wrist rotation, translated so the
    robot fingertips meet the human fingertips in the world) and ``fingertip_error_m`` is
    measured in the world against those targets; ``meta['base_offset_mean_m']`` says how
    far the base moved. Without it, the base is the human wrist and the error is measured
    against the scaled keypoints (:func:`retarget_keypoints`). A motion faster than a
    hand's velocity limits is slowed down (``time_scaling``, default
    :class:`TimeScaling`: per segment; both sides share the timeline), and the results say
    so (``source_time``, ``meta['time_scaling']``). ``cancel`` (if given) is called before
    each hand and between the solve, world-fit and collision stages, and stops the work by
    raising. ``config`` (a :class:`RetargetConfig`) replaces ``method``, ``rate_hz``,
    ``world_fit``, ``options`` and ``time_scaling``: one config builds the solver and sets
    every stage.
    """
    def check() -> None:
        if cancel is not None:
            cancel()

    if side not in SIDE_CHOICES:
        raise InvalidInput(f"must be one of {', '.join(SIDE_CHOICES)}, got {side!r}", "side")
    if not isinstance(seq, HOISequence) or seq.num_frames < 1:
        raise InvalidInput("expected an HOISequence with at least one frame", "seq")
    if config is None:  # a bad method name fails here, before any hand is loaded
        config = RetargetConfig(method=check_method(method), world_fit=world_fit,
                                world=options or WorldFitOptions(),
                                time_scaling=check_time_scaling(time_scaling), rate_hz=rate_hz)
    else:
        _only_config(method, rate_hz, not world_fit, options is not None,
                     time_scaling is not None)
    fps = check_rate(seq.fps, "seq.fps")
    with _blas_controller().limit(limits=SOLVER_BLAS_THREADS, user_api="blas"):
        return _retarget_sides(seq, hand, side, config, fps, check)


@functools.lru_cache(maxsize=1)
def _blas_controller() -> ThreadpoolController:
    """Return the process' thread-pool controller (finding the libraries takes ms)."""
    return ThreadpoolController()


def _retarget_sides(seq: HOISequence, hand: Union[str, RobotHand], side: str,
                    config: RetargetConfig, fps: float, check: Callable[[], None]
                    ) -> Dict[str, RetargetResult]:
    """Retarget each requested side of ``seq`` with ``config`` (see ``retarget_sequence``)."""
    bound = config.time_scaling.mode == "off"
    obj = sequence_object(seq) if config.world_fit else None
    stages = {}
    for one in (("right", "left") if side == "both" else (side,)):
        check()
        robot = _hand_for_side(hand, one)
        solver = config.build_solver(robot)
        fk = _sequence_fk(seq, one)
        transforms = np.asarray(fk.transforms)[:, 0]
        keypoints = wrist_frame_keypoints(np.asarray(fk.keypoints), transforms)
        q_shape = _filtered(robot, solver.solve(keypoints), fps, bound)
        if not config.world_fit:
            stages[one] = _Stage(robot, solver, q_shape, q_shape,
                                 wrist_poses_from_transforms(transforms),
                                 functools.partial(fingertip_errors, robot,
                                                   keypoints=keypoints), {"frame": "wrist"})
            continue
        check()
        stages[one] = _world_stage(robot, solver, q_shape, seq, one, fk, obj, config.world,
                                   fps, bound, check)
    return _finish_all(stages, fps, config.rate_hz, config.time_scaling)


def _world_stage(robot: RobotHand, solver: KeypointSolver, q_shape: np.ndarray, seq: HOISequence,
                 side: str, fk: Any, obj: Any, options: Optional[WorldFitOptions],
                 fps: float, bound: bool, check: Callable[[], None]) -> _Stage:
    """Run the object-aware world fit and collision resolution of one side."""
    transforms = np.asarray(fk.transforms)[:, 0]
    feats = np.asarray(seq.object, dtype=np.float64)
    contact = np.asarray(seq.contact, dtype=bool)[:, 0 if side == "left" else 1]
    fit = fit_in_world(robot, q_shape, np.asarray(fk.keypoints), transforms, obj, feats,
                       options, contact)
    motion = _filtered(robot, fit.q, fps, bound)
    check()
    q, base = _resolved(robot, motion, fit, transforms, obj, feats, options, contact)
    meta = {"frame": "world_fit", "object_aware": obj is not None,
            "base_offset_mean_m": float(np.linalg.norm(fit.base_offset, axis=1).mean()),
            "penetration_push_max_m": float(np.linalg.norm(fit.push, axis=1).max())}
    return _Stage(robot, solver, motion, q, wrist_poses_from_transforms(base),
                  functools.partial(world_fingertip_errors, robot, base_transforms=base,
                                    tip_targets=fit.tip_targets), meta)
