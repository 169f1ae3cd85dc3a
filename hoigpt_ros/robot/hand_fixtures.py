"""Third-party-style robot hands for tests and benchmarks, written from the shipped ones.

Public hand URDFs (e.g. the dex-urdf Allegro, LEAP and Inspire) differ from the hands in
``sim/hands/`` in ways that matter to retargeting and the MuJoCo gate; these fixtures
have the same traits without copying any of them:

* the root frame is rotated so the fingers point along +z (not this project's +x);
* every collision geometry is a mesh file (binary STL, a few hundred triangles),
  slightly enlarged so that neighbouring links' collision meshes touch at zero pose;
* finer visual meshes, one file per link (OBJ or STL), under ``<visual>``;
* mesh paths ``package://<kind>/meshes/...`` (allegro_like) or relative ones;
* inspire_like keeps the shipped Inspire's mimic joints and gets a 0.5 rad/s velocity
  limit on every joint;
* the hand YAML is the one a new user writes from the docs: links and keypoints, no
  ``base_frame`` and no ``scaling`` (``with_base_frame=True`` adds the frame fix that
  ``hoigpt hand check`` suggests).

``python -m hoigpt_ros.robot.hand_fixtures OUT_DIR`` writes all of them.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np
import yaml

from ..core.errors import InvalidInput
from ..resources import share_path
from .retarget_kinematics import _origin, matrix_to_rpy

SIDES = ("right", "left")
# Collision meshes grow by this much on every side: the shipped hands keep 2-5 mm between
# neighbouring geoms (thumb base and palm, side by side fingers), which then overlap.
ENLARGE_M = 0.003
COLLISION_DETAIL = {"sphere": 1, "cylinder": 10}  # icosphere subdivisions, cylinder sections
VISUAL_DETAIL = {"sphere": 2, "cylinder": 16}
# The shipped YAML keys a new user copies from the docs (no frame, scaling or tuning).
USER_KEYS = ("fingertips", "keypoint_links", "finger_bases")


@dataclass(frozen=True)
class FixtureKind:
    """How one third-party-style hand is derived from a shipped hand."""

    source: str  # shipped hand name (config/hands/<source>.yaml, sim/hands/<source>_*.urdf)
    # Columns: where the original +x (fingers), +y and +z axes point in the new root frame.
    root_axes: tuple
    mesh_prefix: str  # "package://<kind>/" or "" (relative paths)
    visual_format: str  # "obj" or "stl"
    velocity: Optional[float] = None  # rad/s on every joint, None keeps the source's


KINDS: Dict[str, FixtureKind] = {
    "allegro_like": FixtureKind("allegro", ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),
                                "package://allegro_like/", "obj"),
    "leap_like": FixtureKind("leap", ((0, 0, 1), (-1, 0, 0), (0, -1, 0)), "", "stl"),
    "inspire_like": FixtureKind("inspire", ((0, 0, 1), (1, 0, 0), (0, 1, 0)), "./", "obj",
                                velocity=0.5),
}


def _rotation(kind: FixtureKind) -> np.ndarray:
    """Rotation taking original root coordinates to the new root's (columns = old axes)."""
    return np.array(kind.root_axes, dtype=float).T


def base_frame_fix(kind: str) -> Dict[str, List[float]]:
    """Return the ``base_frame`` entry that maps the fixture's root back to the wrist frame."""
    return {"rpy": [round(float(a), 6) for a in matrix_to_rpy(_rotation(KINDS[kind]))]}


def _set_origin(parent: ET.Element, matrix: np.ndarray) -> None:
    node = parent.find("origin")
    if node is None:
        node = ET.Element("origin")
        parent.insert(0, node)
    node.set("xyz", " ".join(f"{v:.6g}" for v in matrix[:3, 3]))
    node.set("rpy", " ".join(f"{v:.6g}" for v in matrix_to_rpy(matrix[:3, :3])))


def _primitive_mesh(geometry: ET.Element, detail: Dict[str, int], grow: float):
    """Mesh one URDF primitive (box, cylinder, sphere) in its own frame (None: not one)."""
    import trimesh

    box, cyl, sphere = geometry.find("box"), geometry.find("cylinder"), geometry.find("sphere")
    if box is not None:
        size = np.array([float(v) for v in box.get("size").split()]) + 2 * grow
        return trimesh.creation.box(extents=size)
    if cyl is not None:
        return trimesh.creation.cylinder(radius=float(cyl.get("radius")) + grow,
                                         height=float(cyl.get("length")) + 2 * grow,
                                         sections=detail["cylinder"])
    if sphere is not None:
        return trimesh.creation.icosphere(subdivisions=detail["sphere"],
                                          radius=float(sphere.get("radius")) + grow)
    return None


def _link_mesh(link: ET.Element, tag: str, detail: Dict[str, int], grow: float,
               to_root: np.ndarray):
    """All ``tag`` (visual/collision) primitives of a link as one mesh, or None."""
    import trimesh

    parts = []
    for element in link.findall(tag):
        geometry = element.find("geometry")
        mesh = _primitive_mesh(geometry, detail, grow) if geometry is not None else None
        if mesh is not None:
            mesh.apply_transform(to_root @ _origin(element, tag))
            parts.append(mesh)
    return trimesh.util.concatenate(parts) if parts else None


def _replace_geometry(link: ET.Element, tag: str, filename: Optional[str]) -> None:
    for element in link.findall(tag):
        link.remove(element)
    if filename is None:
        return
    element = ET.SubElement(link, tag)
    ET.SubElement(ET.SubElement(element, "geometry"), "mesh", filename=filename)


def _convert_link(link: ET.Element, name: str, kind: FixtureKind, mesh_dir: Path,
                  side: str, to_root: np.ndarray) -> None:
    files = {}
    for tag, detail, grow, ext in (("collision", COLLISION_DETAIL, ENLARGE_M, "stl"),
                                   ("visual", VISUAL_DETAIL, 0.0, kind.visual_format)):
        mesh = _link_mesh(link, tag, detail, grow, to_root)
        if mesh is None:
            files[tag] = None
            continue
        rel = f"meshes/{side}/{name}_{tag}.{ext}"
        if ext == "obj":
            (mesh_dir.parent / rel).write_text(
                mesh.export(file_type="obj", include_normals=False, digits=5))
        else:
            mesh.export(str(mesh_dir.parent / rel), file_type="stl")
        files[tag] = kind.mesh_prefix + rel
    # dex-urdf files list <visual> before <collision>, after <inertial>
    _replace_geometry(link, "visual", files["visual"])
    _replace_geometry(link, "collision", files["collision"])


def _rotate_root(root: ET.Element, root_link: str, rotation: np.ndarray) -> None:
    """Express the root link's inertial and its child joints in the rotated root frame."""
    turn = np.eye(4)
    turn[:3, :3] = rotation
    for link in root.findall("link"):
        if link.get("name") == root_link and link.find("inertial") is not None:
            inertial = link.find("inertial")
            _set_origin(inertial, turn @ _origin(inertial, "inertial"))
    for joint in root.findall("joint"):
        if joint.find("parent").get("link") == root_link:
            _set_origin(joint, turn @ _origin(joint, "joint"))


def _root_link(root: ET.Element) -> str:
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [link.get("name") for link in root.findall("link")
             if link.get("name") not in children]
    return roots[0]


def _write_urdf(name: str, kind: FixtureKind, side: str, out_dir: Path) -> Path:
    source = share_path("sim", "hands", f"{kind.source}_{side}.urdf")
    root = ET.parse(source).getroot()
    root.set("name", f"{name}_{side}")
    for comment_holder in root.findall("mujoco"):
        root.remove(comment_holder)  # third-party URDFs carry no MuJoCo compiler hints
    (out_dir / "meshes" / side).mkdir(parents=True, exist_ok=True)
    root_link = _root_link(root)
    rotation = _rotation(kind)
    for link in root.findall("link"):
        to_root = np.eye(4)
        if link.get("name") == root_link:
            to_root[:3, :3] = rotation
        _convert_link(link, link.get("name"), kind, out_dir / "meshes", side, to_root)
    _rotate_root(root, root_link, rotation)
    if kind.velocity is not None:
        for limit in root.iter("limit"):
            limit.set("velocity", f"{kind.velocity:g}")
    ET.indent(root, "  ")
    path = out_dir / f"{name}_{side}.urdf"
    path.write_text('<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n")
    return path


def _user_yaml(name: str, kind: FixtureKind, with_base_frame: bool) -> Dict:
    with open(share_path("config", "hands", f"{kind.source}.yaml"), encoding="utf-8") as fh:
        shipped = yaml.safe_load(fh)
    data = {"name": name,
            "urdf": {side: f"{name}_{side}.urdf" for side in SIDES},
            "base_link": shipped["base_link"]}
    data.update({key: shipped[key] for key in USER_KEYS if key in shipped})
    if with_base_frame:
        data["base_frame"] = base_frame_fix(name)
    return data


def write_third_party_hand(kind: str, out_dir: Path, with_base_frame: bool = False) -> Path:
    """Write the URDFs, meshes and hand YAML of ``kind`` under ``out_dir/kind``.

    Return the hand YAML's path. ``with_base_frame`` adds the ``base_frame`` that maps
    the rotated root back to the wrist frame (what ``hoigpt hand check`` asks for).
    """
    if kind not in KINDS:
        raise InvalidInput(f"unknown fixture hand {kind!r}; one of {', '.join(KINDS)}", "kind")
    spec = KINDS[kind]
    hand_dir = Path(out_dir) / kind
    hand_dir.mkdir(parents=True, exist_ok=True)
    for side in SIDES:
        _write_urdf(kind, spec, side, hand_dir)
    path = hand_dir / f"{kind}.yaml"
    path.write_text(f"# {kind}: a third-party-style hand (hoigpt_ros/robot/hand_fixtures.py)\n"
                    + yaml.safe_dump(_user_yaml(kind, spec, with_base_frame),
                                     sort_keys=False, default_flow_style=None))
    return path


def write_all(out_dir: Path, kinds: Sequence[str] = tuple(KINDS),
              with_base_frame: bool = False) -> List[Path]:
    """Write every fixture hand under ``out_dir``; return their YAML paths."""
    return [write_third_party_hand(k, out_dir, with_base_frame) for k in kinds]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Write the fixture hands to a folder (``python -m hoigpt_ros.robot.hand_fixtures``)."""
    parser = argparse.ArgumentParser(prog="python -m hoigpt_ros.robot.hand_fixtures",
                                     description="write third-party-style hand fixtures")
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--kind", choices=sorted(KINDS), action="append",
                        help="only these hands (default: all)")
    parser.add_argument("--with-base-frame", action="store_true",
                        help="add the base_frame fix to each YAML")
    args = parser.parse_args(argv)
    for path in write_all(args.out_dir, args.kind or tuple(KINDS), args.with_base_frame):
        print(path)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
