"""Generator of the robot hand URDFs shipped in ``sim/hands/``.

Run ``python scripts/hand_urdf_gen.py [OUT_DIR]`` to rewrite
``<hand>_right.urdf`` and ``<hand>_left.urdf`` for every hand below (the generated files
are committed, so nothing needs to run at install time).

The hands are *-like* descriptions written by this project from published kinematic facts
(joint names, limits, link lengths; the facts are in docs/ROBOT_HANDS.md): primitive geometry
only (boxes, cylinders, spheres), the same shapes for visual and collision, and inertials
computed from the primitives so that MuJoCo accepts every moving body.

Frame convention (shared with the human hand model): the root link's frame is the human
wrist frame, x wrist -> fingertips, y pinky -> thumb for the right hand, z out of the back
of the hand (the palm faces -z). Positive finger flexion curls toward -z; positive
abduction moves a finger toward the thumb. The left hand is the mirror image through the
x-z plane (thumb toward -y); joint axes are mirrored as pseudo-vectors, so a positive
angle means the same motion on both sides.
"""

from __future__ import annotations

import os
import sys
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

MIRROR = np.diag([1.0, -1.0, 1.0])
Y_AXIS, Z_AXIS, X_AXIS = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
CLEARANCE = 0.002  # m between geometry that MuJoCo would otherwise report in contact at rest


def transform(xyz: Sequence[float] = (0, 0, 0), rpy: Sequence[float] = (0, 0, 0)) -> np.ndarray:
    """Build a 4x4 homogeneous transform from a translation and URDF roll-pitch-yaw."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    out[:3, 3] = xyz
    return out


@dataclass
class Geom:
    kind: str  # box | cylinder | sphere
    size: Tuple[float, ...]  # box (sx, sy, sz); cylinder (radius, length); sphere (radius,)
    pose: np.ndarray  # 4x4 in the link frame

    def volume(self) -> float:
        if self.kind == "box":
            return float(np.prod(self.size))
        if self.kind == "cylinder":
            return float(np.pi * self.size[0] ** 2 * self.size[1])
        return float(4.0 / 3.0 * np.pi * self.size[0] ** 3)

    def unit_inertia(self) -> np.ndarray:
        """Inertia per unit mass about the centre, in the geometry's own frame."""
        if self.kind == "box":
            sx, sy, sz = self.size
            return np.diag([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy]) / 12.0
        if self.kind == "cylinder":
            r, h = self.size
            side = (3 * r * r + h * h) / 12.0
            return np.diag([side, side, r * r / 2.0])
        return np.eye(3) * 0.4 * self.size[0] ** 2


@dataclass
class Link:
    name: str
    mass: float
    geoms: List[Geom] = field(default_factory=list)


@dataclass
class Joint:
    name: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4 in the parent link frame
    kind: str = "revolute"
    axis: Tuple[float, float, float] = Y_AXIS
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 6.0
    effort: float = 1.0
    mimic: Optional[Tuple[str, float, float]] = None  # (joint, multiplier, offset)


@dataclass
class HandModel:
    name: str
    links: List[Link] = field(default_factory=list)
    joints: List[Joint] = field(default_factory=list)

    def add_link(self, name: str, mass: float, geoms: Sequence[Geom] = ()) -> str:
        self.links.append(Link(name, mass, list(geoms)))
        return name


@dataclass
class Segment:
    """One revolute joint of a finger chain and the link that follows it."""

    joint: str
    link: str
    axis: Tuple[float, float, float]
    lower: float
    upper: float
    length: float  # distance along the link's x to the next joint (or the tip)
    mimic: Optional[Tuple[str, float, float]] = None
    rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # extra rotation of the joint frame


def phalanx(length: float, radius: float, next_length: float = 1.0) -> List[Geom]:
    """Build a capsule-like phalanx along +x: a cylinder with a sphere at its far end.

    MuJoCo skips contacts between a parent and its child only, so a link followed by a
    zero-length link (two joints at one point) stops ``radius`` short of the joint and
    has no end sphere (likewise before a link shorter than ``radius``): its grandchild
    can then turn freely without touching it.
    """
    if length <= 1e-6:
        return []
    if next_length < radius + CLEARANCE:
        short = max(length - radius - CLEARANCE, 1e-3)
        pose = transform((short / 2.0, 0, 0), (0, np.pi / 2.0, 0))
        return [Geom("cylinder", (radius, short), pose)]
    body = transform((length / 2.0, 0, 0), (0, np.pi / 2.0, 0))
    return [Geom("cylinder", (radius, length), body),
            Geom("sphere", (radius,), transform((length, 0, 0)))]


def palm_box(knuckle_x: float, radius: float, width: float, thickness: float) -> Geom:
    """Build the palm: a box from the wrist to ``radius`` short of the nearest knuckle."""
    length = knuckle_x - radius - CLEARANCE
    return Geom("box", (length, width, thickness), transform((length / 2.0, 0, 0)))


def add_finger(hand: HandModel, parent: str, base: np.ndarray, segments: Sequence[Segment],
               tip_link: str, radius: float, mass: float, velocity: float = 6.0,
               effort: float = 1.0) -> None:
    """Append a serial finger: ``segments`` in order, then a fixed ``tip_link`` frame.

    The tip frame sits ``radius`` beyond the last link's end so that it lies on the
    fingertip surface (where the human fingertip keypoint is).
    """
    origin, link_parent = base, parent
    next_lengths = [seg.length for seg in segments[1:]] + [1.0]
    for seg, next_length in zip(segments, next_lengths):
        origin = origin @ transform((0, 0, 0), seg.rpy)
        hand.add_link(seg.link, mass, phalanx(seg.length, radius, next_length))
        hand.joints.append(Joint(seg.joint, link_parent, seg.link, origin, "revolute",
                                 seg.axis, seg.lower, seg.upper, velocity, effort, seg.mimic))
        origin, link_parent = transform((seg.length, 0, 0)), seg.link
        mass *= 0.8
    hand.add_link(tip_link, 1e-3)
    tip = transform((segments[-1].length + radius, 0, 0))
    hand.joints.append(Joint(f"{tip_link}_joint", link_parent, tip_link, tip, "fixed"))


OPPOSE = (-1.0, 0.0, 0.0)  # thumb opposition: about the palm's long axis, thumb under palm
ADDUCT = (0.0, 0.0, -1.0)  # thumb adduction: swings the thumb toward the index finger


def thumb_rpy(yaw: float, roll: float) -> Tuple[float, float, float]:
    """Return the thumb frame's roll-pitch-yaw after the opposition joint.

    x runs along the resting thumb (``yaw`` from the palm's long axis toward the thumb
    side) and z is rolled by ``roll`` toward the nail side.
    """
    rot = Rotation.from_euler("z", yaw) * Rotation.from_euler("x", roll)
    return tuple(float(v) for v in rot.as_euler("xyz"))


# ---------------------------------------------------------------------------- hands
def allegro() -> HandModel:
    """Allegro-like: 4 fingers x 4 joints, joint_0.0 .. joint_15.0 (thumb 12-15)."""
    hand = HandModel("allegro")
    hand.add_link("palm", 0.4, [palm_box(0.1, 0.012, 0.13, 0.04)])
    limits = [(-0.47, 0.47), (-0.196, 1.61), (-0.174, 1.709), (-0.227, 1.618)]
    lengths = [0.0164, 0.054, 0.0384, 0.0267]
    axes = [Z_AXIS, Y_AXIS, Y_AXIS, Y_AXIS]
    for finger, y in enumerate((0.0435, 0.0, -0.0435)):
        segs = [Segment(f"joint_{4 * finger + k}.0", f"link_{4 * finger + k}.0", axes[k],
                        *limits[k], lengths[k]) for k in range(4)]
        add_finger(hand, "palm", transform((0.1, y, 0.0)), segs,
                   f"link_{4 * finger + 3}.0_tip", 0.012, 0.04, velocity=6.0, effort=0.7)
    thumb = [("joint_12.0", "link_12.0", OPPOSE, (0.263, 1.396), 0.018),
             ("joint_13.0", "link_13.0", ADDUCT, (-0.105, 1.163), 0.03),
             ("joint_14.0", "link_14.0", Y_AXIS, (-0.189, 1.644), 0.051),
             ("joint_15.0", "link_15.0", Y_AXIS, (-0.162, 1.719), 0.042)]
    segs = [Segment(j, link, axis, *lim, length) for j, link, axis, lim, length in thumb]
    segs[1].rpy = thumb_rpy(1.0, -0.5)
    add_finger(hand, "palm", transform((0.03, 0.045, -0.034)), segs, "link_15.0_tip", 0.012,
               0.04, velocity=6.0, effort=0.7)
    return hand


def leap() -> HandModel:
    """LEAP-like: per finger mcp (flexion) then rot (abduction), pip, dip; thumb 4 joints."""
    hand = HandModel("leap")
    hand.add_link("palm_lower", 0.35, [palm_box(0.1, 0.011, 0.14, 0.035)])
    mcp, rot, pip, dip = (-0.314, 2.23), (-1.047, 1.047), (-0.506, 1.885), (-0.366, 2.042)
    for prefix, y in (("if", 0.045), ("mf", 0.0), ("rf", -0.045)):
        segs = [Segment(f"{prefix}_mcp", f"{prefix}_bs", Y_AXIS, *mcp, 0.012),
                Segment(f"{prefix}_rot", f"{prefix}_px", Z_AXIS, *rot, 0.048),
                Segment(f"{prefix}_pip", f"{prefix}_md", Y_AXIS, *pip, 0.036),
                Segment(f"{prefix}_dip", f"{prefix}_ds", Y_AXIS, *dip, 0.036)]
        add_finger(hand, "palm_lower", transform((0.1, y, 0)), segs, f"{prefix}_tip", 0.011,
                   0.04, velocity=8.0, effort=0.95)
    cmc, axl, tmcp, ipl = (-0.349, 2.094), (-0.349, 2.094), (-0.47, 2.443), (-1.34, 1.88)
    segs = [Segment("th_cmc", "th_mp", OPPOSE, *cmc, 0.012),
            Segment("th_axl", "th_bs", ADDUCT, *axl, 0.012, rpy=thumb_rpy(1.0, -0.5)),
            Segment("th_mcp", "th_px", Y_AXIS, *tmcp, 0.05),
            Segment("th_ipl", "th_ds", Y_AXIS, *ipl, 0.048)]
    add_finger(hand, "palm_lower", transform((0.03, 0.05, -0.031)), segs, "th_tip",
               0.011, 0.04, velocity=8.0, effort=0.95)
    return hand


def shadow() -> HandModel:
    """Shadow-like: WRJ2/WRJ1 wrist, 4 fingers (J4..J1, little finger also J5), thumb J5..J1.

    J1 (distal) follows J2 (middle) through a ``<mimic>`` with multiplier 1: the real hand
    couples them with one tendon (one actuator drives J1 + J2), modelled here as an equal
    split, so 24 joints with 20 actuated.
    """
    hand = HandModel("shadow")
    forearm = transform((-0.045, 0, 0), (0, np.pi / 2, 0))
    hand.add_link("forearm", 0.3, [Geom("cylinder", (0.03, 0.06), forearm)])
    hand.add_link("wrist", 0.1, [Geom("box", (0.03, 0.04, 0.025), transform((0.017, 0, 0)))])
    hand.joints.append(Joint("WRJ2", "forearm", "wrist", np.eye(4), axis=Z_AXIS,
                             lower=-0.524, upper=0.175, velocity=2.0, effort=10.0))
    hand.add_link("palm", 0.3, [palm_box(0.095, 0.009, 0.086, 0.028)])
    hand.joints.append(Joint("WRJ1", "wrist", "palm", transform((0.034, 0, 0)), axis=Y_AXIS,
                             lower=-0.698, upper=0.489, velocity=2.0, effort=30.0))
    j4, j3, j2 = (-0.349, 0.349), (-0.262, 1.571), (0.0, 1.571)
    for prefix, y in (("ff", 0.033), ("mf", 0.011), ("rf", -0.011)):
        _shadow_finger(hand, "palm", transform((0.095, y, 0)), prefix.upper(), prefix,
                       [j4, j3, j2])
    hand.add_link("lfmetacarpal", 0.03, phalanx(0.06, 0.009, 0.0))
    # LFJ5 cups the palm: about an axis along the palm, tilted toward the back of the hand
    lf_axis = (0.819, 0.0, 0.574)
    hand.joints.append(Joint("LFJ5", "palm", "lfmetacarpal", transform((0.035, -0.033, 0)),
                             axis=lf_axis, lower=0.0, upper=0.785, velocity=2.0, effort=2.0))
    _shadow_finger(hand, "lfmetacarpal", transform((0.06, 0.0, 0)), "LF", "lf", [j4, j3, j2])
    segs = [Segment("THJ5", "thbase", OPPOSE, -1.047, 1.047, 0.0),
            Segment("THJ4", "thproximal", ADDUCT, 0.0, 1.222, 0.038, rpy=thumb_rpy(1.0, -0.5)),
            Segment("THJ3", "thhub", Y_AXIS, -0.209, 0.209, 0.0),
            Segment("THJ2", "thmiddle", Z_AXIS, -0.698, 0.698, 0.032),
            Segment("THJ1", "thdistal", Y_AXIS, -0.262, 1.571, 0.025)]
    add_finger(hand, "palm", transform((0.03, 0.034, -0.025)), segs, "thtip",
               0.009, 0.02, velocity=2.0, effort=2.0)
    return hand


def _shadow_finger(hand: HandModel, parent: str, base: np.ndarray, upper: str, lower: str,
                   limits: List[Tuple[float, float]]) -> None:
    segs = [Segment(f"{upper}J4", f"{lower}knuckle", Z_AXIS, *limits[0], 0.0),
            Segment(f"{upper}J3", f"{lower}proximal", Y_AXIS, *limits[1], 0.045),
            Segment(f"{upper}J2", f"{lower}middle", Y_AXIS, *limits[2], 0.025),
            Segment(f"{upper}J1", f"{lower}distal", Y_AXIS, *limits[2], 0.016,
                    mimic=(f"{upper}J2", 1.0, 0.0))]
    add_finger(hand, parent, base, segs, f"{lower}tip", 0.009, 0.02, velocity=2.0, effort=2.0)


INSPIRE_MULTIPLIER, INSPIRE_OFFSET = 1.06399, -0.04545


def inspire() -> HandModel:
    """Inspire-like: 6 actuated joints; intermediate = 1.06399 * proximal - 0.04545."""
    hand = HandModel("inspire")
    hand.add_link("hand_base_link", 0.3, [palm_box(0.09, 0.008, 0.085, 0.03)])
    upper = 1.47
    inter = (INSPIRE_OFFSET, INSPIRE_MULTIPLIER * upper + INSPIRE_OFFSET)
    for prefix, y in (("index", 0.032), ("middle", 0.011), ("ring", -0.01), ("pinky", -0.031)):
        segs = [Segment(f"{prefix}_proximal_joint", f"{prefix}_proximal", Y_AXIS, 0.0, upper,
                        0.032),
                Segment(f"{prefix}_intermediate_joint", f"{prefix}_intermediate", Y_AXIS,
                        *inter, 0.036 if prefix in ("index", "ring") else 0.04,
                        mimic=(f"{prefix}_proximal_joint", INSPIRE_MULTIPLIER, INSPIRE_OFFSET))]
        x = 0.1 if prefix in ("middle",) else 0.097 if prefix in ("index", "ring") else 0.09
        add_finger(hand, "hand_base_link", transform((x, y, 0)), segs, f"{prefix}_tip", 0.008,
                   0.015, velocity=3.0, effort=1.0)
    segs = [Segment("thumb_proximal_yaw_joint", "thumb_proximal_base", OPPOSE,
                    0.0, 1.308, 0.012),
            Segment("thumb_proximal_pitch_joint", "thumb_proximal", Y_AXIS, 0.0, 0.6, 0.045,
                    rpy=thumb_rpy(0.8, -0.5)),
            Segment("thumb_intermediate_joint", "thumb_intermediate", Y_AXIS, 0.0, 0.8, 0.022,
                    mimic=("thumb_proximal_pitch_joint", 1.334, 0.0)),
            Segment("thumb_distal_joint", "thumb_distal", Y_AXIS, 0.0, 0.4, 0.02,
                    mimic=("thumb_proximal_pitch_joint", 0.667, 0.0))]
    add_finger(hand, "hand_base_link", transform((0.03, 0.03, -0.025)), segs,
               "thumb_tip", 0.008, 0.015, velocity=3.0, effort=1.0)
    return hand


HANDS: Dict[str, Callable[[], HandModel]] = {
    "allegro": allegro, "leap": leap, "shadow": shadow, "inspire": inspire}


# ---------------------------------------------------------------------------- mirroring
def mirror(hand: HandModel) -> HandModel:
    """Make the left hand: reflect every frame through the x-z plane (y -> -y)."""
    def refl(pose: np.ndarray) -> np.ndarray:
        out = np.eye(4)
        out[:3, :3] = MIRROR @ pose[:3, :3] @ MIRROR
        out[:3, 3] = MIRROR @ pose[:3, 3]
        return out

    left = HandModel(hand.name)
    for link in hand.links:
        left.links.append(Link(link.name, link.mass,
                               [Geom(g.kind, g.size, refl(g.pose)) for g in link.geoms]))
    for j in hand.joints:
        # an axis is a pseudo-vector: under a reflection M it maps to det(M) * M @ axis
        axis = tuple(float(a) for a in -(MIRROR @ np.asarray(j.axis, dtype=float)))
        left.joints.append(Joint(j.name, j.parent, j.child, refl(j.origin), j.kind, axis,
                                 j.lower, j.upper, j.velocity, j.effort, j.mimic))
    return left


# ---------------------------------------------------------------------------- URDF output
def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{float(v) + 0.0:.6g}" for v in values)


def _origin(parent: ET.Element, pose: np.ndarray) -> None:
    with warnings.catch_warnings():
        # a cylinder turned onto x is a pitch of pi/2: any roll/yaw split is as good
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(pose[:3, :3]).as_euler("xyz")
    ET.SubElement(parent, "origin", xyz=_fmt(pose[:3, 3]), rpy=_fmt(rpy))


def _geometry(parent: ET.Element, geom: Geom) -> None:
    shape = ET.SubElement(ET.SubElement(parent, "geometry"), geom.kind)
    if geom.kind == "box":
        shape.set("size", _fmt(geom.size))
    elif geom.kind == "cylinder":
        shape.set("radius", _fmt(geom.size[:1]))
        shape.set("length", _fmt(geom.size[1:]))
    else:
        shape.set("radius", _fmt(geom.size))


def _inertial(parent: ET.Element, link: Link) -> None:
    """Mass spread over the primitives by volume; a tiny sphere for geometry-less frames."""
    geoms = link.geoms or [Geom("sphere", (0.002,), np.eye(4))]
    volumes = np.array([g.volume() for g in geoms])
    masses = link.mass * volumes / volumes.sum()
    centres = np.array([g.pose[:3, 3] for g in geoms])
    com = (masses[:, None] * centres).sum(0) / link.mass
    inertia = np.zeros((3, 3))
    for g, m, c in zip(geoms, masses, centres):
        rot = g.pose[:3, :3]
        d = c - com
        inertia += m * (rot @ g.unit_inertia() @ rot.T + (d @ d) * np.eye(3) - np.outer(d, d))
    node = ET.SubElement(parent, "inertial")
    ET.SubElement(node, "origin", xyz=_fmt(com), rpy="0 0 0")
    ET.SubElement(node, "mass", value=_fmt([link.mass]))
    ET.SubElement(node, "inertia", ixx=_fmt([inertia[0, 0]]), ixy=_fmt([inertia[0, 1]]),
                  ixz=_fmt([inertia[0, 2]]), iyy=_fmt([inertia[1, 1]]),
                  iyz=_fmt([inertia[1, 2]]), izz=_fmt([inertia[2, 2]]))


def to_urdf(hand: HandModel, side: str) -> str:
    """Serialise ``hand`` as URDF text (``side`` names the robot)."""
    robot = ET.Element("robot", name=f"{hand.name}_{side}")
    robot.append(ET.Comment(
        f" {hand.name}-like {side} hand, generated by scripts/hand_urdf_gen.py; "
        "root frame = human wrist frame (x to fingertips, palm faces -z) "))
    # MuJoCo's URDF importer: keep fingertip frames as bodies and keep the visuals
    mujoco = ET.SubElement(robot, "mujoco")
    ET.SubElement(mujoco, "compiler", fusestatic="false", discardvisual="false",
                  balanceinertia="true")
    for link in hand.links:
        node = ET.SubElement(robot, "link", name=link.name)
        _inertial(node, link)
        for tag in ("visual", "collision"):
            for geom in link.geoms:
                part = ET.SubElement(node, tag)
                _origin(part, geom.pose)
                _geometry(part, geom)
    for j in hand.joints:
        node = ET.SubElement(robot, "joint", name=j.name, type=j.kind)
        _origin(node, j.origin)
        ET.SubElement(node, "parent", link=j.parent)
        ET.SubElement(node, "child", link=j.child)
        if j.kind == "fixed":
            continue
        ET.SubElement(node, "axis", xyz=_fmt(j.axis))
        ET.SubElement(node, "limit", lower=_fmt([j.lower]), upper=_fmt([j.upper]),
                      velocity=_fmt([j.velocity]), effort=_fmt([j.effort]))
        ET.SubElement(node, "dynamics", damping="0.05", friction="0.0")
        if j.mimic is not None:
            ET.SubElement(node, "mimic", joint=j.mimic[0], multiplier=_fmt([j.mimic[1]]),
                          offset=_fmt([j.mimic[2]]))
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def write_all(out_dir: str) -> List[str]:
    """Write ``<hand>_right.urdf`` and ``<hand>_left.urdf`` for every hand into ``out_dir``."""
    os.makedirs(out_dir, exist_ok=True)
    written = []
    for name, build in HANDS.items():
        right = build()
        for side, model in (("right", right), ("left", mirror(right))):
            path = os.path.join(out_dir, f"{name}_{side}.urdf")
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(to_urdf(model, side))
            written.append(path)
    return written


def default_out_dir() -> str:
    """``sim/hands`` of the source tree this script lives in."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "sim", "hands")


if __name__ == "__main__":  # pragma: no cover
    for written_path in write_all(sys.argv[1] if len(sys.argv) > 1 else default_out_dir()):
        print(written_path)
