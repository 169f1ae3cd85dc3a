"""The typed options of the retargeting solvers (the DLS keypoint solve, the world fit)."""

from __future__ import annotations

from dataclasses import dataclass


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
    resolve_tolerance_m: float = 1e-4  # excess left alone (numerical, not a collision)
    resolve_guard_m: float = 0.003  # spheres this close to violating are held in place
    resolve_damping: float = 1e-4  # Levenberg term of the resolution steps
    resolve_offset_damping: float = 1e-3  # ... on the base offset (joints move first)
    close_band_m: float = 0.02  # after the resolution: contact gaps up to this are closed (m)
    close_to_m: float = 0.002  # ... to this distance of the nearest proxy sphere (m)


TIME_SCALING_MODES = ("segment", "uniform", "off")


# A hand whose joints are slower than the human motion (a real Inspire: 0.5 rad/s) would
# lag the plan under the velocity bound, its fingers still closing when the object has
# long moved on. Instead the plan is slowed down: each frame interval lasts as long as the
# joint that needs the most time for it (at VELOCITY_MARGIN of its limit), so the motion
# stays the human's, only slower. ``segment`` stretches only the stretches that need it
# (the stretch factor is a running maximum over ``window_s``, averaged over the same
# window, so it never undershoots and changes smoothly); ``uniform`` stretches the whole
# timeline by the largest factor; ``off`` keeps the sequence's clock (the bound then lags).
@dataclass
class TimeScaling:
    """How a plan too fast for the hand's velocity limits is slowed down."""

    mode: str = "segment"
    window_s: float = 0.5  # smoothing window of the per-interval stretch factor (s)
    max_factor: float = 20.0  # at most this much slower; beyond it the bound lags
