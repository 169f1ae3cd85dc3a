"""Optional real MANO: load a user's ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` and skin it.

The MANO model files are licensed and never shipped; a user points at their own copy.
The official pickles were written with Python 2 and hold ``chumpy`` objects and a
``scipy.sparse`` joint regressor. :func:`load_mano_model` reads them with a restricted
unpickler: only numpy / scipy.sparse reconstruction globals are allowed, every
``chumpy`` class becomes a tiny numpy-backed stand-in, and anything else is refused, so
a crafted file cannot run code. chumpy and smplx are not needed.

:meth:`ManoModel.forward` is linear blend skinning written here (numpy or torch,
batched, differentiable in torch). Outputs are in MANO's own canonical frame, not the
hand frame of :mod:`hoigpt_ros.core.hand`; to bring a MANO pose into the 99-d feature
layout, fit the procedural hand to :meth:`ManoModel.keypoints`
(:func:`hoigpt_ros.core.hand.fit_hand_to_keypoints`).
"""

from __future__ import annotations

import io
import os
import pickle
from typing import Any, Dict, NamedTuple, Optional

import numpy as np

from .array_backend import torch
from .errors import InvalidInput
from . import rotations as rot
from .hand import _const, _float, _is_torch


Array = Any

NUM_VERTICES = 778
NUM_JOINTS = 16
NUM_BETAS = 10
REQUIRED_KEYS = ("v_template", "J_regressor", "weights", "kintree_table", "shapedirs",
                 "posedirs", "f")
# Fingertip vertices of the official 778-vertex mesh, MANO finger order
# (index, middle, pinky, ring, thumb), as commonly used to extend 16 joints to 21.
TIP_VERTEX_IDS = np.array([317, 444, 673, 556, 745])

_NUMPY_GLOBALS = {
    ("numpy", "ndarray"), ("numpy", "dtype"), ("numpy", "float64"), ("numpy", "float32"),
    ("numpy", "int64"), ("numpy", "int32"), ("numpy", "uint32"), ("numpy", "bool_"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
    ("_codecs", "encode"),  # how protocol-2 pickles written by Python 3 store bytes
}
_SPARSE_CLASSES = {"csc_matrix", "csr_matrix", "coo_matrix", "csc_array", "csr_array",
                   "coo_array"}
_SPARSE_MODULES = {"scipy.sparse", "scipy.sparse.csc", "scipy.sparse.csr",
                   "scipy.sparse.coo", "scipy.sparse._csc", "scipy.sparse._csr",
                   "scipy.sparse._coo", "scipy.sparse._arrays"}


class ChumpyStandIn:
    """Holds the pickled state of a chumpy object; :meth:`to_array` gives its value."""

    def __new__(cls, *args: Any, **kwargs: Any) -> "ChumpyStandIn":
        obj = super().__new__(cls)
        obj.state = {}
        return obj

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, tuple):  # (dict, slots) form
            state = state[0] or {}
        self.state = dict(state) if isinstance(state, dict) else {"x": state}

    def to_array(self, key: str) -> np.ndarray:
        """Return the numpy value (a plain ``Ch`` stores it under ``x``)."""
        value = self.state.get("x")
        if isinstance(value, ChumpyStandIn):
            return value.to_array(key)
        if value is None:
            raise InvalidInput("is a derived chumpy expression, not a stored array; "
                               "re-save the model with plain arrays", key)
        return np.asarray(value)


def _reconstructor(cls: type, base: type, state: Any) -> Any:
    """``copyreg._reconstructor`` restricted to the allowed classes."""
    if base is not object and base not in (np.ndarray,):
        raise pickle.UnpicklingError(f"refusing base class {base!r}")
    if base is object:
        return object.__new__(cls)
    return base.__new__(cls, state)


class _RestrictedUnpickler(pickle.Unpickler):
    """Resolve only numpy / scipy.sparse / chumpy globals; refuse everything else."""

    def find_class(self, module: str, name: str) -> Any:
        if module == "chumpy" or module.startswith("chumpy."):
            return ChumpyStandIn
        if (module, name) in _NUMPY_GLOBALS:
            return super().find_class(module, name)
        if module in _SPARSE_MODULES and name in _SPARSE_CLASSES:
            import scipy.sparse as sparse
            return getattr(sparse, name)
        if module in ("copy_reg", "copyreg") and name == "_reconstructor":
            return _reconstructor
        if module in ("__builtin__", "builtins") and name == "object":
            return object
        raise pickle.UnpicklingError(f"global '{module}.{name}' is not allowed")


def _to_dense(value: Any, key: str) -> np.ndarray:
    if isinstance(value, ChumpyStandIn):
        value = value.to_array(key)
    if hasattr(value, "toarray"):  # scipy sparse
        value = value.toarray()
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"cannot convert to an array: {exc}", key) from exc


def read_mano_pickle(path: str) -> Dict[str, Any]:
    """Read the raw dictionary of a MANO pickle with the restricted unpickler."""
    if not path or not os.path.isfile(path):
        raise InvalidInput(f"no such MANO model file: {path}", "path")
    with open(path, "rb") as handle:
        payload = handle.read()
    try:
        data = _RestrictedUnpickler(io.BytesIO(payload), encoding="latin1").load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError,
            ValueError, IndexError) as exc:
        raise InvalidInput(f"cannot read {path} as a MANO pickle: {exc}", "path") from exc
    if not isinstance(data, dict):
        raise InvalidInput(f"{path} does not hold a dictionary", "path")
    return data


def _checked(arrays: Dict[str, np.ndarray], path: str) -> None:
    v = arrays["v_template"]
    if v.ndim != 2 or v.shape[1] != 3:
        raise InvalidInput(f"{path}: must be (V, 3), got {v.shape}", "v_template")
    n = v.shape[0]
    expected = {"J_regressor": (NUM_JOINTS, n), "weights": (n, NUM_JOINTS),
                "kintree_table": (2, NUM_JOINTS), "posedirs": (n, 3, 9 * (NUM_JOINTS - 1))}
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise InvalidInput(f"{path}: must be {shape}, got {arrays[key].shape}", key)
    s = arrays["shapedirs"]
    if s.ndim != 3 or s.shape[:2] != (n, 3):
        raise InvalidInput(f"{path}: must be ({n}, 3, B), got {s.shape}", "shapedirs")
    f = arrays["f"]
    if f.ndim != 2 or f.shape[1] != 3 or f.size and (f.min() < 0 or f.max() >= n):
        raise InvalidInput(f"{path}: must be (F, 3) indices below {n}", "f")
    for key, value in arrays.items():
        if not np.all(np.isfinite(value)):
            raise InvalidInput(f"{path}: contains non-finite values", key)


class ManoOutput(NamedTuple):
    """Skinned MANO vertices (..., 778, 3) and joints (..., 16, 3), metres."""

    vertices: Array
    joints: Array


class ManoModel:
    """A MANO hand (one side) skinned with linear blend skinning.

    ``flat_hand_mean=False`` (smplx's default) adds ``hands_mean`` to ``hand_pose``, so
    a zero ``hand_pose`` is MANO's relaxed mean pose; ``True`` makes zero the flat hand.
    """

    def __init__(self, arrays: Dict[str, np.ndarray], side: str = "right",
                 flat_hand_mean: bool = False) -> None:
        self.side = side
        self.v_template = arrays["v_template"]
        self.J_regressor = arrays["J_regressor"]
        self.weights = arrays["weights"]
        self.shapedirs = arrays["shapedirs"]
        self.posedirs = arrays["posedirs"]
        self.faces = arrays["f"].astype(np.int64)
        parents = arrays["kintree_table"][0].astype(np.int64)
        parents[0] = -1
        if np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, NUM_JOINTS)):
            raise InvalidInput("parents must precede their children", "kintree_table")
        self.parents = parents
        self.hands_components = arrays.get("hands_components")
        mean = arrays.get("hands_mean")
        self.hands_mean = (np.zeros(45) if flat_hand_mean or mean is None
                           else mean.reshape(45))

    @property
    def num_betas(self) -> int:
        """Number of shape coefficients the model holds."""
        return int(self.shapedirs.shape[-1])

    def pca_to_hand_pose(self, coefficients: Array) -> Array:
        """Map (..., K) PCA coefficients to (..., 45) axis-angle finger pose."""
        if self.hands_components is None:
            raise InvalidInput("the model has no hands_components", "hands_components")
        coefficients = _float(coefficients)
        k = coefficients.shape[-1]
        return coefficients @ _const(self.hands_components[:k], coefficients)

    def forward(self, betas: Array, global_orient: Array, hand_pose: Array,
                transl: Optional[Array] = None) -> ManoOutput:
        """Skin the hand.

        ``betas`` (..., <=B) shape, ``global_orient`` (..., 3) and ``hand_pose``
        (..., 45) axis-angle, ``transl`` (..., 3) metres; leading axes broadcast.
        """
        inputs = [_float(x) for x in (betas, global_orient, hand_pose)]
        tensors = [x for x in inputs if _is_torch(x)]  # compute in the widest torch dtype
        like = max(tensors, key=lambda x: x.element_size()) if tensors else inputs[1]
        betas, global_orient, hand_pose = (_match(x, like) for x in inputs)
        _check_last(betas, None, "betas", self.num_betas)
        _check_last(global_orient, 3, "global_orient")
        _check_last(hand_pose, 45, "hand_pose")
        pose = hand_pose + _const(self.hands_mean, like)
        lead = tuple(np.broadcast_shapes(tuple(global_orient.shape[:-1]),
                                         tuple(pose.shape[:-1]), tuple(betas.shape[:-1])))
        aa = _concat([_broadcast(global_orient, lead + (3,)),
                      _broadcast(pose, lead + (45,))]).reshape(lead + (NUM_JOINTS, 3))
        rotmats = rot.axis_angle_to_matrix(aa)
        v_shaped = self._shaped(_broadcast(betas, lead + (betas.shape[-1],)))
        joints_rest = _const(self.J_regressor, like) @ v_shaped
        eye = _const(np.eye(3), like)
        pose_feature = (rotmats[..., 1:, :, :] - eye).reshape(lead + (9 * (NUM_JOINTS - 1),))
        posedirs = _const(self.posedirs, like)
        v_posed = v_shaped + _einsum("vck,...k->...vc", posedirs, pose_feature)
        vertices, joints = self._skin(rotmats, joints_rest, v_posed)
        if transl is not None:
            transl = _match(_float(transl), like)
            _check_last(transl, 3, "transl")
            vertices = vertices + transl[..., None, :]
            joints = joints + transl[..., None, :]
        return ManoOutput(vertices, joints)

    __call__ = forward

    def keypoints(self, output: ManoOutput) -> Array:
        """21 keypoints in MANO order: the 16 joints then 5 fingertip vertices."""
        if output.vertices.shape[-2] != NUM_VERTICES:
            raise InvalidInput("fingertip vertices need the official 778-vertex mesh",
                               "v_template")
        return _concat([output.joints, output.vertices[..., TIP_VERTEX_IDS, :]], axis=-2)

    def _shaped(self, betas: Array) -> Array:
        dirs = _const(self.shapedirs[..., :betas.shape[-1]], betas)
        return _const(self.v_template, betas) + _einsum("vcb,...b->...vc", dirs, betas)

    def _skin(self, rotmats: Array, joints_rest: Array, v_posed: Array):
        """Linear blend skinning of ``v_posed`` by the posed joint chain."""
        glob_rot = [rotmats[..., 0, :, :]]
        glob_pos = [joints_rest[..., 0, :]]
        for j in range(1, NUM_JOINTS):
            p = int(self.parents[j])
            offset = joints_rest[..., j, :] - joints_rest[..., p, :]
            glob_pos.append(glob_pos[p] + (glob_rot[p] @ offset[..., None])[..., 0])
            glob_rot.append(glob_rot[p] @ rotmats[..., j, :, :])
        g_rot = _stack(glob_rot, -3)
        joints = _stack(glob_pos, -2)
        # the skinning transform maps a rest vertex: x -> G_R (x - J_rest) + J_posed
        g_trans = joints - (g_rot @ joints_rest[..., None])[..., 0]
        weights = _const(self.weights, v_posed)
        blend_rot = _einsum("vj,...jab->...vab", weights, g_rot)
        blend_trans = _einsum("vj,...ja->...va", weights, g_trans)
        vertices = (blend_rot @ v_posed[..., None])[..., 0] + blend_trans
        return vertices, joints


def _match(x: Array, like: Array) -> Array:
    """``x`` as the array kind of ``like`` (torch inputs keep their graph)."""
    if not _is_torch(like):
        return x
    if _is_torch(x):
        return x.to(dtype=like.dtype, device=like.device)
    return _const(x, like)


def _check_last(x: Array, size: Optional[int], field: str, at_most: int = 0) -> None:
    if x.ndim == 0:
        raise InvalidInput("must be an array", field)
    n = x.shape[-1]
    if (size is not None and n != size) or (size is None and not 0 < n <= at_most):
        want = size if size is not None else f"1..{at_most}"
        raise InvalidInput(f"last axis must be {want}, got {tuple(x.shape)}", field)
    if not bool((x == x).all()):  # NaN check that works for numpy and torch
        raise InvalidInput("contains NaN", field)


def _broadcast(x: Array, shape: tuple) -> Array:
    return x.expand(*shape) if _is_torch(x) else np.broadcast_to(x, shape)


def _concat(parts: list, axis: int = -1) -> Array:
    if _is_torch(parts[0]):
        return torch.cat(parts, dim=axis)
    return np.concatenate(parts, axis=axis)


def _stack(parts: list, axis: int) -> Array:
    if _is_torch(parts[0]):
        return torch.stack(parts, dim=axis)
    return np.stack(parts, axis=axis)


def _einsum(spec: str, *operands: Array) -> Array:
    if _is_torch(operands[0]):
        return torch.einsum(spec, *operands)
    return np.einsum(spec, *operands, optimize=True)


def load_mano_model(path: str, side: Optional[str] = None,
                    flat_hand_mean: bool = False) -> ManoModel:
    """Load a MANO pickle (``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl``) into a :class:`ManoModel`.

    ``side`` defaults to 'left' when the file name contains "left", else 'right'.
    Raises :class:`InvalidInput` naming the missing file or key.
    """
    data = read_mano_pickle(path)
    for key in REQUIRED_KEYS:
        if key not in data:
            raise InvalidInput(f"{path} has no key '{key}'", key)
    arrays = {key: _to_dense(data[key], key) for key in REQUIRED_KEYS}
    for key in ("hands_components", "hands_mean"):
        if key in data:
            arrays[key] = _to_dense(data[key], key)
    _checked(arrays, path)
    if side is None:
        side = "left" if "left" in os.path.basename(path).lower() else "right"
    if side not in ("left", "right"):
        raise InvalidInput(f"must be 'left' or 'right', got {side!r}", "side")
    return ManoModel(arrays, side, flat_hand_mean)
