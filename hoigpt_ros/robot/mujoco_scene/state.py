"""Read and write a compiled scene's state: hand and object poses, probe spheres."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import mujoco

from .description import CAT_HAND, CAT_OBJECT, HandScene


def set_hand_pose(scene: HandScene, data: Any, side: str, wrist_pos: np.ndarray,
                  wrist_quat_wxyz: np.ndarray, joints: np.ndarray) -> None:
    """Teleport a hand: base and mocap target at the wrist pose, joints at ``joints``."""
    hb = scene.hands[side]
    data.mocap_pos[hb.mocap_id] = wrist_pos
    data.mocap_quat[hb.mocap_id] = wrist_quat_wxyz
    data.qpos[hb.root_qpos:hb.root_qpos + 3] = wrist_pos
    data.qpos[hb.root_qpos + 3:hb.root_qpos + 7] = wrist_quat_wxyz
    q = np.asarray(joints, dtype=np.float64)
    data.qpos[hb.qpos_adr] = q
    for follower, leader, c0, c1 in hb.mimic:
        data.qpos[follower] = c0 + c1 * data.qpos[leader]
    data.qvel[hb.dof_adr] = 0.0
    data.qvel[scene.model.jnt_dofadr[scene.model.body_jntadr[hb.base_body]]
              + np.arange(6)] = 0.0
    data.ctrl[hb.actuator_ids] = q[hb.actuated]


def set_object_pose(scene: HandScene, data: Any, pos: np.ndarray, quat_wxyz: np.ndarray,
                    articulation: float = 0.0) -> None:
    """Place the object (mocap target when scripted, free joint when free)."""
    ob = scene.obj
    if ob is None:
        return
    if ob.mocap_id >= 0:
        data.mocap_pos[ob.mocap_id] = pos
        data.mocap_quat[ob.mocap_id] = quat_wxyz
    if ob.free_qpos >= 0:
        data.qpos[ob.free_qpos:ob.free_qpos + 3] = pos
        data.qpos[ob.free_qpos + 3:ob.free_qpos + 7] = quat_wxyz
        dof = scene.model.jnt_dofadr[scene.model.body_jntadr[ob.base_body]]
        data.qvel[dof:dof + 6] = 0.0
    if ob.hinge_qpos >= 0:
        data.qpos[ob.hinge_qpos] = articulation
        data.qvel[ob.hinge_dof] = 0.0


def object_state(scene: HandScene, data: Any) -> tuple:
    """Object (position (3,), quaternion w,x,y,z (4,), articulation) as simulated."""
    ob = scene.obj
    if ob is None:
        return np.zeros(3), np.array([1.0, 0, 0, 0]), 0.0
    art = float(data.qpos[ob.hinge_qpos]) if ob.hinge_qpos >= 0 else 0.0
    return data.xpos[ob.base_body].copy(), data.xquat[ob.base_body].copy(), art


def object_lowest_z(scene: HandScene, data: Any) -> float:
    """Lowest world z of the object's collision geoms (their bounding boxes; inf if none).

    Exact for boxes and spheres, a little low for tilted capsules/cylinders (their box
    corners) - a bound that only ever calls a resting object resting.
    """
    geoms = np.flatnonzero(scene.geom_category == CAT_OBJECT)
    if geoms.size == 0:
        return float("inf")
    aabb = scene.model.geom_aabb[geoms]  # (G, 6): centre, half sizes in the geom frame
    rot = data.geom_xmat[geoms].reshape(-1, 3, 3)
    centre_z = data.geom_xpos[geoms, 2] + np.einsum("gj,gj->g", rot[:, 2], aabb[:, :3])
    extent_z = np.einsum("gj,gj->g", np.abs(rot[:, 2]), aabb[:, 3:])
    return float(np.min(centre_z - extent_z))


@dataclass
class ProbeSpheres:
    """Spheres inside a hand's collision geoms (their union lies inside the hand).

    A sphere of radius ``radius`` centred at ``local`` (in its geom's frame) penetrates an
    object by ``radius - sd(centre)``: a lower bound of the geom's true depth that, unlike
    MuJoCo's contact depth between two primitives, keeps growing as the geom goes deeper.
    """

    geoms: np.ndarray  # (P,) geom id
    local: np.ndarray  # (P, 3) centre in the geom frame
    radius: np.ndarray  # (P,)

    def world(self, data: Any) -> np.ndarray:
        """Sphere centres (P, 3) in the world at ``data``'s current kinematics."""
        mats = data.geom_xmat[self.geoms].reshape(-1, 3, 3)
        return data.geom_xpos[self.geoms] + np.einsum("pij,pj->pi", mats, self.local)


def _axis_points(half: float, radius: float) -> np.ndarray:
    """Centres along [-half + radius, half - radius] spaced at most ``radius`` apart."""
    reach = max(half - radius, 0.0)
    return np.linspace(-reach, reach, int(np.ceil(2 * reach / max(radius, 1e-6))) + 1)


def _geom_spheres(gtype: int, size: np.ndarray) -> tuple:
    """(centres (K, 3), radius) of spheres filling one primitive geom."""
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return np.zeros((1, 3)), float(size[0])
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r = float(size[0])
        z = _axis_points(float(size[1]) + r, r)
        return np.stack([0 * z, 0 * z, z], 1), r
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, half = float(size[0]), float(size[1])
        rho = min(r, half)
        z = _axis_points(half, rho)
        ring = r - rho
        if ring > 0.25 * rho:  # a flat disc: a ring of spheres reaches its rim
            ang = np.linspace(0, 2 * np.pi, max(6, int(np.ceil(2 * np.pi * ring / rho))),
                              endpoint=False)
            xy = np.r_[[[0.0, 0.0]], ring * np.stack([np.cos(ang), np.sin(ang)], 1)]
        else:
            xy = np.zeros((1, 2))
        pts = np.array([[x, y, zz] for x, y in xy for zz in z])
        return pts, rho
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        rho = float(np.min(size[:3]))
        axes = [_axis_points(float(h), rho) for h in size[:3]]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        return grid, rho
    return np.zeros((0, 3)), 0.0  # meshes/ellipsoids: covered by contact depth only


def probe_spheres(scene: HandScene, side: str) -> ProbeSpheres:
    """Probe spheres of one hand's collision geoms (see :class:`ProbeSpheres`)."""
    model = scene.model
    geoms, local, radius = [], [], []
    for g in np.flatnonzero(scene.geom_category == CAT_HAND[side]):
        if not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        pts, r = _geom_spheres(int(model.geom_type[g]), model.geom_size[g])
        if r <= 0 or len(pts) == 0:
            continue
        geoms += [g] * len(pts)
        local.append(pts)
        radius += [r] * len(pts)
    return ProbeSpheres(np.array(geoms, dtype=np.int64),
                        np.concatenate(local) if local else np.zeros((0, 3)),
                        np.array(radius, dtype=np.float64))
