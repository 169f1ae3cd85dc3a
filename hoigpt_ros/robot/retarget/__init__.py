"""Retargeting of MANO-style hand trajectories to robot hand joint trajectories.

Pipeline per hand side: human keypoints (T, 21, 3) in MANO order (``core.hand``) are
expressed in the human wrist frame, scaled by the hand's ``scaling`` and mapped onto the
robot links named in its YAML (the robot base frame is the wrist frame); a solver turns
them into actuated joint values; then a zero-phase low-pass (the one-pole filter with the
hand's ``low_pass_alpha`` run forward and backward, so it adds no lag), a per-joint velocity
bound (at :data:`VELOCITY_MARGIN` of the limit) and an optional resampling to ``rate_hz``.
:func:`retarget_sequence` slows a motion the hand's velocity limits cannot follow down
instead of letting the bound lag it (:class:`TimeScaling`: the timeline is stretched where
needed; ``source_time`` maps each point back to the sequence, the gate replays the object
on that map).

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
the default-method rule on the same-run ``hoigpt bench retarget``: ``dls`` where it beats
``dex_position`` and ``dex_vector`` on both speed and fingertip error (keypoint and
world-fit paths), otherwise the dex-retargeting method with the lowest error.
``DEFAULT_METHOD`` (``dls``) is only the fallback of a YAML without the key.

Configuration
    :class:`RetargetConfig` holds the method and its options, the world fit and its
    options, the time scaling and the output rate; ``config.build_solver(hand)`` makes the
    hand's :class:`KeypointSolver` (:class:`DLSSolver` or :class:`DexSolver`), and
    :func:`retarget_sequence` / :func:`retarget_keypoints` take the config (or the keyword
    options it is built from). :meth:`RetargetConfig.from_dict` reads it from a YAML
    section, unknown keys refused.
"""

from __future__ import annotations

from .options import TIME_SCALING_MODES, DLSOptions, TimeScaling, WorldFitOptions
from .result import (DEFAULT_METHOD, METHODS, RESULT_FORMAT, RetargetResult, SIDE_CHOICES,
                     VELOCITY_MARGIN, WorldFit)
from .solvers import DexSolver, DLSSolver, KeypointSolver, RetargetConfig
from .targets import (robot_targets, sequence_keypoints, wrist_frame_keypoints,
                      wrist_poses_from_transforms)
from .targets import _sequence_fk  # noqa: F401
from .dls import solve_dls
from .filters import (bound_velocity, fingertip_errors, reach_fixes, resample,
                      resample_poses, stretch_factors, zero_phase_lowpass)
from .collisions import (CollisionProxy, ProxyLayout, close_contact_gaps, collision_proxy,
                         finger_radius, point_jacobian, proxy_points, proxy_signed_distance,
                         resolve_collisions)
from .world_fit import (contact_aware_tips, finger_chains, fit_in_world, pad_contact_targets,
                        separate_points, sequence_object, solve_world_fit, world_fingertip_errors)
from .pipeline import resolve_method, retarget_keypoints, retarget_sequence, solve

__all__ = [
    "RetargetConfig", "KeypointSolver", "DLSSolver", "DexSolver", "WorldFit",
    "DLSOptions", "WorldFitOptions", "TimeScaling", "TIME_SCALING_MODES", "stretch_factors",
    "reach_fixes",
    "DEFAULT_METHOD", "METHODS", "RESULT_FORMAT", "RetargetResult", "SIDE_CHOICES",
    "VELOCITY_MARGIN", "robot_targets", "sequence_keypoints", "wrist_frame_keypoints",
    "wrist_poses_from_transforms", "solve_dls", "bound_velocity", "fingertip_errors", "resample",
    "resample_poses", "zero_phase_lowpass", "CollisionProxy", "ProxyLayout", "collision_proxy",
    "finger_radius", "close_contact_gaps", "point_jacobian", "proxy_points",
    "proxy_signed_distance",
    "resolve_collisions", "contact_aware_tips", "finger_chains", "fit_in_world",
    "pad_contact_targets", "separate_points", "sequence_object", "solve_world_fit",
    "world_fingertip_errors", "resolve_method", "retarget_keypoints", "retarget_sequence",
    "solve",
]
