"""Fidelity checks: whether the robot does what the human plan it was retargeted from does.

The physical checks judge whether a plan is plausible; a plausible plan can still do
something else entirely (a world fit that moved the base 24 cm leaves a hand upright
beside the bottle, touching nothing). These checks compare the plan with the human hand of
the sequence at each plan sample (mapped to sequence time through the plan's
``source_time`` when it was time-scaled):

* ``fingertip_error_mean``: robot fingertips (the plan's base pose and joints through the
  hand's FK) against the retargeting targets, in the world. Two conventions are scored
  and the better one counts: the world fit's (the human fingertips, moved out of the
  object and spread like :func:`..retarget.contact_aware_tips` does) and the
  shape-preserving one's (the keypoints scaled and shifted by the hand's YAML, on the
  human wrist), so a plan made either way is judged against its own targets.
* ``wrist_offset_mean``: the plan's base position against the human wrist.
* ``contact_tip_distance_mean``: while the plan's labels say contact, for each fingertip
  whose human counterpart is on the object (within the retargeter's ``contact_band_m``),
  how much farther from the object surface the robot fingertip is than the human one
  (distances clipped at 0: depth is the penetration checks' business): a grasp closing on
  air or round another part of the object reads large.
"""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np
from scipy.spatial.transform import Rotation

from ...core import rotations as rot
from ...core.geometry import signed_distance_world
from ...core.hand import KEYPOINT_NAMES
from ..hands import RobotHand, load_hand
from ..retarget import (WorldFitOptions, contact_aware_tips, finger_radius,
                        wrist_frame_keypoints, _sequence_fk)
from .config import SIDE_INDEX
from .timeline import interp_columns, plan_source_time


def fidelity_hand(hand: Any, side: str) -> Optional[RobotHand]:
    """Return the retargeting hand behind ``hand`` for ``side`` (None: a bare URDF).

    Fidelity needs the hand YAML's fingertip and keypoint map; a hand given as a URDF path
    or a scene description has none.
    """
    if isinstance(hand, RobotHand):
        return hand if hand.side == side else load_hand(hand.yaml_path, side)
    if isinstance(hand, str) and not hand.lower().endswith(".urdf"):
        return load_hand(hand, side)
    return None


def _human_at(seq: Any, side: str, times: np.ndarray) -> Dict[str, np.ndarray]:
    """Interpolate the human hand of ``side`` at sequence ``times``: keypoints, wrist, object."""
    fk = _sequence_fk(seq, side)
    keypoints = np.asarray(fk.keypoints, dtype=np.float64)
    transforms = np.asarray(fk.transforms, dtype=np.float64)[:, 0]
    t = np.asarray(seq.time, dtype=np.float64)
    t = t - t[0]
    local = wrist_frame_keypoints(keypoints, transforms)
    count = len(times)
    if len(t) == 1:
        quat = np.repeat(Rotation.from_matrix(transforms[:1, :3, :3]).as_quat(), count, axis=0)
    else:
        quat = rot.slerp_quaternions(times, t,
                                     Rotation.from_matrix(transforms[:, :3, :3]).as_quat())
    return {"keypoints": interp_columns(times, t, keypoints).reshape(count, -1, 3),
            "local": interp_columns(times, t, local).reshape(count, -1, 3),
            "wrist_pos": interp_columns(times, t, transforms[:, :3, 3]),
            "wrist_rot": Rotation.from_quat(quat).as_matrix(),
            "object": interp_columns(times, t, np.asarray(seq.object, dtype=np.float64)),
            "contact": _labels_at(seq, side, t, times)}


def _labels_at(seq: Any, side: str, t: np.ndarray, times: np.ndarray) -> np.ndarray:
    contact = np.asarray(seq.contact, dtype=bool)[:, SIDE_INDEX[side]]
    idx = np.clip(np.searchsorted(t, times + 1e-9, side="right") - 1, 0, len(t) - 1)
    return contact[idx]


def _robot_tips(hand: RobotHand, result: Any) -> np.ndarray:
    """World fingertip positions (T, F, 3) of the plan: its base poses and joints."""
    names = [str(n) for n in result.joint_names]
    q = np.tile(hand.clip(np.zeros(hand.num_joints)), (len(result.positions), 1))
    for k, name in enumerate(names):
        if name in hand.joint_names:
            q[:, hand.joint_names.index(name)] = np.asarray(result.positions)[:, k]
    poses = np.asarray(result.wrist_poses, dtype=np.float64)
    mats = Rotation.from_quat(poses[:, 3:]).as_matrix()
    local = hand.fingertip_positions(q)
    return np.einsum("tij,tkj->tki", mats, local) + poses[:, None, :3]


def fidelity_metrics(result: Any, seq: Any, hand: RobotHand, sdf_model: Any = None,
                     options: Optional[WorldFitOptions] = None) -> Dict[str, Any]:
    """Fingertip error, wrist offset and contact fingertip distance of one side's plan.

    ``sdf_model`` is the object the plan is verified against (``core.objects`` model, or
    None: no object-aware targets and no contact check). Lengths in m.
    """
    opts = options or WorldFitOptions()
    human = _human_at(seq, hand.side, plan_source_time(result))
    tip_idx = [KEYPOINT_NAMES.index(k) for k in hand.fingertip_keypoints]
    robot = _robot_tips(hand, result)
    radius = finger_radius(hand)
    world_targets = contact_aware_tips(human["keypoints"][:, tip_idx], radius, sdf_model,
                                       human["object"] if sdf_model is not None else None,
                                       opts)
    scaled = hand.targets(human["local"])[:, tip_idx]
    scaled_targets = np.einsum("tij,tkj->tki", human["wrist_rot"], scaled) \
        + human["wrist_pos"][:, None]
    errors = {name: float(np.linalg.norm(robot - target, axis=-1).mean())
              for name, target in (("world", world_targets), ("scaled", scaled_targets))}
    convention = min(errors, key=errors.get)
    base = np.asarray(result.wrist_poses, dtype=np.float64)[:, :3]
    offset = np.linalg.norm(base - human["wrist_pos"], axis=1)
    out: Dict[str, Any] = dict(
        fingertip_error_mean=errors[convention], fingertip_convention=convention,
        fingertip_error_world_mean=errors["world"], fingertip_error_scaled_mean=errors["scaled"],
        wrist_offset_mean=float(offset.mean()), wrist_offset_max=float(offset.max()))
    if sdf_model is not None:
        out.update(_contact_distance(robot, human["keypoints"][:, tip_idx], human, sdf_model,
                                     opts.contact_band_m))
    return out


def _contact_distance(robot: np.ndarray, human_tips: np.ndarray, human: Dict[str, Any],
                      sdf_model: Any, band: float) -> Dict[str, float]:
    """Return how much farther from the object the robot fingertips are than the human ones."""
    frames = np.flatnonzero(human["contact"])
    if frames.size == 0:
        return dict(contact_tip_distance_mean=0.0, contact_tip_pairs=0)
    feats = human["object"][frames]
    sd_human = np.asarray(signed_distance_world(sdf_model, human_tips[frames], feats)[0])
    sd_robot = np.asarray(signed_distance_world(sdf_model, robot[frames], feats)[0])
    touching = sd_human < band
    if not touching.any():
        return dict(contact_tip_distance_mean=0.0, contact_tip_pairs=0)
    # Only the robot tip standing off farther than the human one counts: deeper is the
    # penetration checks' business, and a human tip inside the object counts as on it.
    gap = (sd_robot.clip(min=0.0) - sd_human.clip(min=0.0)).clip(min=0.0)[touching]
    return dict(contact_tip_distance_mean=float(gap.mean()),
                contact_tip_distance_max=float(gap.max()), contact_tip_pairs=int(gap.size))
