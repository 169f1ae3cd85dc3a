"""Where the shipped data folders (``config/``, ``sim/``, ``models/``) are found.

In a source checkout they sit beside the ``hoigpt_ros`` package; in a colcon or
ament install they are under ``share/hoigpt_ros``. Symlinks are resolved first, so a
colcon ``--symlink-install`` build finds the source tree.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import List

from .core.errors import HOIError

PACKAGE = "hoigpt_ros"
SHARE_FOLDERS = ("config", "sim", "models")


@lru_cache(maxsize=1)
def share_roots() -> List[Path]:
    """Candidate roots holding ``config/`` / ``sim/`` / ``models/``, best first."""
    roots = [Path(__file__).resolve().parents[1]]
    try:
        from ament_index_python.packages import get_package_share_directory
        roots.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # noqa: BLE001 - no ament index, or the package is not installed
        pass
    roots.append(Path(sys.prefix) / "share" / PACKAGE)
    return [r for r in roots if any((r / f).is_dir() for f in SHARE_FOLDERS)]


def share_path(*parts: str, must_exist: bool = True) -> Path:
    """Return the first existing ``<root>/<parts...>`` (e.g. ``config/hands``)."""
    for root in share_roots():
        path = root.joinpath(*parts)
        if path.exists():
            return path
    if must_exist:
        where = ", ".join(str(r) for r in share_roots()) or "(no share folder found)"
        raise HOIError(f"cannot find {os.path.join(*parts)} in {where}", parts[0])
    roots = share_roots()
    return (roots[0] if roots else Path(__file__).resolve().parents[1]).joinpath(*parts)


MODEL_DIR_ENV = "HOIGPT_MODEL_DIR"


def default_model_dir() -> str:
    """``$HOIGPT_MODEL_DIR``, else the embedded ``models/default`` (source tree or share)."""
    return os.environ.get(MODEL_DIR_ENV) or str(share_path("models", "default",
                                                           must_exist=False))


CACHE_ENV = "HOIGPT_CACHE_DIR"


def cache_dir(name: str) -> Path:
    """Return the cache folder ``name`` (derived hand URDFs, convex parts ...), created.

    The cache root is ``$HOIGPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/hoigpt``
    (``~/.cache/hoigpt``); where it cannot be created (a read-only home, e.g. a service
    user) the system's temporary folder is used.
    """
    root = os.environ.get(CACHE_ENV) or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "hoigpt")
    folder = Path(root) / name
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        import tempfile

        folder = Path(tempfile.gettempdir()) / "hoigpt_cache" / name
        folder.mkdir(parents=True, exist_ok=True)
    return folder
