"""URDF kinematic trees and batched numpy forward kinematics / position Jacobians.

Only what retargeting needs: revolute, continuous, prismatic and fixed joints, ``<mimic>``
couplings (``q = multiplier * q_source + offset``) and link frames. Every function works on
a whole trajectory at once: joint arrays are (B, n) and results carry the leading B.
"""

from __future__ import annotations

import functools
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import InvalidInput

MOVING_TYPES = ("revolute", "continuous", "prismatic")
# Mesh formats MuJoCo reads; anything else (COLLADA .dae, .glb, ...) must be converted.
MUJOCO_MESH_FORMATS = (".stl", ".obj", ".msh")


@dataclass
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4 in the parent link frame
    axis: np.ndarray  # (3,) unit, joint frame
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    mimic: Optional[Tuple[str, float, float]] = None


@dataclass
class UrdfModel:
    """A parsed URDF: joints in topological order from the single root link."""

    name: str
    root: str
    links: List[str]
    joints: List[UrdfJoint]
    path: str = ""
    _index: Dict[str, int] = field(default_factory=dict, repr=False)

    @property
    def moving_joints(self) -> List[UrdfJoint]:
        """Joints with a degree of freedom (mimic joints included), in tree order."""
        return [j for j in self.joints if j.kind in MOVING_TYPES]

    def joint(self, name: str) -> UrdfJoint:
        """Return the joint called ``name`` (KeyError if absent)."""
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)


def _floats(text: Optional[str], count: int, default: Sequence[float], what: str) -> np.ndarray:
    if text is None:
        return np.asarray(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        raise InvalidInput(f"{what}: not numbers: {text!r}", "urdf") from None
    if values.shape != (count,):
        raise InvalidInput(f"{what}: expected {count} numbers, got {text!r}", "urdf")
    return values


def _origin(node: ET.Element, what: str) -> np.ndarray:
    out = np.eye(4)
    origin = node.find("origin")
    if origin is not None:
        out[:3, :3] = Rotation.from_euler(
            "xyz", _floats(origin.get("rpy"), 3, (0, 0, 0), what)).as_matrix()
        out[:3, 3] = _floats(origin.get("xyz"), 3, (0, 0, 0), what)
    return out


def _parse_joint(node: ET.Element) -> UrdfJoint:
    name = node.get("name") or ""
    kind = node.get("type") or ""
    parent, child = node.find("parent"), node.find("child")
    if not name or parent is None or child is None:
        raise InvalidInput(f"joint {name!r} needs a name, <parent> and <child>", "urdf")
    what = f"joint {name}"
    axis = _floats(node.find("axis").get("xyz") if node.find("axis") is not None else None,
                   3, (1, 0, 0), what)
    norm = np.linalg.norm(axis)
    if kind in MOVING_TYPES and norm < 1e-9:
        raise InvalidInput(f"{what}: zero axis", "urdf")
    joint = UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""),
                      _origin(node, what), axis / max(norm, 1e-12))
    limit = node.find("limit")
    if limit is not None and kind != "continuous":
        joint.lower = float(limit.get("lower", "0"))
        joint.upper = float(limit.get("upper", "0"))
    if limit is not None and limit.get("velocity") is not None:
        joint.velocity = float(limit.get("velocity"))
    mimic = node.find("mimic")
    if mimic is not None:
        joint.mimic = (mimic.get("joint", ""), float(mimic.get("multiplier", "1")),
                       float(mimic.get("offset", "0")))
    return joint


def parse_urdf(path: str) -> UrdfModel:
    """Parse the URDF at ``path``; raise InvalidInput naming the file when it is not one."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot parse URDF {path}: {exc}", "urdf") from None
    if root.tag != "robot":
        raise InvalidInput(f"{path}: root element is <{root.tag}>, not <robot>", "urdf")
    try:
        links = [node.get("name", "") for node in root.findall("link")]
        joints = [_parse_joint(node) for node in root.findall("joint")]
    except (InvalidInput, ValueError) as exc:
        raise InvalidInput(f"{path}: {exc}", "urdf") from None
    return _ordered_model(root.get("name", ""), links, joints, path)


def _ordered_model(name: str, links: List[str], joints: List[UrdfJoint],
                   path: str) -> UrdfModel:
    children = {j.child for j in joints}
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise InvalidInput(f"{path}: expected one root link, found {roots}", "urdf")
    missing = {j.parent for j in joints} | children
    missing -= set(links)
    if missing:
        raise InvalidInput(f"{path}: joints name undefined links {sorted(missing)}", "urdf")
    by_parent: Dict[str, List[UrdfJoint]] = {}
    for j in joints:
        by_parent.setdefault(j.parent, []).append(j)
    ordered: List[UrdfJoint] = []
    stack = list(reversed(by_parent.get(roots[0], [])))
    while stack:  # depth-first, children in file order (the URDF's joint order per finger)
        j = stack.pop()
        ordered.append(j)
        stack.extend(reversed(by_parent.get(j.child, [])))
    if len(ordered) != len(joints):
        raise InvalidInput(f"{path}: the joints do not form a tree", "urdf")
    names = {j.name for j in ordered}
    for j in ordered:
        if j.mimic is not None and j.mimic[0] not in names:
            raise InvalidInput(f"{path}: joint {j.name} mimics unknown {j.mimic[0]}", "urdf")
    return UrdfModel(name, roots[0], links, ordered, path)


def _cross_matrix(axis: np.ndarray) -> np.ndarray:
    """4x4 with the cross-product matrix of ``axis`` in its rotation block, zeros elsewhere."""
    k = np.zeros((4, 4))
    k[:3, :3] = [[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]
    return k


def _joint_products(joint: UrdfJoint) -> np.ndarray:
    """(m, 4, 4) constants whose products with a parent frame make the joint's child frame.

    A revolute child frame is ``parent @ origin @ (I + sin q K + (1 - cos q) K^2)``
    (Rodrigues, ``K`` the axis' cross-product matrix), so ``parent @ O``, ``parent @ O K``
    and ``parent @ O K^2`` are each one matrix product for every frame of a batch and the
    angle enters elementwise; a prismatic one adds ``q`` times ``parent @ origin @ S``
    (``S`` the axis in the translation column); a fixed one is ``parent @ origin``.
    """
    origin = joint.origin
    if joint.kind in ("revolute", "continuous"):
        k = _cross_matrix(joint.axis)
        return np.stack([origin, origin @ k, origin @ k @ k])
    if joint.kind == "prismatic":
        slide = np.zeros((4, 4))
        slide[:3, 3] = joint.axis
        return np.stack([origin, origin @ slide])
    return origin[None]


class Kinematics:
    """Batched FK and position Jacobians of a :class:`UrdfModel`.

    The free variables ``q`` (B, n) are the *actuated* joints (moving joints that are not
    mimics); mimic joints follow ``q_mimic = multiplier * q_source + offset``.
    """

    def __init__(self, model: UrdfModel) -> None:
        self.model = model
        moving = model.moving_joints
        self.all_joint_names = [j.name for j in moving]
        self.actuated_joint_names = [j.name for j in moving if j.mimic is None]
        act_index = {n: i for i, n in enumerate(self.actuated_joint_names)}
        # q_all = q_act @ coupling.T + offset (mimic chains resolved to their source)
        self.coupling = np.zeros((len(moving), len(self.actuated_joint_names)))
        self.offset = np.zeros(len(moving))
        for i, j in enumerate(moving):
            gain, off, source = 1.0, 0.0, j
            while source.mimic is not None:
                name, mult, add = source.mimic
                gain, off = gain * mult, off * mult + add
                source = model.joint(name)
            if source.kind not in MOVING_TYPES:
                raise InvalidInput(f"joint {j.name} mimics fixed {source.name}", "urdf")
            self.coupling[i, act_index[source.name]] = gain
            self.offset[i] = off
        self._moving_index = {j.name: i for i, j in enumerate(moving)}
        self.link_names = [model.root] + [j.child for j in model.joints]
        self._products = [_joint_products(j) for j in model.joints]

    def all_positions(self, q: np.ndarray) -> np.ndarray:
        """Every moving joint's value (B, n_all) for actuated values ``q`` (B, n)."""
        return q @ self.coupling.T + self.offset

    def forward(self, q: np.ndarray) -> Dict[str, np.ndarray]:
        """Link frames {link: (B, 4, 4)} in the root frame; also joint frames ('@joint')."""
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        q_all = self.all_positions(q)
        batch = q.shape[0]
        frames = {self.model.root: np.broadcast_to(np.eye(4), (batch, 4, 4))}
        for j, products in zip(self.model.joints, self._products):
            # (B, 4, 4) @ (4, 4) as one (4 B, 4) matrix product per constant
            flat = np.ascontiguousarray(frames[j.parent]).reshape(-1, 4)
            joint_frame = (flat @ products[0]).reshape(batch, 4, 4)
            child = joint_frame
            if j.kind in ("revolute", "continuous"):
                angle = q_all[:, self._moving_index[j.name], None, None]
                child = joint_frame + np.sin(angle) * (flat @ products[1]).reshape(batch, 4, 4) \
                    + (1.0 - np.cos(angle)) * (flat @ products[2]).reshape(batch, 4, 4)
            elif j.kind == "prismatic":
                child = joint_frame + q_all[:, self._moving_index[j.name], None, None] \
                    * (flat @ products[1]).reshape(batch, 4, 4)
            if j.kind in MOVING_TYPES:
                frames["@" + j.name] = joint_frame
            frames[j.child] = child
        return frames

    def link_positions(self, q: np.ndarray, links: Sequence[str]) -> np.ndarray:
        """(B, K, 3) origins of ``links`` in the root frame."""
        frames = self.forward(q)
        return np.stack([frames[name][:, :3, 3] for name in links], axis=1)

    def ancestors(self, link: str) -> List[str]:
        """Names of the moving joints between the root and ``link``."""
        parent_joint = {j.child: j for j in self.model.joints}
        out = []
        while link in parent_joint:
            j = parent_joint[link]
            if j.kind in MOVING_TYPES:
                out.append(j.name)
            link = j.parent
        return out


# ------------------------------------------------------------------------- mesh files
@dataclass
class MeshRef:
    """One ``<mesh filename=...>`` of a URDF and the file it resolves to."""

    link: str
    role: str  # "visual" or "collision"
    filename: str  # as written in the URDF
    path: str  # absolute path it resolves to (may not exist)


def _package_candidates(urdf_dir: Path, package: str, rest: str) -> List[Path]:
    """Where ``package://<package>/<rest>`` may live, most specific first."""
    out = []
    for folder in [urdf_dir] + list(urdf_dir.parents):
        if folder.name == package:
            out.append(folder / rest)
        out.append(folder / package / rest)
    try:  # an installed ROS package
        from ament_index_python.packages import get_package_share_directory
        out.append(Path(get_package_share_directory(package)) / rest)
    except (ImportError, LookupError, ValueError):
        pass
    out.append(urdf_dir / rest)  # meshes shipped next to the URDF
    return out


def resolve_mesh_path(urdf_path: str, filename: str) -> str:
    """Absolute path of a URDF mesh filename (``package://``, ``file://`` or relative).

    ``package://PKG/REST`` is looked up in a folder called PKG at or above the URDF's
    folder, then in PKG's ament share folder, then next to the URDF; the first existing
    file wins (the first candidate is returned when none exists, for the error message).
    """
    urdf_dir = Path(os.path.dirname(os.path.abspath(urdf_path)))
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = _package_candidates(urdf_dir, package, rest)
        found = [c for c in candidates if c.is_file()]
        return str((found or candidates)[0])
    return os.path.normpath(os.path.join(urdf_dir, filename))  # an absolute name stays


def _urdf_root(path: str) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InvalidInput(f"cannot parse URDF {path}: {exc}", "urdf") from None
    return root


def mesh_refs(urdf_path: str) -> List[MeshRef]:
    """Every mesh a URDF's links name, visual and collision, resolved to files."""
    path = os.path.abspath(urdf_path)
    return list(_mesh_refs_cached(path, os.path.getmtime(path)))


@functools.lru_cache(maxsize=64)
def _mesh_refs_cached(urdf_path: str, mtime: float) -> Tuple[MeshRef, ...]:
    out = []
    for link in _urdf_root(urdf_path).findall("link"):
        for role in ("visual", "collision"):
            for element in link.findall(role):
                for mesh in element.iter("mesh"):
                    name = mesh.get("filename", "")
                    out.append(MeshRef(link.get("name", ""), role, name,
                                       resolve_mesh_path(urdf_path, name)))
    return tuple(out)


def matrix_to_rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (3,) of a 3x3 rotation (the inverse of ``_origin``'s)."""
    with warnings.catch_warnings():  # gimbal lock: any split of the two angles is right
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(rotation).as_euler("xyz")


def _origin_text(matrix: np.ndarray) -> Dict[str, str]:
    rpy = matrix_to_rpy(matrix[:3, :3])
    return {"xyz": " ".join(f"{v:.9g}" for v in matrix[:3, 3]),
            "rpy": " ".join(f"{v:.9g}" for v in rpy)}


def wrapped_urdf_text(urdf_path: str, base_to_wrist: Optional[np.ndarray] = None,
                      wrist_link: str = "wrist") -> str:
    """Rewrite a URDF with absolute mesh paths and, given ``base_to_wrist``, a new root.

    ``base_to_wrist`` (4x4) is the wrist frame's pose in the URDF root link's frame; the
    new root ``wrist_link`` is that frame and holds the old root on a fixed joint, so
    every consumer of the file (FK, MuJoCo, dex-retargeting) sees the wrist convention.
    """
    root = _urdf_root(urdf_path)
    resolved = {ref.filename: ref.path for ref in mesh_refs(urdf_path)}
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        mesh.set("filename", resolved.get(name) or resolve_mesh_path(urdf_path, name))
    if base_to_wrist is not None:
        old_root = _ordered_model(root.get("name", ""),
                                  [n.get("name", "") for n in root.findall("link")],
                                  [_parse_joint(n) for n in root.findall("joint")],
                                  urdf_path).root
        index = list(root).index(root.findall("link")[0])
        root.insert(index, ET.Element("link", name=wrist_link))
        joint = ET.Element("joint", name=f"{wrist_link}_to_{old_root}", type="fixed")
        ET.SubElement(joint, "parent", link=wrist_link)
        ET.SubElement(joint, "child", link=old_root)
        ET.SubElement(joint, "origin", _origin_text(np.linalg.inv(base_to_wrist)))
        root.insert(index + 1, joint)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
