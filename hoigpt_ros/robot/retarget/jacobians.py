"""Position Jacobians of points on a hand's links, and per-frame Gauss-Newton sums.

One forward-kinematics pass gives each moving joint's world axis and origin; the Jacobian
column of a point on a link below joint ``n`` is ``axis_n x (p - origin_n)`` (the axis
itself for a prismatic joint), zero where the joint is not an ancestor of the link, and
mimic joints fold into their sources through the kinematics' coupling matrix. Done as one
batched cross product and one matrix product, instead of per link and joint, this is what
the keypoint solver, the world fit and the collision resolution iterate on.
:func:`frame_normal_equations` sums the residual rows those solvers collect (a varying
number per frame) into each frame's normal equations.
"""

from __future__ import annotations

import weakref
from typing import Any, Dict, Sequence, Tuple

import numpy as np

from ..hands import RobotHand


# Per kinematics object (a hand loaded once is reused by every call): link tuple ->
# (ancestry (K, n_all), local joint axes (n_all, 3), prismatic mask (n_all,)).
_TABLES: "weakref.WeakKeyDictionary[Any, Dict[Tuple[str, ...], Tuple[np.ndarray, ...]]]" = \
    weakref.WeakKeyDictionary()


def _table(hand: RobotHand, links: Sequence[str]) -> Tuple[np.ndarray, ...]:
    """Ancestry of ``links``, the joints' local axes and prismatic mask, cached per hand."""
    kin = hand.kinematics
    tables = _TABLES.setdefault(kin, {})
    key = tuple(links)
    if key not in tables:
        index = {n: i for i, n in enumerate(kin.all_joint_names)}
        ancestry = np.zeros((len(key), len(index)))
        for k, link in enumerate(key):
            ancestry[k, [index[j] for j in kin.ancestors(link)]] = 1.0
        joints = [kin.model.joint(n) for n in kin.all_joint_names]
        axes = np.stack([j.axis for j in joints]) if joints else np.zeros((0, 3))
        prismatic = np.array([j.kind == "prismatic" for j in joints], dtype=bool)
        tables[key] = (ancestry, axes, prismatic)
    return tables[key]


def link_ancestry(hand: RobotHand, links: Sequence[str]) -> np.ndarray:
    """(K, n_all) 1 where a moving joint moves ``links[k]`` (cached per hand and links)."""
    return _table(hand, links)[0]


def joint_axes(hand: RobotHand, q: np.ndarray) -> Tuple[Dict[str, np.ndarray], ...]:
    """FK frames, and every moving joint's world axis and origin (T, n_all, 3) at ``q``."""
    kin = hand.kinematics
    frames = kin.forward(q)
    names = kin.all_joint_names
    count = np.atleast_2d(q).shape[0]
    local = _table(hand, ())[1]
    axes, origins = np.empty((count, len(names), 3)), np.empty((count, len(names), 3))
    for n, name in enumerate(names):
        frame = frames["@" + name]
        axes[:, n] = frame[:, :3, :3] @ local[n]
        origins[:, n] = frame[:, :3, 3]
    return frames, axes, origins


def jacobian_columns(hand: RobotHand, axes: np.ndarray, origins: np.ndarray,
                     points: np.ndarray, ancestry: np.ndarray) -> np.ndarray:
    """Jacobians (..., 3, J) of points (..., 3) w.r.t. the actuated joints.

    ``axes``/``origins`` (..., n_all, 3) are the joint axes and origins of each point's
    frame (:func:`joint_axes`), ``ancestry`` (..., n_all) 1 where a joint moves the point.
    """
    kin = hand.kinematics
    prismatic = _table(hand, ())[2]
    lever = points[..., None, :] - origins  # (..., n_all, 3)
    a, r = [axes[..., i] for i in range(3)], [lever[..., i] for i in range(3)]
    # axis x lever written out, components first: np.cross is ~1.6x slower here
    cols = np.stack([a[1] * r[2] - a[2] * r[1], a[2] * r[0] - a[0] * r[2],
                     a[0] * r[1] - a[1] * r[0]], axis=-2)  # (..., 3, n_all)
    if prismatic.any():
        cols[..., prismatic] = np.swapaxes(axes[..., prismatic, :], -1, -2)
    return (cols * ancestry[..., None, :]) @ kin.coupling


def jacobian_rows(hand: RobotHand, axes: np.ndarray, origins: np.ndarray,
                  points: np.ndarray, ancestry: np.ndarray, direction: np.ndarray
                  ) -> np.ndarray:
    """Rows (K, J) ``direction_k . J_k`` of the Jacobians of points (K, 3).

    The same as projecting :func:`jacobian_columns` onto ``direction`` (K, 3), without
    building the (K, 3, n_all) columns: ``d . (axis x lever)`` per joint, the axis' own
    ``d . axis`` for a prismatic one.
    """
    kin = hand.kinematics
    prismatic = _table(hand, ())[2]
    lever = points[:, None, :] - origins  # (K, n_all, 3)
    a, r = [axes[..., i] for i in range(3)], [lever[..., i] for i in range(3)]
    d = [direction[:, i:i + 1] for i in range(3)]
    rows = (d[0] * (a[1] * r[2] - a[2] * r[1]) + d[1] * (a[2] * r[0] - a[0] * r[2])
            + d[2] * (a[0] * r[1] - a[1] * r[0]))  # (K, n_all)
    if prismatic.any():
        rows[:, prismatic] = np.einsum("knj,kj->kn", axes[:, prismatic], direction)
    return (rows * ancestry) @ kin.coupling


def link_jacobians(hand: RobotHand, q: np.ndarray, links: Sequence[str]
                   ) -> Tuple[np.ndarray, np.ndarray]:
    """Positions (T, K, 3) of ``links``' origins and their Jacobians (T, K, 3, J) at ``q``.

    Columns are ``axis x (p - origin)`` of every moving ancestor joint (the axis for a
    prismatic one), mimic joints folded into their sources.
    """
    frames, axes, origins = joint_axes(hand, q)
    pos = np.stack([frames[name][:, :3, 3] for name in links], axis=1)
    ancestry = link_ancestry(hand, links)
    jac = jacobian_columns(hand, axes[:, None], origins[:, None], pos,
                           np.broadcast_to(ancestry, pos.shape[:2] + ancestry.shape[-1:]))
    return pos, jac


def frame_normal_equations(frames: np.ndarray, rows: np.ndarray, res: np.ndarray,
                           count: int) -> Tuple[np.ndarray, np.ndarray]:
    """Per frame ``sum row row^T`` (count, J, J) and ``sum row res`` (count, J).

    ``frames`` (K,) is each row's frame, sorted (rows of one frame are contiguous);
    ``rows`` (K, J) residual Jacobian rows, ``res`` (K,) residuals. One small matrix
    product per frame that has rows: far cheaper than materialising K outer products when
    thousands of pairs are violated.
    """
    joints = rows.shape[1]
    hess, grad = np.zeros((count, joints, joints)), np.zeros((count, joints))
    if frames.size == 0:
        return hess, grad
    hit, starts = np.unique(frames, return_index=True)
    for frame, start, end in zip(hit, starts, np.r_[starts[1:], frames.size]):
        block = rows[start:end]
        hess[frame] = block.T @ block
        grad[frame] = block.T @ res[start:end]
    return hess, grad
