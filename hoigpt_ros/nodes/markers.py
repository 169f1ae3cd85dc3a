"""RViz / Foxglove markers of an HOI sequence (pure numpy; messages built at the end).

:func:`sequence_markers` draws a few frames of a sequence, evenly spread from the first
to the last (older frames fainter): per frame and hand the 21 keypoints as a
``SPHERE_LIST`` and the 20 bones as a ``LINE_LIST`` (left blue, right orange, brighter
while in contact), and the object at its pose, as a ``TRIANGLE_LIST`` of its mesh, its
bounding box (``CUBE``) when the mesh is too big, or its surface samples (``POINTS``)
when no object model is known. Coordinates are the sequence's world frame, which is
REP 103 (x forward, y left, z up, metres). :func:`to_marker_array` turns the
:class:`MarkerSpec` list into a ``visualization_msgs/MarkerArray`` that first deletes
the previous result's markers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence

import numpy as np

from ..core import hand as hand_model
from ..core import rotations as rot
from ..core.sequence import split_object_feature

# (parent, child) keypoint pairs: the 15 finger joints to their parents, the tips to the
# last joint of their finger.
BONES = np.array([(int(p), j) for j, p in enumerate(hand_model.PARENTS) if p >= 0]
                 + [(int(p), 16 + k) for k, p in enumerate(hand_model.TIP_PARENTS)])
HAND_COLOURS = {"left": (0.20, 0.45, 1.00), "right": (1.00, 0.55, 0.10)}
OBJECT_COLOUR = (0.60, 0.60, 0.65)
CONTACT_GAIN = 1.35  # colour multiplier while the hand touches the object (as viz/render)
KEYPOINT_DIAMETER_M = 0.008
BONE_WIDTH_M = 0.004
OBJECT_POINT_M = 0.004
MIN_ALPHA = 0.25  # the first drawn frame; the last is opaque


@dataclass
class MarkerSpec:
    """One marker, without ROS types: ``kind`` names a ``visualization_msgs/Marker`` type."""

    ns: str
    id: int
    kind: str  # SPHERE_LIST, LINE_LIST, TRIANGLE_LIST, CUBE or POINTS
    color: tuple  # (r, g, b, a)
    scale: tuple = (1.0, 1.0, 1.0)
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    position: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0, 1.0)  # quaternion x, y, z, w


def frame_indices(num_frames: int, count: int) -> List[int]:
    """``count`` frame indices spread evenly over ``num_frames`` (first and last included)."""
    if num_frames <= 0:
        return []
    count = max(1, min(int(count), num_frames))
    if count == 1:
        return [num_frames - 1]
    return sorted({int(round(v)) for v in np.linspace(0, num_frames - 1, count)})


def _colour(rgb: Sequence[float], alpha: float, gain: float = 1.0) -> tuple:
    return tuple(float(min(1.0, c * gain)) for c in rgb) + (float(alpha),)


def hand_markers(keypoints: np.ndarray, side: str, contact: bool, alpha: float, ns: str,
                 first_id: int) -> List[MarkerSpec]:
    """Keypoints (21, 3) of one hand as a ``SPHERE_LIST`` and its bones as a ``LINE_LIST``."""
    colour = _colour(HAND_COLOURS[side], alpha, CONTACT_GAIN if contact else 1.0)
    points = np.asarray(keypoints, dtype=np.float64).reshape(hand_model.NUM_KEYPOINTS, 3)
    return [MarkerSpec(f"{ns}/{side}_keypoints", first_id, "SPHERE_LIST", colour,
                       (KEYPOINT_DIAMETER_M,) * 3, points),
            MarkerSpec(f"{ns}/{side}_bones", first_id, "LINE_LIST", colour,
                       (BONE_WIDTH_M, 0.0, 0.0), points[BONES.reshape(-1)])]


def object_marker(model: Any, feature: np.ndarray, alpha: float, ns: str, marker_id: int,
                  max_triangles: int, points: Optional[np.ndarray] = None
                  ) -> Optional[MarkerSpec]:
    """Draw the object at one frame's pose (10-d feature); None without a model or points."""
    trans, rotmat, art = split_object_feature(np.asarray(feature, dtype=np.float64))
    quat = tuple(float(v) for v in rot.matrix_to_quaternion(rotmat))
    position = tuple(float(v) for v in trans)
    colour = _colour(OBJECT_COLOUR, alpha)
    if model is None:
        if points is None or not len(points):
            return None
        return MarkerSpec(f"{ns}/object", marker_id, "POINTS", colour, (OBJECT_POINT_M,) * 2
                          + (0.0,), np.asarray(points, dtype=np.float64), position, quat)
    mesh = model.mesh(float(art))
    if 0 < len(mesh.faces) <= max_triangles:
        tris = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
        return MarkerSpec(f"{ns}/object", marker_id, "TRIANGLE_LIST", colour, (1.0,) * 3,
                          tris.reshape(-1, 3), position, quat)
    lo, hi = (np.asarray(v, dtype=np.float64) for v in model.bounding_box(float(art)))
    centre = trans + rotmat @ ((lo + hi) / 2.0)
    return MarkerSpec(f"{ns}/object", marker_id, "CUBE", colour,
                      tuple(float(v) for v in np.maximum(hi - lo, 1e-4)),
                      position=tuple(float(v) for v in centre), orientation=quat)


def sequence_markers(seq: Any, model: Any = None, frames: int = 5, max_triangles: int = 20000,
                     ns: str = "hoi") -> List[MarkerSpec]:
    """Markers of ``frames`` frames of ``seq`` (a core ``HOISequence``); see the module."""
    shown = frame_indices(seq.num_frames, frames)
    out: List[MarkerSpec] = []
    for k, t in enumerate(shown):
        alpha = 1.0 if len(shown) == 1 else MIN_ALPHA + (1 - MIN_ALPHA) * k / (len(shown) - 1)
        for s, side in enumerate(("left", "right")):
            fk = hand_model.hand_fk_from_feature(np.asarray(seq.hand(side)[t], np.float64),
                                                 side, float(seq.hand_scale[s]))
            out += hand_markers(np.asarray(fk.keypoints), side, bool(seq.contact[t, s]),
                                alpha, ns, t)
        obj = object_marker(model, seq.object[t], alpha, ns, t, max_triangles,
                            seq.object_points)
        if obj is not None:
            out.append(obj)
    return out


def to_marker_array(specs: Sequence[MarkerSpec], frame_id: str, stamp: Any = None,
                    clear: bool = True) -> Any:
    """``visualization_msgs/MarkerArray`` of ``specs`` (a ``DELETEALL`` first when ``clear``)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    out = MarkerArray()
    if clear:
        out.markers.append(Marker(action=Marker.DELETEALL))
    for spec in specs:
        m = Marker(ns=spec.ns, id=int(spec.id), type=getattr(Marker, spec.kind),
                   action=Marker.ADD, frame_locked=False)
        m.header.frame_id = frame_id
        if stamp is not None:
            m.header.stamp = stamp
        m.pose.position.x, m.pose.position.y, m.pose.position.z = spec.position
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = spec.orientation
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in spec.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = spec.color
        m.points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(spec.points).tolist()]
        out.markers.append(m)
    return out


__all__ = ["MarkerSpec", "BONES", "frame_indices", "hand_markers", "object_marker",
           "sequence_markers", "to_marker_array"]
