"""The gate's measurements of one replay: plan, penetration, contact, support, tracking."""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np

from ...core import rotations as rot
from ...core.sequence import longest_run
from .. import mujoco_scene as ms
from .config import SimulationConfig, VerificationConfig, check_spec
from .report import Check
from .timeline import HandTrack, Timeline
from .simulation import ReplayRecord


def plan_metrics(track: HandTrack, desc: ms.HandDescription) -> Dict[str, float]:
    """Joint-limit excursion (rad) and velocity ratio of one hand's plan."""
    idx = [desc.joint_names.index(n) for n in track.joint_names]
    lo, hi, vmax = desc.lower[idx], desc.upper[idx], desc.velocity[idx]
    q = track.positions
    excursion = np.maximum(lo - q, q - hi).clip(min=0.0)
    ratio = np.abs(track.velocities) / vmax
    worst_limit = int(np.argmax(excursion.max(axis=0))) if q.size else 0
    worst_vel = int(np.argmax(ratio.max(axis=0))) if q.size else 0
    return dict(joint_limit_violation=float(excursion.max(initial=0.0)),
                joint_limit_worst_joint=track.joint_names[worst_limit],
                joint_limit_violation_frames=int(np.any(excursion > 0, axis=1).sum()),
                joint_velocity_ratio=float(ratio.max(initial=0.0)),
                joint_velocity_worst_joint=track.joint_names[worst_vel])


def probe_depths(rec: ReplayRecord, tl: Timeline, sdf_model: Any, side: str) -> np.ndarray:
    """(S,) deepest penetration (m, >= 0) of ``side``'s probe spheres into the exact object.

    The sphere centres are taken into the object frame of the plan's object pose at each
    sample and measured with the object's analytic signed distance (negative inside), so a
    hand driven deep into an object reads its real depth; zeros when there are no probes.
    """
    centres = rec.probe_world.get(side)
    if centres is None or centres.shape[1] == 0:
        return np.zeros(len(rec.steps))
    steps = rec.steps
    mats = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])  # (S, 3, 3)
    local = np.einsum("sji,spj->spi", mats, centres - tl.obj_pos[steps][:, None])
    art = np.broadcast_to(tl.obj_art[steps][:, None], local.shape[:2])
    sd = np.asarray(sdf_model.signed_distance(local, art)[0])
    return (rec.probes[side].radius[None] - sd).max(axis=1).clip(min=0.0)


def scripted_metrics(rec: ReplayRecord, tl: Timeline, side: str, sim: SimulationConfig,
                     sdf_depth: Optional[np.ndarray] = None) -> Dict[str, float]:
    """Penetration, contact agreement and self-collision of one hand (scripted replay).

    Hand-object depth per sample is the larger of MuJoCo's contact depth and ``sdf_depth``
    (:func:`probe_depths`, the exact object's signed distance at the hand's probe spheres).
    """
    m = rec.in_plan
    contact_depth = (-rec.object_dist[side][m]).clip(min=0.0)
    exact = np.zeros_like(contact_depth) if sdf_depth is None else sdf_depth[m]
    depth = np.maximum(contact_depth, exact)
    penetrating = depth[depth > 0]
    sim_contact = rec.object_dist[side][m] < sim.contact_distance_m
    labels = tl.hands[side].labels[rec.steps[m]]
    agreement = float(np.mean(sim_contact == labels)) if m.any() else 1.0
    return dict(
        object_penetration_max=float(depth.max(initial=0.0)),
        object_penetration_contact_max=float(contact_depth.max(initial=0.0)),
        object_penetration_sdf_max=float(exact.max(initial=0.0)),
        object_penetration_mean=float(penetrating.mean()) if penetrating.size else 0.0,
        penetration_frame_fraction=float(np.mean(depth > sim.penetration_depth_m))
        if m.any() else 0.0,
        table_penetration_max=float((-rec.table_dist[side][m]).clip(min=0.0).max(initial=0)),
        self_penetration_max=float((-rec.self_dist[side][m]).clip(min=0.0).max(initial=0)),
        contact_agreement=agreement,
        sim_contact_fraction=float(sim_contact.mean()) if m.any() else 0.0,
        plan_contact_fraction=float(labels.mean()) if m.any() else 0.0,
        joint_tracking_error_max=float(rec.joint_error[side][m].max(initial=0.0)))


def needs_support(positions: np.ndarray, rotations: np.ndarray, hinge: np.ndarray,
                  height: np.ndarray, dt: Any, sim: SimulationConfig) -> np.ndarray:
    """(N,) bool: samples whose object is lifted or moves, turns or opens fast enough.

    ``positions`` (N, 3) m, ``rotations`` (N, 3, 3), ``hinge`` (N,) rad, ``height`` (N,)
    m above its rest, ``dt`` the (N - 1,) or scalar time between samples (s).
    """
    speed = np.r_[0.0, np.linalg.norm(np.diff(positions, axis=0), axis=1) / dt]
    turn = np.r_[0.0, rot.geodesic_angle(rotations[1:], rotations[:-1]) / dt]
    opening = np.r_[0.0, np.abs(np.diff(hinge)) / dt]
    moving = (speed > sim.support_speed_mps) | (np.maximum(turn, opening)
                                                > sim.support_angular_speed_rps)
    return (height > sim.support_lift_m) | moving


def support_metrics(rec: ReplayRecord, tl: Timeline, sim: SimulationConfig,
                    table_z: float = 0.0) -> Dict[str, float]:
    """Whether the object is ever off the table or moving with no hand touching it.

    Scripted replay: the object follows the plan, so a sample "needs support" when the
    object's lowest point is more than ``support_lift_m`` above the table or the plan moves
    it faster than ``support_speed_mps`` / ``support_angular_speed_rps`` (or turns its
    hinge that fast); it is "supported" when some hand is within ``contact_distance_m``.
    ``unsupported_object`` is the longest stretch (s) that needs support and has none.
    """
    m = rec.in_plan
    steps = rec.steps[m]
    if steps.size < 2 or not np.isfinite(rec.obj_low).any():
        return dict(unsupported_object=0.0, unsupported_fraction=0.0, needs_support_fraction=0.0)
    dt = np.diff(tl.step_time[steps]).clip(min=1e-9)
    mats = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])
    needs = needs_support(tl.obj_pos[steps], mats, tl.obj_art[steps],
                          rec.obj_low[m] - table_z, dt, sim)
    touched = np.zeros(steps.size, dtype=bool)
    for dist in rec.object_dist.values():
        touched |= dist[m] < sim.contact_distance_m
    unsupported = needs & ~touched
    sample_dt = float(np.median(dt))
    return dict(unsupported_object=longest_run(unsupported) * sample_dt,
                unsupported_fraction=float(unsupported.mean()),
                needs_support_fraction=float(needs.mean()))


def free_metrics(rec: ReplayRecord, tl: Timeline) -> Dict[str, float]:
    """Object tracking error and drop of the free replay, against the plan's object track."""
    m = rec.in_plan
    steps = rec.steps[m]
    pos_err = np.linalg.norm(rec.obj_pos[m] - tl.obj_pos[steps], axis=1)
    sim_rot = rot.quaternion_to_matrix(rec.obj_quat[m][:, [1, 2, 3, 0]])
    plan_rot = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])
    rot_err = np.degrees(rot.geodesic_angle(sim_rot, plan_rot)) if steps.size else np.zeros(0)
    fall = (tl.obj_pos[steps, 2] - rec.obj_pos[m, 2]).clip(min=0.0)
    held = tl.held[steps]
    return dict(object_position_error_max=float(pos_err.max(initial=0.0)),
                object_position_error_mean=float(pos_err.mean()) if pos_err.size else 0.0,
                object_rotation_error_max=float(np.max(rot_err, initial=0.0)),
                articulation_error_max=float(np.abs(rec.obj_art[m] - tl.obj_art[steps])
                                             .max(initial=0.0)),
                object_drop=float(fall[held].max(initial=0.0)),
                held_fraction=float(held.mean()) if held.size else 0.0)


def _make_check(name: str, value: float, cfg: VerificationConfig, side: str = "") -> \
        Optional[Check]:
    threshold = cfg.threshold(name)
    if threshold is None:
        return None
    unit, direction, mode = check_spec(name)
    ok = value >= threshold if direction == "min" else value <= threshold
    return Check(name, float(value), float(threshold), unit, bool(ok), side, mode,
                 gating=name not in cfg.report_only)
