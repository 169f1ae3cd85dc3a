"""ARCTIC loader in the layout Text2HOI uses (docs/DATA.md, "ARCTIC and GRAB loaders").

Files of one sequence:

* ``<obj>_<action>_NN.mano.npy`` — a *pickled* dict ``{left, right}``, each with ``rot``
  (F, 3 axis-angle), ``pose`` (F, 45 axis-angle, 15 joints MANO order), ``trans``
  (F, 3, metres) and ``shape`` (F, 10). Reading it needs ``allow_pickle=True``, and
  unpickling can run code: only load files you obtained from the dataset yourself.
* ``<obj>_<action>_NN.object.npy`` — (F, 7) ``[articulation rad, rot axis-angle (3),
  trans (3) millimetres]``; converted to metres here.
* ``description.txt`` (optional) — lines ``start-end action, hand_type`` with 1-indexed,
  inclusive frame numbers; they become captions and ``meta['segments']``.

ARCTIC is 30 fps. Its world frame is kept as is (it is not re-aligned to our table).
"""

from __future__ import annotations

import os
import re
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import HOISequence, object_feature
from .captions import hand_phrase, object_display_name, verb_forms
from .mano_params import mano_hand_feature

ARCTIC_FPS = 30.0
_MM = 1e-3
_LINE = re.compile(r"^\s*(\d+)\s*-\s*(\d+)\s+(.+?)\s*,\s*([A-Za-z ]+?)\s*\.?\s*$")


def _require_file(path: str, field: str) -> None:
    if not path or not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", field)


def _load_mano_dict(path: str) -> Dict[str, Any]:
    _require_file(path, "mano_npy")
    try:
        data = np.load(path, allow_pickle=True)
    except Exception as exc:  # pickle/format errors from a foreign file
        raise InvalidInput(f"cannot read {path}: {exc}", "mano_npy") from exc
    if isinstance(data, np.ndarray) and data.dtype == object and data.ndim == 0:
        data = data.item()
    if not isinstance(data, dict):
        raise InvalidInput(f"{path} does not hold a dict {{left, right}}", "mano_npy")
    return data


def _hand_params(data: Dict[str, Any], side: str, path: str) -> Dict[str, np.ndarray]:
    if side not in data:
        raise InvalidInput(f"{path} has no key '{side}'", side)
    params = data[side]
    out = {}
    for key in ("rot", "pose", "trans", "shape"):
        if not isinstance(params, dict) or key not in params:
            raise InvalidInput(f"{path} has no key '{side}.{key}'", f"{side}.{key}")
        out[key] = np.asarray(params[key], dtype=np.float64)
    return out


def _load_object(path: str) -> np.ndarray:
    _require_file(path, "object_npy")
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "object_npy") from exc
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 7:
        raise InvalidInput(f"{path} must be (F, 7), got {arr.shape}", "object_npy")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{path} has non-finite values", "object_npy")
    return arr


def arctic_object_feature(obj7: np.ndarray) -> np.ndarray:
    """(F, 7) ARCTIC object rows (mm) -> (F, 10) object features (metres)."""
    rotmat = rot.axis_angle_to_matrix(obj7[:, 1:4])
    return object_feature(obj7[:, 4:7] * _MM, rotmat, obj7[:, 0])


def _hand_word(text: str, path: str, lineno: int) -> str:
    low = text.lower()
    if "both" in low or "two" in low:
        return "both"
    if "left" in low:
        return "left"
    if "right" in low:
        return "right"
    raise InvalidInput(f"{path}:{lineno}: unknown hand type {text!r}", "hand_type")


def parse_description(path: str, num_frames: int) -> List[Dict[str, Any]]:
    """Segments ``{verb, start, end, hands}`` (0-indexed, end exclusive) of a description."""
    _require_file(path, "description_txt")
    segments = []
    with open(path, encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            match = _LINE.match(line)
            if not match:
                raise InvalidInput(f"{path}:{lineno}: expected 'start-end action, hand_type',"
                                   f" got {line.strip()!r}", "description_txt")
            start, end = int(match.group(1)), int(match.group(2))
            if start < 1 or end < start or end > num_frames:
                raise InvalidInput(f"{path}:{lineno}: frames {start}-{end} outside 1-"
                                   f"{num_frames}", "description_txt")
            segments.append(dict(verb=match.group(3).strip(), start=start - 1, end=end,
                                 hands=_hand_word(match.group(4), path, lineno)))
    return segments


def segment_caption(action: str, object_name: str, hands: str) -> str:
    """Canonical caption of one segment; keeps an action that already names the object."""
    if object_name.lower() in action.lower():
        text = f"{action.strip()} with {hand_phrase(hands)}."
        return text[0].upper() + text[1:]
    return f"{verb_forms(action)[0].capitalize()} the {object_name} with {hand_phrase(hands)}."


def _captions(segments: List[Dict[str, Any]], object_name: str) -> List[str]:
    per_segment = [segment_caption(s["verb"], object_name, s["hands"]) for s in segments]
    if len(per_segment) <= 1:
        return per_segment
    clauses = [per_segment[0].rstrip(".")]
    clauses += [c[0].lower() + c[1:].rstrip(".") for c in per_segment[1:]]
    chained = ", then ".join(clauses) + "."
    unique = list(dict.fromkeys(per_segment))
    return [chained] + unique


def _contact_from_segments(segments: List[Dict[str, Any]], n: int) -> np.ndarray:
    contact = np.zeros((n, 2), dtype=bool)
    for seg in segments:
        cols: Tuple[int, ...] = {"left": (0,), "right": (1,), "both": (0, 1)}[seg["hands"]]
        for c in cols:
            contact[seg["start"]:seg["end"], c] = True
    return contact


def _object_id_from_path(path: str) -> str:
    stem = os.path.basename(path).split(".")[0]
    return stem.split("_")[0] if stem else "object"


def load_arctic_sequence(mano_npy: str, object_npy: str, description_txt: Optional[str] = None,
                         object_id: Optional[str] = None,
                         mano_model: Optional[Any] = None) -> HOISequence:
    """Load one ARCTIC sequence as an :class:`HOISequence` at 30 fps.

    ``object_id`` defaults to the file-name prefix (``box_grab_01.mano.npy`` -> ``box``).
    ``mano_model`` (optional: ``{'left': ManoModel, 'right': ManoModel}`` from
    :func:`hoigpt_ros.core.mano.load_mano_model`) gives the exact wrist joint and hand
    scale by fitting; otherwise the template J0 is used (:mod:`.mano_params`).
    Without contact labels in ARCTIC, ``contact`` is taken from the description's
    segments (``meta['contact_source']`` says so); with no description it is all False.
    """
    mano = _load_mano_dict(mano_npy)
    obj7 = _load_object(object_npy)
    hands, shapes, scales, info = {}, [], [], {}
    for side in ("left", "right"):
        p = _hand_params(mano, side, mano_npy)
        hands[side], scale, info[side] = mano_hand_feature(
            p["rot"], p["pose"], p["trans"], side, shape=p["shape"], mano_model=mano_model,
            source=f"{mano_npy} [{side}]")
        shapes.append(p["shape"].reshape(-1, 10).mean(axis=0))
        scales.append(scale)
    n = obj7.shape[0]
    for side, feat in hands.items():
        if feat.shape[0] != n:
            raise InvalidInput(f"{mano_npy} has {feat.shape[0]} {side} frames but "
                               f"{object_npy} has {n}", "object_npy")
    oid = object_id or _object_id_from_path(mano_npy)
    name = object_display_name(oid)
    meta: Dict[str, Any] = dict(source="arctic", mano_file=os.path.basename(mano_npy),
                                mano_conversion=info)
    captions: List[str] = []
    contact = np.zeros((n, 2), dtype=bool)
    if description_txt is not None:
        segments = parse_description(description_txt, n)
        meta["segments"] = segments
        meta["contact_source"] = "description"
        captions = _captions(segments, name)
        contact = _contact_from_segments(segments, n)
    seq = HOISequence(left=hands["left"], right=hands["right"],
                      object=arctic_object_feature(obj7), fps=ARCTIC_FPS, object_id=oid,
                      captions=captions, contact=contact, hand_shape=np.stack(shapes),
                      hand_scale=np.asarray(scales),
                      meta=meta)
    return seq.validate()
