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

from hoigpt_msgs.msg import HandPose, HOIFrame, HOISequence as HOISequenceMsg

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import (NUM_JOINTS, HOISequence, object_feature, split_hand_feature,
                             split_object_feature)

SIDES = {"left": HandPose.SIDE_LEFT, "right": HandPose.SIDE_RIGHT}
KEYPOINTS_PER_HAND = 21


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
def _pose_rows(pose: Pose) -> tuple:
    p, o = pose.position, pose.orientation
    return (p.x, p.y, p.z, o.x, o.y, o.z, o.w)


def _hand_msgs(feat: np.ndarray, side: str, contact: np.ndarray, scale: float,
               shape: np.ndarray) -> list:
    """All frames of one hand (T, 99) as ``HandPose`` messages (batched rotations)."""
    trans, rotmats = split_hand_feature(np.asarray(feat, dtype=np.float64))
    quats = rot.matrix_to_quaternion(rotmats[:, 0])
    fingers = rot.matrix_to_axis_angle(rotmats[:, 1:]).reshape(-1, 45).astype(np.float32)
    shape32 = np.asarray(shape, dtype=np.float32).reshape(10)
    out = []
    for t in range(feat.shape[0]):
        msg = HandPose(side=SIDES[side], present=True, scale=float(scale),
                       in_contact=bool(contact[t]))
        _fill_pose(msg.wrist, trans[t], quats[t])
        msg.finger_axis_angle = fingers[t]
        msg.shape = shape32.copy()
        out.append(msg)
    return out


def _fill_pose(pose: Pose, position: np.ndarray, quat: np.ndarray) -> None:
    pose.position.x, pose.position.y, pose.position.z = position.tolist()
    o = pose.orientation
    o.x, o.y, o.z, o.w = quat.tolist()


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
    o_quat = rot.matrix_to_quaternion(o_rot)
    lefts = _hand_msgs(seq.left, "left", seq.contact[:, 0], seq.hand_scale[0],
                       seq.hand_shape[0])
    rights = _hand_msgs(seq.right, "right", seq.contact[:, 1], seq.hand_scale[1],
                        seq.hand_shape[1])
    frames = []
    for t in range(seq.num_frames):
        frame = HOIFrame(time_from_start=seconds_to_duration(seq.time[t]), left=lefts[t],
                         right=rights[t])
        _fill_pose(frame.object.pose, o_trans[t], o_quat[t])
        frame.object.articulation = float(o_art[t])
        frames.append(frame)
    msg.frames = frames
    return msg


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def _checked_poses(rows: np.ndarray, where: list) -> tuple:
    """(T, 7) ``[x y z qx qy qz qw]`` rows -> positions, rotation matrices; errors name a frame."""
    bad = ~np.all(np.isfinite(rows), axis=1)
    if bad.any():
        raise InvalidInput("non-finite pose", where[_first_bad(bad)])
    norms = np.linalg.norm(rows[:, 3:], axis=1)
    bad = np.abs(norms - 1.0) > 1e-3
    if bad.any():
        i = _first_bad(bad)
        raise InvalidInput(f"orientation must be a unit quaternion, norm is {norms[i]:.4f}",
                           where[i])
    return rows[:, :3], rot.quaternion_to_matrix(rows[:, 3:])


def _hand_arrays(hands: list, field: str, side: str) -> tuple:
    """One side of every frame -> (T, 99) features, contact, absent (batched)."""
    n = len(hands)
    poses = np.array([_pose_rows(h.wrist) for h in hands], dtype=np.float64).reshape(n, 7)
    position, wrist_rot = _checked_poses(poses, [f"{field}.frames[{i}].{side}.wrist"
                                                 for i in range(n)])
    try:
        fingers = np.array([np.asarray(h.finger_axis_angle, dtype=np.float64)
                            for h in hands])
    except ValueError:  # rows of different lengths
        fingers = np.zeros((n, 0))
    if fingers.shape != (n, 45):
        lengths = [len(h.finger_axis_angle) for h in hands]
        i = next((k for k, size in enumerate(lengths) if size != 45), 0)
        raise InvalidInput("must hold 45 finite numbers",
                           f"{field}.frames[{i}].{side}.finger_axis_angle")
    bad = ~np.all(np.isfinite(fingers), axis=1)
    if bad.any():
        raise InvalidInput("must hold 45 finite numbers",
                           f"{field}.frames[{_first_bad(bad)}].{side}.finger_axis_angle")
    rotmats = np.concatenate([wrist_rot[:, None],
                              rot.axis_angle_to_matrix(fingers.reshape(n, 15, 3))], axis=1)
    feat = np.concatenate([position, rot.matrix_to_rotation_6d(rotmats).reshape(
        n, NUM_JOINTS * 6)], axis=1)
    contact = np.array([bool(h.in_contact) for h in hands], dtype=bool)
    absent = np.array([not h.present for h in hands], dtype=bool)
    _check_scale_and_shape(hands, field, side)
    return feat, contact, absent


def _check_scale_and_shape(hands: list, field: str, side: str) -> None:
    """One hand size per sequence: every frame's scale is finite and 0 or the first's."""
    scales = np.array([h.scale for h in hands], dtype=np.float64)
    first = scales[0] or 1.0
    bad = ~np.isfinite(scales) | ((scales != 0) & (np.abs(scales - first) > 1e-6 * first))
    if bad.any():
        i = _first_bad(bad)
        raise InvalidInput(f"must be finite and the same in every frame (0 = as frame 0), "
                           f"got {scales[i]:g}", f"{field}.frames[{i}].{side}.scale")
    shapes = np.array([np.asarray(h.shape, dtype=np.float64) for h in hands])
    bad = ~np.all(np.isfinite(shapes.reshape(len(hands), -1)), axis=1)
    if bad.any():
        raise InvalidInput("must hold finite numbers",
                           f"{field}.frames[{_first_bad(bad)}].{side}.shape")


def msg_to_sequence(msg: HOISequenceMsg, field: str = "sequence") -> HOISequence:
    """``hoigpt_msgs/HOISequence`` to a validated core :class:`HOISequence`.

    Raises :class:`InvalidInput` naming the offending field, e.g. ``sequence.frames[3].left``.
    All frames are converted at once (numpy), so a long sequence costs little more than
    reading its fields.
    """
    if not msg.frames:
        raise InvalidInput("has no frames", f"{field}.frames")
    if not np.isfinite(msg.fps) or msg.fps <= 0:
        raise InvalidInput(f"must be > 0, got {msg.fps}", f"{field}.fps")
    frames = list(msg.frames)
    n = len(frames)
    left, l_contact, l_absent = _hand_arrays([f.left for f in frames], field, "left")
    right, r_contact, r_absent = _hand_arrays([f.right for f in frames], field, "right")
    obj_rows = np.array([_pose_rows(f.object.pose) for f in frames], dtype=np.float64)
    obj_t, obj_r = _checked_poses(obj_rows.reshape(n, 7), [
        f"{field}.frames[{i}].object.pose" for i in range(n)])
    obj_a = np.array([f.object.articulation for f in frames], dtype=np.float64)
    time = np.array([duration_to_seconds(f.time_from_start) for f in frames])
    contact = np.stack([l_contact, r_contact], axis=1)
    absent = np.stack([l_absent, r_absent], axis=1)
    first = frames[0]
    scales = np.array([first.left.scale or 1.0, first.right.scale or 1.0])
    shapes = np.stack([np.asarray(first.left.shape), np.asarray(first.right.shape)])
    meta = {}
    if msg.object_spec_json:
        try:
            meta["object_spec"] = json.loads(msg.object_spec_json)
        except json.JSONDecodeError as exc:
            raise InvalidInput(f"is not valid JSON: {exc}", f"{field}.object_spec_json")
        except RecursionError:
            raise InvalidInput("is nested too deeply", f"{field}.object_spec_json") from None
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


# ------------------------------------------------------------- observed frames
def _rest_hand() -> np.ndarray:
    return np.concatenate([np.zeros(3), np.tile(rot.identity_6d(), NUM_JOINTS)])


def _observed_keypoints(msg: HandPose, field: str) -> Optional[np.ndarray]:
    """Return the 21 keypoints of an observed hand as (21, 3), or None when it has none."""
    count = len(msg.keypoints)
    if count == 0:
        return None
    if count != KEYPOINTS_PER_HAND:
        raise InvalidInput(f"must hold 0 or {KEYPOINTS_PER_HAND} points, got {count}",
                           f"{field}.keypoints")
    points = np.array([(p.x, p.y, p.z) for p in msg.keypoints], dtype=np.float64)
    if not np.all(np.isfinite(points)):
        raise InvalidInput("must be finite", f"{field}.keypoints")
    return points


def _observed_hand(msg: HandPose, field: str, previous: Optional[np.ndarray]) -> tuple:
    """(99-d feature, keypoints or None, scale, shape) of one observed hand.

    A hand given as keypoints keeps a placeholder feature (the fit replaces it); an
    absent hand (``present`` false) keeps its previous pose, so a tracker may send
    anything in its fields.
    """
    scale = float(msg.scale)
    shape = np.asarray(msg.shape, dtype=np.float64)
    if not np.isfinite(scale) or scale < 0 or not np.all(np.isfinite(shape)):
        raise InvalidInput("scale and shape must be finite (scale >= 0)", field)
    keypoints = _observed_keypoints(msg, field) if msg.present else None
    if keypoints is None and msg.present:
        feature = msg_to_hand(msg, field)[0]
    else:
        feature = previous.copy() if previous is not None else _rest_hand()
    return feature, keypoints, scale or 1.0, shape


def frame_to_observation(frame: HOIFrame, field: str = "frame", previous=None):
    """Convert an observed ``HOIFrame`` to a segmentation ``Observation`` (errors name the field).

    ``previous`` (the stream's last ``Observation``) gives the pose of an absent hand.
    """
    from ..runtime.segmentation import Observation

    hands = [_observed_hand(getattr(frame, side), f"{field}.{side}",
                            None if previous is None else getattr(previous, side))
             for side in ("left", "right")]
    position, rotmat = msg_to_pose(frame.object.pose, f"{field}.object.pose")
    articulation = float(frame.object.articulation)
    if not np.isfinite(articulation):
        raise InvalidInput("must be finite", f"{field}.object.articulation")
    obj = object_feature(position[None], rotmat[None], np.array([articulation]))[0]
    contact = np.array([frame.left.in_contact and frame.left.present,
                        frame.right.in_contact and frame.right.present], dtype=bool)
    return Observation(duration_to_seconds(frame.time_from_start), hands[0][0], hands[1][0],
                       obj, contact, (hands[0][1], hands[1][1]),
                       np.array([hands[0][2], hands[1][2]]),
                       np.stack([hands[0][3], hands[1][3]]))


def msg_to_observations(msg: HOISequenceMsg, field: str = "sequence") -> list:
    """Convert the frames of a ``HOISequence`` message to observations (poses or keypoints)."""
    out: list = []
    for i, frame in enumerate(msg.frames):
        out.append(frame_to_observation(frame, f"{field}.frames[{i}]",
                                        out[-1] if out else None))
    return out


def observation_to_frame(obs, keypoints: bool = False) -> HOIFrame:
    """Convert an ``Observation`` (fitted) to an ``HOIFrame``.

    With ``keypoints`` the hands are sent as a keypoint tracker would: the 21 FK points
    of each hand, with a default wrist pose and zero finger rotations.
    """
    from geometry_msgs.msg import Point

    from ..core.hand import hand_fk_from_feature

    frame = HOIFrame(time_from_start=seconds_to_duration(obs.time))
    for k, side in enumerate(("left", "right")):
        feature = np.asarray(getattr(obs, side), dtype=np.float64)
        msg = hand_to_msg(feature, side, bool(obs.contact[k]), float(obs.scale[k]),
                          obs.shape[k])
        if keypoints:
            points = np.asarray(hand_fk_from_feature(feature, side, float(obs.scale[k]))
                                .keypoints)
            msg.keypoints = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
            msg.wrist, msg.finger_axis_angle = Pose(), np.zeros(45, dtype=np.float32)
        setattr(frame, side, msg)
    trans, rotmat, art = split_object_feature(np.asarray(obs.object, dtype=np.float64))
    frame.object.pose = pose_to_msg(trans, rotmat)
    frame.object.articulation = float(art)
    return frame


__all__ = ["sequence_to_msg", "msg_to_sequence", "hand_to_msg", "msg_to_hand", "pose_to_msg",
           "msg_to_pose", "duration_to_seconds", "seconds_to_duration", "header_or_default",
           "trajectory_to_msg", "wrist_poses_to_msgs", "report_to_msg",
           "frame_to_observation", "msg_to_observations", "observation_to_frame"]
