"""GRAB loader in the layout Text2HOI uses (docs/DATA.md, "ARCTIC and GRAB loaders").

A GRAB file ``sN/<obj>_<action>_*.npz`` holds ``framerate`` (120), ``lhand`` / ``rhand``
with ``params`` {``global_orient``, ``hand_pose`` (PCA), ``transl``, ``fullpose`` (45)},
``object`` with ``params`` {``global_orient``, ``transl``} and ``contact`` with
``object`` (F, V) — the GRAB body-part id touching each object vertex (0 = none).
Nested dicts are stored as 0-d object arrays, so reading needs ``allow_pickle=True``;
unpickling can run code: only load files you obtained from the dataset yourself.

As in Text2HOI the motion is downsampled to 30 fps (``[::4]`` at 120 fps) and cropped to
the first/last frame with hand-object contact.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..core import rotations as rot
from ..core.errors import InvalidInput
from ..core.sequence import HOISequence, object_feature
from .captions import canonical_caption, hands_from_contact, object_display_name
from .mano_params import mano_hand_feature

TARGET_FPS = 30.0
# GRAB contact ids: L_Hand 21 and L_Index1..L_Thumb3 26-40; R_Hand 22 and 41-55.
LEFT_HAND_IDS = np.array([21] + list(range(26, 41)))
RIGHT_HAND_IDS = np.array([22] + list(range(41, 56)))
# A hand counts for the caption when it touches on at least this fraction of frames.
MIN_CONTACT_FRACTION = 0.05


def _open(path: str) -> Dict[str, Any]:
    if not path or not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", "npz_path")
    try:
        with np.load(path, allow_pickle=True) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # zip/pickle errors on a foreign file
        raise InvalidInput(f"cannot read {path}: {exc}", "npz_path") from exc


def _unwrap(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.dtype == object and value.ndim == 0:
        return value.item()
    return value


def _get(tree: Dict[str, Any], dotted: str, path: str) -> Any:
    node: Any = tree
    for key in dotted.split("."):
        node = _unwrap(node)
        if not isinstance(node, dict) or key not in node:
            raise InvalidInput(f"{path} has no key '{dotted}'", dotted)
        node = node[key]
    return _unwrap(node)


def _array(tree: Dict[str, Any], dotted: str, path: str) -> np.ndarray:
    try:
        return np.asarray(_get(tree, dotted, path), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{path}: '{dotted}' is not numeric: {exc}", dotted) from exc


def hand_contact(object_contact: np.ndarray) -> np.ndarray:
    """(F, V) GRAB object-vertex contact ids -> (F, 2) [left, right] bool."""
    ids = np.asarray(object_contact)
    if ids.ndim != 2:
        raise InvalidInput(f"must be (F, V), got {ids.shape}", "contact.object")
    left = np.isin(ids, LEFT_HAND_IDS).any(axis=1)
    right = np.isin(ids, RIGHT_HAND_IDS).any(axis=1)
    return np.stack([left, right], axis=1)


def parse_grab_name(path: str) -> Tuple[str, str]:
    """(object, action) from ``<obj>_<action>_*.npz``."""
    parts = os.path.basename(path).split(".")[0].split("_")
    if len(parts) < 2 or not parts[0] or not parts[1]:
        raise InvalidInput(f"file name {os.path.basename(path)!r} is not "
                           "'<obj>_<action>_*.npz'", "npz_path")
    return parts[0], parts[1]


def _contact_window(contact: np.ndarray, path: str) -> slice:
    touching = np.flatnonzero(contact.any(axis=1))
    if touching.size == 0:
        raise InvalidInput(f"{path}: no frame has hand-object contact", "contact.object")
    return slice(int(touching[0]), int(touching[-1]) + 1)


def load_grab_sequence(npz_path: str, object_id: Optional[str] = None,
                       mano_model: Optional[Any] = None) -> HOISequence:
    """Load one GRAB sequence, downsampled to 30 fps and cropped to the contact span.

    ``mano_model`` is optional, as in :func:`hoigpt_ros.data.arctic.load_arctic_sequence`
    (GRAB's hand ``fullpose`` is used, so the PCA ``hand_pose`` is not needed).

    The caption is built from the file name (``mug_lift_1.npz`` -> ``"Lift the mug with
    right hand."``) with the hand wording taken from the contact labels.
    """
    tree = _open(npz_path)
    framerate = float(_array(tree, "framerate", npz_path).reshape(-1)[0])
    step = int(round(framerate / TARGET_FPS))
    if step < 1 or abs(framerate / step - TARGET_FPS) > 0.5:
        raise InvalidInput(f"{npz_path}: framerate {framerate} is not a multiple of 30",
                           "framerate")
    hands, scales, info = {}, [], {}
    for side, key in (("left", "lhand"), ("right", "rhand")):
        feat, scale, info[side] = mano_hand_feature(
            _array(tree, f"{key}.params.global_orient", npz_path)[::step],
            _array(tree, f"{key}.params.fullpose", npz_path)[::step],
            _array(tree, f"{key}.params.transl", npz_path)[::step], side,
            mano_model=mano_model, source=f"{npz_path} [{key}]")
        hands[side] = feat
        scales.append(scale)
    orient = _array(tree, "object.params.global_orient", npz_path)
    transl = _array(tree, "object.params.transl", npz_path)
    if orient.ndim != 2 or orient.shape[1] != 3 or transl.shape != orient.shape:
        raise InvalidInput(f"{npz_path}: object params must be (F, 3), got {orient.shape} "
                           f"and {transl.shape}", "object.params")
    obj = object_feature(transl, rot.axis_angle_to_matrix(orient), np.zeros(len(orient)))
    obj = obj[::step]
    contact = hand_contact(_get(tree, "contact.object", npz_path))[::step]
    n = {len(hands["left"]), len(hands["right"]), len(obj), len(contact)}
    if len(n) != 1:
        raise InvalidInput(f"{npz_path}: hand, object and contact frame counts differ",
                           "contact.object")
    window = _contact_window(contact, npz_path)
    contact = contact[window]
    obj_name, action = parse_grab_name(npz_path)
    oid = object_id or obj_name
    min_frames = max(1, int(np.ceil(MIN_CONTACT_FRACTION * len(contact))))
    wording = hands_from_contact(contact, min_frames) or hands_from_contact(contact)
    caption = canonical_caption(action, object_display_name(oid), wording)
    meta = dict(source="grab", file=os.path.basename(npz_path), action=action,
                segments=[dict(verb=action, start=0, end=len(contact), hands=wording)],
                crop=[window.start * step, window.stop * step], source_fps=framerate,
                mano_conversion=info)
    seq = HOISequence(left=hands["left"][window], right=hands["right"][window],
                      object=obj[window], fps=TARGET_FPS, object_id=oid, captions=[caption],
                      contact=contact, hand_scale=np.asarray(scales), meta=meta)
    return seq.validate()
