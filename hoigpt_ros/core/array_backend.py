"""The one numpy/torch dispatch layer of the package.

Core geometry works on numpy arrays and torch tensors alike. torch is *not* imported
here: a tensor can only exist once some caller has imported torch, so
:func:`is_tensor` asks ``sys.modules`` and numpy-only processes (the simulated hand,
the onnxruntime inference path) never pay torch's multi-second import.
:data:`torch` is a stand-in that imports the real module on first attribute access,
for code paths that build tensors from tensors they were given.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

Array = Any  # numpy.ndarray or torch.Tensor


def is_tensor(x: Any) -> bool:
    """Return whether ``x`` is a torch tensor, without importing torch."""
    module = sys.modules.get("torch")
    return module is not None and isinstance(x, module.Tensor)


def torch_available() -> bool:
    """Return whether torch can be imported (imports it)."""
    try:
        importlib.import_module("torch")
    except ImportError:  # pragma: no cover - torch is a project dependency
        return False
    return True


class _LazyTorch:
    """Attribute access on the real ``torch`` module, imported on first use."""

    def __getattr__(self, name: str) -> Any:
        return getattr(importlib.import_module("torch"), name)

    def __repr__(self) -> str:
        return "<torch, imported on first use>"


torch = _LazyTorch()
