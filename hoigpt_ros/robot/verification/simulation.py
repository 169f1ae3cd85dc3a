"""The MuJoCo replay of a plan along its timeline, recording distances and object state."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .. import mujoco_scene as ms
from .config import CANCEL_CHECK_STEPS
from .timeline import Timeline

import mujoco  # after mujoco_scene, which sets MUJOCO_GL before mujoco loads


@dataclass
class ReplayRecord:
    """Samples recorded during one replay."""

    mode: str
    steps: np.ndarray  # (S,) step index of each sample
    in_plan: np.ndarray  # (S,) bool
    object_dist: Dict[str, np.ndarray]  # side -> (S,) min hand-object contact distance
    table_dist: Dict[str, np.ndarray]
    self_dist: Dict[str, np.ndarray]
    joint_error: Dict[str, np.ndarray]  # side -> (S,) max |q_sim - q_plan| (rad)
    obj_pos: np.ndarray  # (S, 3) simulated
    obj_quat: np.ndarray  # (S, 4)
    obj_art: np.ndarray  # (S,)
    obj_low: np.ndarray  # (S,) lowest world z of the object's geoms
    wall_time_s: float = 0.0
    # side -> (S, P, 3) world centres of the hand's probe spheres (scripted replay only)
    probe_world: Dict[str, np.ndarray] = field(default_factory=dict)
    probes: Dict[str, ms.ProbeSpheres] = field(default_factory=dict)


def _min_distances(scene: ms.HandScene, data: Any) -> Dict[str, Tuple[float, float, float]]:
    """Per hand: min contact distance to the object, the table and its own other links."""
    n = data.ncon
    out = {}
    if n == 0:
        return {side: (np.inf, np.inf, np.inf) for side in scene.hands}
    cat = scene.geom_category[data.contact.geom[:n]]
    dist = data.contact.dist[:n]
    for side in scene.hands:
        code = ms.CAT_HAND[side]
        first, second = cat[:, 0] == code, cat[:, 1] == code
        other = np.where(first, cat[:, 1], cat[:, 0])
        involved = first | second
        vals = []
        for mask in (involved & (other == ms.CAT_OBJECT), involved & (other == ms.CAT_TABLE),
                     first & second):
            vals.append(float(dist[mask].min()) if mask.any() else np.inf)
        out[side] = tuple(vals)
    return out


def _initial_state(scene: ms.HandScene, data: Any, tl: Timeline) -> None:
    for side, track in tl.hands.items():
        ms.set_hand_pose(scene, data, side, track.wrist_pos[0], track.wrist_quat[0],
                         track.joints[0])
    ms.set_object_pose(scene, data, tl.obj_pos[0], tl.obj_quat[0], tl.obj_art[0])
    mujoco.mj_forward(scene.model, data)


def _apply_step(scene: ms.HandScene, data: Any, tl: Timeline, i: int) -> None:
    for side, track in tl.hands.items():
        hb = scene.hands[side]
        data.ctrl[hb.actuator_ids] = track.ctrl[i]
        data.mocap_pos[hb.mocap_id] = track.wrist_pos[i]
        data.mocap_quat[hb.mocap_id] = track.wrist_quat[i]
    ob = scene.obj
    if ob is not None and ob.mode == "scripted":
        data.mocap_pos[ob.mocap_id] = tl.obj_pos[i]
        data.mocap_quat[ob.mocap_id] = tl.obj_quat[i]
        if ob.hinge_qpos >= 0:
            data.qpos[ob.hinge_qpos] = tl.obj_art[i]
            data.qvel[ob.hinge_dof] = 0.0


def replay(scene: ms.HandScene, tl: Timeline, sample_every: int,
           on_sample: Optional[Callable[[Any, int], None]] = None,
           cancel: Optional[Callable[[], None]] = None) -> ReplayRecord:
    """Step the scene along the timeline, recording every ``sample_every`` steps.

    In a scripted scene contacts are switched off while stepping (the hand is a ghost that
    follows its servos) and switched on only to measure distances at each sample.
    ``cancel`` (if given) is called every :data:`CANCEL_CHECK_STEPS` steps and stops the
    replay by raising.
    """
    model, data = scene.model, scene.make_data()
    scripted = scene.obj is None or scene.obj.mode == "scripted"
    sample_steps = np.unique(np.r_[np.arange(0, len(tl.step_time), sample_every),
                                   len(tl.step_time) - 1])
    rec = _empty_record(scene, "scripted" if scripted else "free", sample_steps, tl)
    if scripted and scene.obj is not None and scene.obj.geometry.sdf_model is not None:
        rec.probes = {side: ms.probe_spheres(scene, side) for side in scene.hands}
        rec.probe_world = {side: np.zeros((len(sample_steps), len(p.geoms), 3))
                           for side, p in rec.probes.items()}
    _initial_state(scene, data, tl)
    contact_flag = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    flags_on = model.opt.disableflags
    start, k = time.perf_counter(), 0
    for i in range(len(tl.step_time)):
        if cancel is not None and i % CANCEL_CHECK_STEPS == 0:
            cancel()
        _apply_step(scene, data, tl, i)
        if k < len(sample_steps) and sample_steps[k] == i:
            _record_tracking(scene, data, tl, rec, k, i)
            saved = data.qpos.copy() if scripted else None
            if scripted:  # distances only: kinematics + collision, no dynamics
                model.opt.disableflags = flags_on
                _pose_at_plan(scene, data, tl, i)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_collision(model, data)
            _record(scene, data, rec, k)
            if on_sample is not None:
                on_sample(data, i)
            if saved is not None:
                data.qpos[:] = saved
            k += 1
        if scripted:
            model.opt.disableflags = flags_on | contact_flag
        mujoco.mj_step(model, data)
    model.opt.disableflags = flags_on
    rec.wall_time_s = time.perf_counter() - start
    return rec


def _empty_record(scene: ms.HandScene, mode: str, steps: np.ndarray,
                  tl: Timeline) -> ReplayRecord:
    s = len(steps)

    def per_side(fill: float) -> Dict[str, np.ndarray]:
        return {side: np.full(s, fill) for side in scene.hands}

    return ReplayRecord(mode, steps, tl.in_plan[steps], per_side(np.inf), per_side(np.inf),
                        per_side(np.inf), per_side(0.0), np.zeros((s, 3)), np.zeros((s, 4)),
                        np.zeros(s), np.full(s, np.inf))


def _pose_at_plan(scene: ms.HandScene, data: Any, tl: Timeline, step: int) -> None:
    """Put every hand exactly at the plan's base pose and joints (positions only).

    The scripted replay measures the plan, not the servo/weld lag behind it: with the
    object scripted along its track, a base lagging its mocap target by the weld's time
    constant reads as a gap (or a penetration) of speed x lag - 4 mm at 0.4 m/s.
    """
    for side, track in tl.hands.items():
        hb = scene.hands[side]
        data.qpos[hb.root_qpos:hb.root_qpos + 3] = track.wrist_pos[step]
        data.qpos[hb.root_qpos + 3:hb.root_qpos + 7] = track.wrist_quat[step]
        data.qpos[hb.qpos_adr] = track.joints[step]
        for follower, leader, c0, c1 in hb.mimic:
            data.qpos[follower] = c0 + c1 * data.qpos[leader]


def _record_tracking(scene: ms.HandScene, data: Any, tl: Timeline, rec: ReplayRecord,
                     k: int, step: int) -> None:
    """Servo tracking error of the simulated fingers against the plan (rad)."""
    for side, hb in scene.hands.items():
        rec.joint_error[side][k] = float(np.max(np.abs(
            data.qpos[hb.qpos_adr] - tl.hands[side].joints[step]), initial=0.0))


def _record(scene: ms.HandScene, data: Any, rec: ReplayRecord, k: int) -> None:
    for side, (d_obj, d_table, d_self) in _min_distances(scene, data).items():
        rec.object_dist[side][k] = d_obj
        rec.table_dist[side][k] = d_table
        rec.self_dist[side][k] = d_self
        if side in rec.probes:
            rec.probe_world[side][k] = rec.probes[side].world(data)
    pos, quat, art = ms.object_state(scene, data)
    rec.obj_pos[k], rec.obj_quat[k], rec.obj_art[k] = pos, quat, art
    rec.obj_low[k] = ms.object_lowest_z(scene, data)
