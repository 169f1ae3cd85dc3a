"""The one place where ``hoigpt_msgs`` messages and core types are converted.

Nodes call these functions and nothing else touches message fields, so the mapping
between the 208-d feature layout and the ROS messages is defined once:

* ``HandPose.wrist`` holds the wrist joint position (m) and the global wrist
  orientation (rotation 0 of the hand feature) as a quaternion;
* ``HandPose.finger_axis_angle`` holds rotations 1..15 (MANO order) as axis-angle;
* ``ObjectPose`` holds the object translation, rotation and articulation angle;
* ``HOISequence.object_spec_json`` carries ``HOISequence.meta['object_spec']``.

Hands marked ``present = false`` are kept at their last pose in the core type (the
feature layout has no absent hands); the flag is reported in ``meta['hand_absent']``.
"""

from __future__ import annotations

import json
from typing import Optional

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Pose

from hoigpt_msgs.msg import HandPose, HOIFrame, HOISequence as HOISequenceMsg, ObjectPose

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import (NUM_JOINTS, HOISequence, object_feature, split_hand_feature,
                             split_object_feature)

SIDES = {"left": HandPose.SIDE_LEFT, "right": HandPose.SIDE_RIGHT}


# ----------------------------------------------------------------- small pieces
def duration_to_seconds(d: Duration) -> float:
    """``builtin_interfaces/Duration`` to seconds."""
    return float(d.sec) + float(d.nanosec) * 1e-9


def seconds_to_duration(t: float) -> Duration:
    """Seconds (>= 0) to ``builtin_interfaces/Duration``."""
    total_ns = int(round(float(t) * 1e9))
    return Duration(sec=total_ns // 1_000_000_000, nanosec=total_ns % 1_000_000_000)


def pose_to_msg(position: np.ndarray, rotmat: np.ndarray) -> Pose:
    """Convert a position (3,) and rotation matrix (3, 3) to ``geometry_msgs/Pose``."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    q = rot.matrix_to_quaternion(np.asarray(rotmat, dtype=np.float64))
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return pose


def msg_to_pose(pose: Pose, field: str) -> tuple:
    """``geometry_msgs/Pose`` to (position (3,), rotation matrix (3, 3)); checks the quaternion."""
    p, o = pose.position, pose.orientation
    position = np.array([p.x, p.y, p.z], dtype=np.float64)
    quat = np.array([o.x, o.y, o.z, o.w], dtype=np.float64)
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quat))):
        raise InvalidInput("non-finite pose", field)
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > 1e-3:
        raise InvalidInput(f"orientation must be a unit quaternion, norm is {norm:.4f}", field)
    return position, rot.quaternion_to_matrix(quat)


# ------------------------------------------------------------------------ hands
def hand_to_msg(feature: np.ndarray, side: str, contact: bool, scale: float,
                shape: np.ndarray) -> HandPose:
    """One frame's 99-d hand feature to ``HandPose``."""
    trans, rotmats = split_hand_feature(np.asarray(feature, dtype=np.float64))
    msg = HandPose(side=SIDES[side], present=True, scale=float(scale), in_contact=bool(contact))
    msg.wrist = pose_to_msg(trans, rotmats[0])
    msg.finger_axis_angle = rot.matrix_to_axis_angle(rotmats[1:]).reshape(45).astype(
        np.float32).tolist()
    msg.shape = np.asarray(shape, dtype=np.float32).reshape(10).tolist()
    return msg


def msg_to_hand(msg: HandPose, field: str) -> tuple:
    """``HandPose`` to (99-d feature, contact, scale, shape, present)."""
    position, wrist_rot = msg_to_pose(msg.wrist, f"{field}.wrist")
    fingers = np.asarray(msg.finger_axis_angle, dtype=np.float64)
    if fingers.shape != (45,) or not np.all(np.isfinite(fingers)):
        raise InvalidInput("must hold 45 finite numbers", f"{field}.finger_axis_angle")
    rotmats = np.concatenate([wrist_rot[None], rot.axis_angle_to_matrix(fingers.reshape(15, 3))])
    feat = np.concatenate([position, rot.matrix_to_rotation_6d(rotmats).reshape(NUM_JOINTS * 6)])
    return feat, bool(msg.in_contact), float(msg.scale), np.asarray(msg.shape), bool(msg.present)


# ------------------------------------------------------------------- sequences
def sequence_to_msg(seq: HOISequence, stamp=None, frame_id: str = "world") -> HOISequenceMsg:
    """Convert a core :class:`HOISequence` to ``hoigpt_msgs/HOISequence``."""
    seq.validate()
    msg = HOISequenceMsg(fps=float(seq.fps), object_id=seq.object_id,
                         captions=list(seq.captions))
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    spec = seq.meta.get("object_spec")
    msg.object_spec_json = json.dumps(spec) if spec is not None else ""
    o_trans, o_rot, o_art = split_object_feature(seq.object.astype(np.float64))
    frames = []
    for t in range(seq.num_frames):
        frame = HOIFrame(time_from_start=seconds_to_duration(seq.time[t]))
        frame.left = hand_to_msg(seq.left[t], "left", seq.contact[t, 0], seq.hand_scale[0],
                                 seq.hand_shape[0])
        frame.right = hand_to_msg(seq.right[t], "right", seq.contact[t, 1], seq.hand_scale[1],
                                  seq.hand_shape[1])
        frame.object = ObjectPose(pose=pose_to_msg(o_trans[t], o_rot[t]),
                                  articulation=float(o_art[t]))
        frames.append(frame)
    msg.frames = frames
    return msg


def msg_to_sequence(msg: HOISequenceMsg, field: str = "sequence") -> HOISequence:
    """``hoigpt_msgs/HOISequence`` to a validated core :class:`HOISequence`.

    Raises :class:`InvalidInput` naming the offending field, e.g. ``sequence.frames[3].left``.
    """
    if not msg.frames:
        raise InvalidInput("has no frames", f"{field}.frames")
    if not np.isfinite(msg.fps) or msg.fps <= 0:
        raise InvalidInput(f"must be > 0, got {msg.fps}", f"{field}.fps")
    n = len(msg.frames)
    left, right = np.zeros((n, 99)), np.zeros((n, 99))
    obj_t, obj_r, obj_a = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros(n)
    contact, time = np.zeros((n, 2), dtype=bool), np.zeros(n)
    absent = np.zeros((n, 2), dtype=bool)
    for i, frame in enumerate(msg.frames):
        where = f"{field}.frames[{i}]"
        for k, (hand, out) in enumerate(((frame.left, left), (frame.right, right))):
            side = ("left", "right")[k]
            feat, contact[i, k], scale, shape, present = msg_to_hand(hand, f"{where}.{side}")
            out[i] = feat
            absent[i, k] = not present
        obj_t[i], obj_r[i] = msg_to_pose(frame.object.pose, f"{where}.object.pose")
        obj_a[i] = frame.object.articulation
        time[i] = duration_to_seconds(frame.time_from_start)
    first = msg.frames[0]
    scales = np.array([first.left.scale or 1.0, first.right.scale or 1.0])
    shapes = np.stack([np.asarray(first.left.shape), np.asarray(first.right.shape)])
    meta = {}
    if msg.object_spec_json:
        try:
            meta["object_spec"] = json.loads(msg.object_spec_json)
        except json.JSONDecodeError as exc:
            raise InvalidInput(f"is not valid JSON: {exc}", f"{field}.object_spec_json")
    if absent.any():
        meta["hand_absent"] = absent.tolist()
    seq = HOISequence(left=left, right=right, object=object_feature(obj_t, obj_r, obj_a),
                      fps=float(msg.fps), object_id=msg.object_id, captions=list(msg.captions),
                      contact=contact, time=time, hand_scale=scales, hand_shape=shapes,
                      meta=meta)
    try:
        return seq.validate()
    except InvalidInput as exc:
        raise InvalidInput(exc.message, field) from exc


# ------------------------------------------------------------ robot results
def trajectory_to_msg(results: dict, header=None):
    """``{side: RetargetResult}`` to ``trajectory_msgs/JointTrajectory``.

    One side keeps the URDF joint names; ``both`` prefixes them ``left/`` and ``right/``
    (the two hands' URDFs share joint names) and uses the right hand's time base.
    """
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    sides = sorted(results, key=lambda s: s != "left")
    msg = JointTrajectory()
    if header is not None:
        msg.header = header
    prefix = len(sides) > 1
    base = results[sides[-1]]
    names, positions, velocities = [], [], []
    for side in sides:
        r = results[side]
        if r.num_frames != base.num_frames:
            raise InvalidInput("left and right trajectories differ in length", "results")
        names += [f"{side}/{n}" if prefix else n for n in r.joint_names]
        positions.append(np.asarray(r.positions, dtype=np.float64))
        velocities.append(np.asarray(r.velocities, dtype=np.float64))
    q, dq = np.concatenate(positions, axis=1), np.concatenate(velocities, axis=1)
    msg.joint_names = names
    msg.points = [JointTrajectoryPoint(positions=q[i].tolist(), velocities=dq[i].tolist(),
                                       time_from_start=seconds_to_duration(t))
                  for i, t in enumerate(base.time_from_start)]
    return msg


def wrist_poses_to_msgs(results: dict, header=None) -> list:
    """Wrist paths as ``geometry_msgs/PoseStamped`` (stamp = header stamp + time_from_start)."""
    from geometry_msgs.msg import PoseStamped

    out = []
    for side in sorted(results, key=lambda s: s != "left"):
        r = results[side]
        for t, pose in zip(r.time_from_start, r.wrist_poses):
            msg = PoseStamped()
            if header is not None:
                msg.header.frame_id = header.frame_id
                stamp_ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                stamp_ns += int(round(float(t) * 1e9))
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            msg.header.frame_id = msg.header.frame_id or "world"
            p, o = msg.pose.position, msg.pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in pose)
            out.append(msg)
    return out


def report_to_msg(report, header=None):
    """``robot.verification.VerificationReport`` to ``hoigpt_msgs/VerificationReport``."""
    from hoigpt_msgs.msg import VerificationCheck, VerificationReport

    msg = VerificationReport(passed=bool(report.passed), hand=str(report.hand),
                             timestep=float(report.timestep), sim_time=float(report.sim_time_s),
                             wall_time=float(report.wall_time_s))
    if header is not None:
        msg.header = header
    msg.checks = [VerificationCheck(name=c.name, side=c.side, value=float(c.value),
                                    threshold=float(c.threshold), unit=c.unit,
                                    passed=bool(c.passed)) for c in report.checks]
    msg.summary = "passed" if report.passed else report.reason()
    return msg


def header_or_default(header: Optional[object], frame_id: str = "world"):
    """Copy an input header to an output (REFERENCE: copy input headers to outputs)."""
    from std_msgs.msg import Header

    out = Header()
    if header is not None:
        out.stamp, out.frame_id = header.stamp, header.frame_id or frame_id
    else:
        out.frame_id = frame_id
    return out


__all__ = ["sequence_to_msg", "msg_to_sequence", "hand_to_msg", "msg_to_hand", "pose_to_msg",
           "msg_to_pose", "duration_to_seconds", "seconds_to_duration", "header_or_default",
           "trajectory_to_msg", "wrist_poses_to_msgs", "report_to_msg"]
