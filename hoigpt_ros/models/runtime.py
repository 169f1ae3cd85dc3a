"""Encode HOI sequences to tokens and decode tokens to sequences with a model directory.

:class:`TokenizerRuntime` runs the exported ONNX graphs with onnxruntime when they
are present (no torch needed on that path) and falls back to the torch model
otherwise (or when ``backend="torch"``). Both give the same API::

    rt = TokenizerRuntime("models/default/tokenizer")
    tokens = rt.encode(seq)          # {"hand_left": (W,), "hand_right": (W,), "object": (W,)}
    ids = rt.layout.flatten(tokens)  # <HOI> L R O ... </HOI> for the language model
    recon = rt.decode(tokens, seq.object_points, seq.object_normals, num_frames=seq.num_frames,
                      placement=placement_of(seq.features()))

Placement-canonical models (``model.placement: true``; the default checkpoint is a
world-frame model and ignores the placement) describe the motion relative to where the
object stands at the first frame: ``decode`` takes that placement ``(x0, y0, yaw0)``
(m, m, rad, world frame) — from perception on a robot, from the source sequence in a
round trip — and uses the training mean position with heading 0 when it is not given.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ..core import rotations as rot
from ..core.config import read_model_document
from ..core.errors import MODEL_ERROR, HOIError, InvalidInput
from ..core.sequence import FRAME_DIM, HAND_DIM, HOISequence
from .features import CONDITION_DIM, PLACEMENT_DIM, Normalizer, placement_of
from .refine import RefineConfig, refine_penetration
from .tokens import TokenizerConfig, TokenLayout, prepare_points

LOG = logging.getLogger(__name__)
SHAPE_FILE = "shape.onnx"
ENCODER_FILE = "encoder.onnx"
DECODER_FILE = "decoder.onnx"
ONNX_FILES = (SHAPE_FILE, ENCODER_FILE, DECODER_FILE)
BACKENDS = ("auto", "onnx", "torch")
FEATURE_INPUTS = ("feat_hand_left", "feat_hand_right", "feat_object")
PLACEMENT_INPUT = "placement"  # (1, 4) normalised placement condition
SHAPE_INPUT = "shape"  # (1, D) object condition c_o, the output of shape.onnx


def _read_model_config(directory: str) -> Tuple[TokenizerConfig, RefineConfig]:
    doc = read_model_document(directory, "hoigpt-tokenizer", "config.yaml")
    return TokenizerConfig.from_dict(doc.get("model")), RefineConfig.from_dict(doc.get("refine"))


# onnxruntime's own default (one thread per core) is slower for these small graphs on a
# 2-core CPU: 31.4 ms with 2 threads against 16.4 ms with 1 for a 300-frame round trip
# (`hoigpt bench tokenizer` times both).
DEFAULT_ONNX_THREADS = 1


class _OnnxBackend:
    def __init__(self, directory: str, threads: Optional[int]) -> None:
        import onnxruntime as ort
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads or DEFAULT_ONNX_THREADS)
        opts.inter_op_num_threads = 1
        self.name = "onnxruntime"
        try:
            self.shape_graph, self.encoder, self.decoder = (
                ort.InferenceSession(os.path.join(directory, name), opts,
                                     providers=["CPUExecutionProvider"])
                for name in ONNX_FILES)
        except Exception as exc:  # onnxruntime raises its own exception types
            raise HOIError(f"cannot load the ONNX graphs in {directory}: {exc}",
                           ENCODER_FILE, MODEL_ERROR) from exc
        self.keys = [o.name for o in self.encoder.get_outputs()]
        # a graph whose model ignores the placement has no such input
        self._takes_placement = PLACEMENT_INPUT in {i.name for i in
                                                    self.shape_graph.get_inputs()}

    def shape(self, points: np.ndarray, cond: np.ndarray) -> np.ndarray:
        inputs = dict(points=points[None])
        if self._takes_placement:
            inputs[PLACEMENT_INPUT] = cond[None]
        return self.shape_graph.run(None, inputs)[0][0]

    def encode(self, feats: Tuple[np.ndarray, ...], shape: np.ndarray
               ) -> Dict[str, np.ndarray]:
        inputs = dict(zip(FEATURE_INPUTS, (f[None] for f in feats)), shape=shape[None])
        outs = self.encoder.run(None, inputs)
        return {k: v[0].astype(np.int64) for k, v in zip(self.keys, outs)}

    def decode(self, ids: Mapping[str, np.ndarray], shape: np.ndarray
               ) -> Tuple[np.ndarray, ...]:
        inputs = {k: np.asarray(ids[k], np.int64)[None] for k in self.keys}
        inputs[SHAPE_INPUT] = shape[None]
        return tuple(o[0] for o in self.decoder.run(None, inputs))


class _TorchBackend:
    def __init__(self, directory: str, threads: Optional[int]) -> None:
        import torch
        from .checkpoint import load_model_dir
        if threads:
            torch.set_num_threads(int(threads))
        self.torch = torch
        self.model = load_model_dir(directory)[0]
        self.keys = list(self.model.token_keys)
        self.name = "torch"

    def shape(self, points: np.ndarray, cond: np.ndarray) -> np.ndarray:
        t = self.torch
        with t.no_grad():
            out = self.model.shape_feature(t.from_numpy(points)[None],
                                           t.from_numpy(cond)[None])
        return out[0].numpy()

    def encode(self, feats: Tuple[np.ndarray, ...], shape: np.ndarray
               ) -> Dict[str, np.ndarray]:
        t = self.torch
        with t.no_grad():
            latents = self.model.encode_latents(*(t.from_numpy(f)[None] for f in feats),
                                                t.from_numpy(shape)[None])
            ids = self.model.nearest_indices(latents)
        return {k: v[0].numpy().astype(np.int64) for k, v in ids.items()}

    def decode(self, ids: Mapping[str, np.ndarray], shape: np.ndarray
               ) -> Tuple[np.ndarray, ...]:
        t = self.torch
        idx = {k: t.from_numpy(np.asarray(ids[k], np.int64))[None] for k in self.keys}
        with t.no_grad():
            out = self.model.decode_codes(idx, t.from_numpy(shape)[None])
        return tuple(o[0].numpy() for o in out)


class TokenizerRuntime:
    """Tokenizer inference over a model directory (onnxruntime, torch fallback).

    ``threads``: onnxruntime intra-op threads (default :data:`DEFAULT_ONNX_THREADS`) or
    torch threads (default: torch's own).
    """

    def __init__(self, model_dir: str, backend: str = "auto",
                 threads: Optional[int] = None) -> None:
        if backend not in BACKENDS:
            raise InvalidInput(f"must be one of {BACKENDS}, got {backend!r}", "backend")
        if not os.path.isdir(model_dir):
            raise InvalidInput(f"no such model directory: {model_dir}", "model")
        self.model_dir = model_dir
        self.config, self.refine_config = _read_model_config(model_dir)
        self.normalizer = Normalizer.load(model_dir)
        self.layout = TokenLayout.for_config(self.config)
        self.last_refine_report: Optional[Dict[str, float]] = None
        missing = [f for f in ONNX_FILES if not os.path.isfile(os.path.join(model_dir, f))]
        if backend == "onnx" and missing:
            raise HOIError(f"{model_dir} has no {'/'.join(missing)}; run "
                           "`hoigpt export tokenizer`", missing[0], MODEL_ERROR)
        self._backend = self._open(backend, not missing, threads)
        self._last_shape: Optional[Tuple[Tuple[bytes, bytes], np.ndarray]] = None

    def _open(self, backend: str, have_onnx: bool, threads: Optional[int]):
        if backend == "torch" or not have_onnx:
            return _TorchBackend(self.model_dir, threads)
        try:
            return _OnnxBackend(self.model_dir, threads)
        except ImportError:
            if backend == "onnx":
                raise HOIError("onnxruntime is not installed", "backend", MODEL_ERROR)
            return _TorchBackend(self.model_dir, threads)

    @property
    def backend(self) -> str:
        """``onnxruntime`` or ``torch``."""
        return self._backend.name

    @property
    def token_keys(self) -> Tuple[str, ...]:
        """Names of the token streams."""
        return self.config.token_keys

    def object_condition(self, points: np.ndarray, cond: np.ndarray) -> np.ndarray:
        """c_o (D,) of a prepared (N, 6) float32 cloud and placement condition.

        The last one is kept: decoding after encoding with the same object (a round
        trip, or a stream of plans for one object) runs the PointNet once.
        """
        points = np.ascontiguousarray(points, dtype=np.float32)
        key = (points.tobytes(), cond.tobytes() if self.config.placement else b"")
        last = self._last_shape
        if last is None or last[0] != key:
            last = (key, self._backend.shape(points, cond))
            self._last_shape = last
        return last[1]

    def forget_object(self) -> None:
        """Drop the kept object condition (the next call computes it again)."""
        self._last_shape = None

    # ------------------------------------------------------------ encode
    def _features(self, frames: np.ndarray, placement: np.ndarray) -> Tuple[np.ndarray, ...]:
        """Raw (T, 208) -> normalised float32 streams padded to a multiple of f."""
        f = self.config.downsample
        pad = (-len(frames)) % f
        if pad:  # repeat the last frame: padding must not invent motion
            frames = np.concatenate([frames, np.repeat(frames[-1:], pad, axis=0)])
        return tuple(np.ascontiguousarray(a, dtype=np.float32)
                     for a in self.normalizer.normalize(frames.astype(np.float64), placement))

    def _condition(self, placement: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(self.normalizer.placement_condition(placement),
                                    dtype=np.float32).reshape(CONDITION_DIM)

    def check_placement(self, placement: Any) -> np.ndarray:
        """``(x0, y0, yaw0)`` as a float64 (3,) array (None: the model's default)."""
        if placement is None:
            return self.normalizer.default_placement()
        try:
            arr = np.asarray(placement, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"must be 3 numbers (x0 m, y0 m, yaw0 rad): {exc}",
                               "placement") from exc
        if arr.shape != (PLACEMENT_DIM,) or not np.all(np.isfinite(arr)):
            raise InvalidInput(f"must be 3 finite numbers (x0 m, y0 m, yaw0 rad), got "
                               f"shape {arr.shape}", "placement")
        return arr

    def encode(self, sequence: HOISequence) -> Dict[str, np.ndarray]:
        """Token ids (W,) per stream for ``sequence`` (W = ceil(T / downsample))."""
        if not isinstance(sequence, HOISequence):
            raise InvalidInput(f"expected an HOISequence, got {type(sequence).__name__}",
                               "sequence")
        sequence.validate()
        points = prepare_points(sequence.object_points, sequence.object_normals,
                                self.config.num_points)
        return self.encode_features(sequence.features(), points)

    def encode_features(self, frames: np.ndarray, points: np.ndarray) -> Dict[str, np.ndarray]:
        """Token ids for raw (T, 208) frames and a prepared (N, 6) cloud."""
        frames = np.asarray(frames, dtype=np.float64)
        if frames.ndim != 2 or frames.shape[1] != FRAME_DIM or len(frames) == 0:
            raise InvalidInput(f"must be (T, {FRAME_DIM}) with T > 0, got {frames.shape}",
                               "features")
        if not np.all(np.isfinite(frames)):
            raise InvalidInput("non-finite value", "features")
        place = placement_of(frames)
        return self._backend.encode(self._features(frames, place),
                                    self.object_condition(points, self._condition(place)))

    # ------------------------------------------------------------ decode
    def _check_tokens(self, tokens: Mapping[str, Any]) -> Dict[str, np.ndarray]:
        if not isinstance(tokens, Mapping):
            raise InvalidInput("must map stream names to id arrays", "tokens")
        out, lengths = {}, set()
        for key in self.token_keys:
            if key not in tokens:
                raise InvalidInput(f"missing token stream '{key}'", f"tokens.{key}")
            arr = np.asarray(tokens[key])
            if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
                raise InvalidInput(f"must be a non-empty 1-D integer array, got {arr.shape}",
                                   f"tokens.{key}")
            size = (self.config.object_codes if key == "object" else
                    self.config.joint_codes if key == "joint" else self.config.hand_codes)
            if arr.min() < 0 or arr.max() >= size:
                raise InvalidInput(f"ids must be in [0, {size})", f"tokens.{key}")
            out[key] = arr.astype(np.int64)
            lengths.add(arr.size)
        if len(lengths) != 1:
            raise InvalidInput("token streams differ in length", "tokens")
        return out

    def decode(self, tokens: Mapping[str, Any], object_points: np.ndarray,
               object_normals: Optional[np.ndarray] = None, num_frames: Optional[int] = None,
               fps: float = 30.0, object_id: str = "", placement: Any = None,
               hand_scale: Any = None, refine: Optional[bool] = None) -> HOISequence:
        """Token ids -> HOISequence (``num_frames`` crops the W * downsample frames).

        ``placement`` ``(x0, y0, yaw0)``: where the object stands at the first frame
        (placement-canonical models; see the module docstring). ``hand_scale`` (2,):
        the hands' size factors (left, right; default 1). ``refine``: move the decoded
        hands out of the object (:mod:`.refine`; needs ``object_normals``); None uses
        the model's ``refine.enabled``. The report of the last refinement is kept in
        :attr:`last_refine_report`.
        """
        ids = self._check_tokens(tokens)
        place = self.check_placement(placement)
        points = prepare_points(object_points, object_normals, self.config.num_points)
        left, right, obj = self._backend.decode(ids, self.object_condition(
            points, self._condition(place)))
        frames = self.normalizer.denormalize(left.astype(np.float64), right.astype(np.float64),
                                             obj.astype(np.float64), place)
        total = len(frames)
        if num_frames is not None:
            if not 0 < int(num_frames) <= total:
                raise InvalidInput(f"must be in 1..{total}, got {num_frames}", "num_frames")
            frames = frames[:int(num_frames)]
        frames = orthonormalize_rotations(frames)
        seq = HOISequence.from_features(frames, fps=fps, object_id=object_id,
                                        object_points=object_points,
                                        object_normals=object_normals)
        if hand_scale is not None:
            seq.hand_scale = _check_hand_scale(hand_scale)
        return self.refined(seq, refine)

    def refined(self, seq: HOISequence, refine: Optional[bool] = None) -> HOISequence:
        """Return ``seq``, a plain decode, with its hands moved out of the object.

        ``refine`` (:mod:`.refine`) None uses the model's ``refine.enabled``; False returns
        ``seq``. The report is kept in :attr:`last_refine_report`.
        """
        self.last_refine_report = None
        if not (self.refine_config.enabled if refine is None else refine):
            return seq
        if seq.object_normals is not None:
            seq, self.last_refine_report = refine_penetration(seq, self.refine_config)
        elif refine:
            raise InvalidInput("refining needs the object's normals", "object_normals")
        else:  # the model's default cannot apply: decode as is
            LOG.warning("no object normals: decoded without the contact refinement")
        return seq

    def reconstruct(self, sequence: HOISequence, refine: Optional[bool] = None) -> HOISequence:
        """Encode then decode ``sequence`` (same length, same object, same hand sizes)."""
        tokens = self.encode(sequence)
        out = self.decode(tokens, sequence.object_points, sequence.object_normals,
                          sequence.num_frames, sequence.fps, sequence.object_id,
                          placement_of(np.asarray(sequence.features(), np.float64)),
                          sequence.hand_scale, refine)
        out.hand_shape = sequence.hand_shape.copy()
        return out


def _check_hand_scale(value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float32).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"must be two numbers, got {value!r}", "hand_scale") from exc
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInput(f"must be two positive numbers (left, right), got {value!r}",
                           "hand_scale")
    return arr


def orthonormalize_rotations(frames: np.ndarray) -> np.ndarray:
    """Replace every 6D block of (T, 208) features by that of its Gram-Schmidt rotation.

    (:func:`~hoigpt_ros.core.rotations.orthonormalize_6d`: no matrices are built, as this
    runs on every decode.)
    """
    out = np.array(frames, dtype=np.float64)
    t = len(out)
    obj = 2 * HAND_DIM
    blocks = np.concatenate([out[:, 3:HAND_DIM].reshape(t, 16, 6),
                             out[:, HAND_DIM + 3:obj].reshape(t, 16, 6),
                             out[:, obj + 3:obj + 9].reshape(t, 1, 6)], axis=1)
    clean = rot.orthonormalize_6d(blocks)
    out[:, 3:HAND_DIM] = clean[:, :16].reshape(t, -1)
    out[:, HAND_DIM + 3:obj] = clean[:, 16:32].reshape(t, -1)
    out[:, obj + 3:obj + 9] = clean[:, 32]
    return out
