"""Files named in goals are opened only under configured roots (pure Python, no rclpy).

A goal may name a hand YAML (``robot_hand``), and through it URDFs and their meshes, or
a mesh object (``object_spec_json``). :class:`FileRoots` resolves such a name only
under the package's share folders, its ``config/`` and the directories of the plan
node's ``allowed_dirs`` parameter. Anything else is refused with one message that does
not depend on whether the file exists, what it is, or whether it can be read, so a
client cannot probe the file system through the node.
"""

from __future__ import annotations

import hashlib
import os
import stat
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Iterable, List, Optional, Sequence, Tuple

import numpy as np

from ..core.errors import InvalidInput

HAND_SUFFIXES = (".yaml", ".yml")
URDF_SUFFIXES = (".urdf", ".xml")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".dae")
PACKAGE_PREFIX = "package://"


def refused(field: str) -> InvalidInput:
    """Return the one error for a path outside the roots (or unusable inside them)."""
    return InvalidInput("not an allowed file: only files under the configured roots "
                        "(the package share, config/ and allowed_dirs) may be named", field)


def looks_like_path(name: str) -> bool:
    """Whether a ``robot_hand`` value names a file rather than a shipped hand."""
    return (os.sep in name or "/" in name or name.endswith(HAND_SUFFIXES)
            or name.startswith((".", "~")))


@dataclass(frozen=True)
class FileRoots:
    """Directories under which goal-named files may be opened (real paths, no symlinks)."""

    roots: Tuple[str, ...]
    max_file_bytes: int = 10 * 1024 * 1024

    @classmethod
    def from_dirs(cls, dirs: Iterable[str], max_file_bytes: int = 10 * 1024 * 1024
                  ) -> "FileRoots":
        """Build from directory names; missing or non-directory entries are dropped."""
        real = []
        for d in dirs:
            if not d:
                continue
            path = os.path.realpath(os.path.expanduser(str(d)))
            if os.path.isdir(path) and path not in real:
                real.append(path)
        return cls(tuple(real), int(max_file_bytes))

    def contains(self, real_path: str) -> bool:
        """Whether an already resolved path lies under one of the roots."""
        return any(real_path == r or real_path.startswith(r.rstrip(os.sep) + os.sep)
                   for r in self.roots)

    def resolve(self, name: str, field: str, suffixes: Sequence[str] = (),
                base_dir: Optional[str] = None) -> str:
        """Return the real path of a regular, readable file under the roots, else refuse.

        ``name`` may be relative to ``base_dir`` (e.g. a URDF named by a hand YAML) and may
        be a ``package://hoigpt_ros/...`` URL. The check is made on the real path, after
        symlinks, and the error is the same whether or not the file exists.
        """
        text = str(name)
        if not text or "\x00" in text or len(text) > 4096:
            raise refused(field)
        if text.startswith(PACKAGE_PREFIX):
            rest = text[len(PACKAGE_PREFIX):]
            pkg, _, rel = rest.partition("/")
            if pkg != "hoigpt_ros" or not rel:
                raise refused(field)
            candidates = [os.path.join(r, rel) for r in self.roots]
        elif os.path.isabs(text) or base_dir is None:
            candidates = [text]
        else:
            candidates = [os.path.join(base_dir, text)]
        for candidate in candidates:
            real = os.path.realpath(candidate)
            if not self.contains(real):
                continue
            if suffixes and not real.lower().endswith(tuple(suffixes)):
                continue
            try:
                st = os.stat(real)
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode) and st.st_size <= self.max_file_bytes \
                    and os.access(real, os.R_OK):
                return real
        raise refused(field)

    def read_text(self, real_path: str, field: str) -> str:
        """Read a resolved file as UTF-8 text (a binary file is an input error)."""
        try:
            with open(real_path, "rb") as fh:
                data = fh.read(self.max_file_bytes + 1)
        except OSError:
            raise refused(field) from None
        if len(data) > self.max_file_bytes or b"\x00" in data:
            raise InvalidInput("is not a text file of at most max_file_bytes "
                               f"({self.max_file_bytes})", field)
        try:
            return data.decode("utf-8")
        except UnicodeDecodeError:
            raise InvalidInput("is not UTF-8 text", field) from None


def make_mesh_dir(name: str) -> Tuple[str, bool]:
    """Return ``(real path, owned)`` of a node's ``mesh_dir`` ('' = a new temporary one).

    ``owned`` is True for the temporary directory, which its node removes at exit.
    """
    if name:
        os.makedirs(name, exist_ok=True)
        return os.path.realpath(name), False
    return os.path.realpath(tempfile.mkdtemp(prefix="hoigpt_meshes_")), True


def write_mesh_file(vertices: np.ndarray, triangles: np.ndarray, mesh_dir: str) -> str:
    """Write a checked inline mesh as PLY under ``mesh_dir``; return its path.

    The file is named by the content's hash, so the same mesh again reuses its file (and
    the convex decomposition cached for it).
    """
    import trimesh

    data = np.ascontiguousarray(vertices, dtype=np.float64).tobytes() + \
        np.ascontiguousarray(triangles, dtype=np.int64).tobytes()
    path = os.path.join(mesh_dir, hashlib.sha256(data).hexdigest()[:24] + ".ply")
    if not os.path.isfile(path):
        trimesh.Trimesh(vertices, triangles, process=False).export(path)
    return path


def _urdf_names(urdf_entry: object) -> List[str]:
    if isinstance(urdf_entry, str):
        return [urdf_entry]
    if isinstance(urdf_entry, dict):
        return [str(v) for v in urdf_entry.values() if isinstance(v, str)]
    return []


def check_hand_file(roots: FileRoots, name: str, field: str = "robot_hand") -> str:
    """Resolve a hand YAML under ``roots`` and check every file it leads to; return its path.

    The YAML's ``urdf`` entries (relative to the YAML) and every ``filename`` a URDF names
    (its meshes) must lie under the roots too; binary or non-mapping content is an input
    error naming ``field``.
    """
    import yaml

    path = roots.resolve(name, field, HAND_SUFFIXES)
    try:
        data = yaml.safe_load(roots.read_text(path, field))
    except yaml.YAMLError:
        raise InvalidInput("is not valid YAML", field) from None
    except RecursionError:
        raise InvalidInput("is nested too deeply", field) from None
    if not isinstance(data, dict):
        raise InvalidInput("must hold a mapping (a hand YAML)", field)
    base = os.path.dirname(path)
    for urdf in _urdf_names(data.get("urdf")):
        urdf_path = roots.resolve(urdf, f"{field}.urdf", URDF_SUFFIXES, base)
        check_urdf_file(roots, urdf_path, f"{field}.urdf")
    return path


def check_urdf_file(roots: FileRoots, path: str, field: str) -> None:
    """Check a URDF under the roots: every mesh ``filename`` must resolve under them too."""
    text = roots.read_text(path, field)
    try:
        tree = ET.fromstring(text)
    except ET.ParseError:
        raise InvalidInput("is not valid XML", field) from None
    base = os.path.dirname(path)
    for element in tree.iter():
        filename = element.get("filename")
        if filename is not None:
            roots.resolve(filename, f"{field}.mesh", MESH_SUFFIXES, base)


__all__ = ["FileRoots", "check_hand_file", "check_urdf_file", "looks_like_path", "make_mesh_dir",
           "refused", "write_mesh_file"]
