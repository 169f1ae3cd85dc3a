"""Benchmark: the MuJoCo gate on retargeted procedural-corpus plans, good and planted-bad.

Good plans: N corpus sequences (generated with a fixed seed, or ``--corpus DIR``), each
retargeted to the robot hand (object-aware world fit) for the hands its contact labels say
touch the object (both when both do; right when none does), then gated. Target: >= 90 %
pass. Planted bad plans are built from the same retargeted plans and must all fail, each
for its named reason (target 100 %):

* ``through_object``: the robot base is driven 4 cm into the object while in contact
  -> an ``object_penetration_*`` check;
* ``released_mid_air``: once the object is up, the hand opens and backs away while the
  object stays where it is -> ``unsupported_object``;
* ``joint_limits``: one joint is driven 0.3 rad past its upper limit -> ``joint_limit_violation``;
* ``beside_object``: the robot base is moved 24 cm sideways, away from the object (a world
  fit gone wrong: the hand upright beside the object) -> a fidelity check.

    hoigpt bench gate-corpus [--num 40] [--seed 7] [--hand allegro] [--corpus DIR]
"""

from __future__ import annotations

import collections
import copy
import tempfile
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.geometry import signed_distance_world
from ..core.sequence import HOISequence
from . import verification as ver
from .hands import load_hand
from .retarget import RetargetResult, _sequence_fk, retarget_sequence, sequence_object

PASS_TARGET, DETECT_TARGET = 0.9, 1.0
# A human keypoint (on the bone axis) this far inside the object or below the table puts
# the skin about the gate's 15 mm (object) / 10 mm (table) deep: the ground truth itself
# is not physical there, whatever the retargeter does.
GT_OBJECT_DEPTH_M, GT_TABLE_DEPTH_M = 0.007, 0.002
Plan = Dict[str, RetargetResult]
PENETRATION = ("object_penetration_max", "object_penetration_mean",
               "penetration_frame_fraction")
EXPECTED = {"through_object": PENETRATION, "released_mid_air": ("unsupported_object",),
            "joint_limits": ("joint_limit_violation",),
            "beside_object": tuple(ver.FIDELITY_CHECKS)}


# --------------------------------------------------------------------------- corpus
def corpus_sequences(corpus: Optional[str], num: int, seed: int) -> List[HOISequence]:
    """Return the first ``num`` sequences of ``corpus`` (all splits), or of a fresh one."""
    from ..data.corpus_io import CorpusReader
    if corpus is None:
        from ..data.procedural import synthesize_corpus
        corpus = tempfile.mkdtemp(prefix="gate_corpus_")
        synthesize_corpus(corpus, num, seed=seed, progress=False)
    reader = CorpusReader(corpus)
    return [reader.get(i) for i in sorted(reader.ids())[:num]]


def touching_sides(seq: HOISequence) -> str:
    """'both', 'left' or 'right': the hands whose contact labels are ever set."""
    used = np.asarray(seq.contact, dtype=bool).any(axis=0)
    if used.all():
        return "both"
    return "left" if used[0] else "right"


def ground_truth_penetration(seq: HOISequence) -> Dict[str, float]:
    """Deepest human keypoint (either hand) inside the object and below the table (m, >= 0).

    Measures the corpus sequence itself, not the plan: a refusal on a sequence whose human
    hand already passes through the object or the table is a ground-truth defect.
    """
    obj = sequence_object(seq)
    inside = below = 0.0
    for side in ("left", "right"):
        keypoints = np.asarray(_sequence_fk(seq, side).keypoints)
        below = max(below, float(-keypoints[..., 2].min()))
        if obj is not None:
            sd = signed_distance_world(obj, keypoints, np.asarray(seq.object, dtype=float))[0]
            inside = max(inside, float(-np.asarray(sd).min()))
    return {"object": max(inside, 0.0), "table": max(below, 0.0)}


def ground_truth_defect(depths: Dict[str, float], failed: Sequence[str]) -> bool:
    """Say whether the human ground truth itself fails like the plan (object or table)."""
    through_object = depths["object"] > GT_OBJECT_DEPTH_M and bool(set(failed) & set(PENETRATION))
    through_table = depths["table"] > GT_TABLE_DEPTH_M and "table_penetration_max" in failed
    return through_object or through_table


# --------------------------------------------------------------------------- planted
def _with(result: RetargetResult, positions: Optional[np.ndarray] = None,
          wrist: Optional[np.ndarray] = None) -> RetargetResult:
    out = copy.deepcopy(result)
    if positions is not None:
        out.positions = positions
        out.velocities = np.gradient(positions, out.time_from_start, axis=0)
    if wrist is not None:
        out.wrist_poses = wrist
    return out


def _ramp(count: int, start: int, frames: int) -> np.ndarray:
    """0 before ``start``, rising smoothly to 1 over ``frames``."""
    s = np.clip((np.arange(count) - start) / max(frames, 1), 0.0, 1.0)
    return s * s * (3 - 2 * s)


def _labels(seq: HOISequence, side: str, count: int) -> np.ndarray:
    contact = np.asarray(seq.contact, dtype=bool)[:, 0 if side == "left" else 1]
    idx = np.clip(np.round(np.linspace(0, len(contact) - 1, count)).astype(int), 0, None)
    return contact[idx]


def through_object(plan: Plan, seq: HOISequence) -> Optional[Tuple[Plan, HOISequence]]:
    """Drive each touching hand's base 4 cm into the object while in contact.

    The direction is the inward normal at the object surface point nearest the robot
    fingertip closest to the object (the object's signed distance), so the touching
    fingers are driven about 4 cm deep whichever way the hand holds the object.
    """
    obj = sequence_object(seq)
    out = {}
    for side, res in plan.items():
        labels = _labels(seq, side, res.num_frames)
        if not labels.any():
            out[side] = res
            continue
        idx = np.clip(np.round(res.time_from_start * seq.fps).astype(int), 0,
                      seq.num_frames - 1)
        # The robot fingertip nearest the object is where the hand touches it; the base is
        # driven along the inward normal at the surface point nearest that tip (for a hand
        # wrapped round an object the palm can be far from it, the touching tips are not).
        hand = load_hand(res.hand, side)
        base = Rotation.from_quat(res.wrist_poses[:, 3:])
        tips = np.stack([base[i].apply(p) for i, p in
                         enumerate(hand.fingertip_positions(res.positions))])
        tips += res.wrist_poses[:, None, :3]
        sd, _, normal = signed_distance_world(obj, tips, seq.object[idx])
        nearest = np.argmin(np.asarray(sd), axis=1)
        toward = -np.asarray(normal)[np.arange(len(nearest)), nearest]
        weight = np.convolve(labels.astype(float), np.ones(5) / 5, mode="same")
        wrist = res.wrist_poses.copy()
        wrist[:, :3] += 0.04 * weight[:, None] * toward
        out[side] = _with(res, wrist=wrist)
    return (out, seq) if any(_labels(seq, s, r.num_frames).any() for s, r in plan.items()) \
        else None


def released_mid_air(plan: Plan, seq: HOISequence) -> Optional[Tuple[Plan, HOISequence]]:
    """Once the object is 5 cm up, open every hand and back it 10 cm away; the object stays."""
    z = seq.object[:, 2] - seq.object[0, 2]
    up = np.flatnonzero(z > 0.05)
    if up.size == 0:
        return None
    start = int(up[0])
    bad = copy.deepcopy(seq)
    bad.object = seq.object.copy()
    bad.object[start:] = seq.object[start]  # the object hangs where it was let go
    out = {}
    for side, res in plan.items():
        frame = np.clip(np.round(res.time_from_start * seq.fps).astype(int), 0, None)
        ramp = _ramp(res.num_frames, int(np.searchsorted(frame, start)), 10)[:, None]
        hand = load_hand(res.hand, side)
        q = (1 - ramp) * res.positions + ramp * hand.clip(np.zeros(hand.num_joints))
        away = res.wrist_poses[:, :3] - seq.object[np.clip(frame, 0, seq.num_frames - 1), :3]
        away /= np.linalg.norm(away, axis=1, keepdims=True).clip(min=1e-9)
        wrist = res.wrist_poses.copy()
        wrist[:, :3] += 0.10 * ramp * away
        out[side] = _with(res, positions=q, wrist=wrist)
    return out, bad


def joint_limits(plan: Plan, seq: HOISequence) -> Optional[Tuple[Plan, HOISequence]]:
    """Drive the first hand's joint 1 0.3 rad past its upper limit over the middle third."""
    side = sorted(plan)[0]
    res = plan[side]
    hand = load_hand(res.hand, side)
    count = res.num_frames
    rise = _ramp(count, count // 3, count // 6)
    fall = _ramp(count, 2 * count // 3 - count // 6, count // 6)
    bump = rise * (1 - fall)
    q = res.positions.copy()
    q[:, 1] = (1 - bump) * q[:, 1] + bump * (hand.upper[1] + 0.3)
    return dict(plan, **{side: _with(res, positions=q)}), seq


def beside_object(plan: Plan, seq: HOISequence) -> Optional[Tuple[Plan, HOISequence]]:
    """Move every base 24 cm sideways, away from the object (the issue's Inspire case)."""
    out = {}
    for side, res in plan.items():
        away = res.wrist_poses[:, :3].mean(axis=0) - seq.object[:, :3].mean(axis=0)
        away[2] = 0.0
        norm = float(np.linalg.norm(away))
        away = away / norm if norm > 1e-6 else np.array([1.0, 0.0, 0.0])
        wrist = res.wrist_poses.copy()
        wrist[:, :3] += 0.24 * away
        out[side] = _with(res, wrist=wrist)
    return out, seq


PLANTERS: Dict[str, Callable[[Plan, HOISequence], Optional[Tuple[Plan, HOISequence]]]] = {
    "through_object": through_object, "released_mid_air": released_mid_air,
    "joint_limits": joint_limits, "beside_object": beside_object}


# --------------------------------------------------------------------------- report
def failure_table(reports: Sequence[ver.VerificationReport]) -> str:
    """Check name -> plans failing it (gating) and over threshold (report-only)."""
    failing, over = collections.Counter(), collections.Counter()
    for rep in reports:
        failing.update({c.name for c in rep.failures})
        over.update({c.name for c in rep.checks if not c.gating and not c.passed})
    names = [n for n in list(ver.CHECKS) + list(ver.FIDELITY_CHECKS) if failing[n] or over[n]]
    if not names:
        return "  (no check failed)"
    lines = [f"  {'check':28s} {'gating fails':>12s} {'report-only over':>17s}"]
    lines += [f"  {n:28s} {failing[n]:12d} {over[n]:17d}" for n in names]
    return "\n".join(lines)


def tracking_summary(reports: Sequence[ver.VerificationReport]) -> str:
    """Median / max of the free-replay tracking metrics over the good plans."""
    keys = ("object_position_error_max", "object_rotation_error_max", "object_drop")
    rows = []
    for key in keys:
        vals = [r.metrics.get("object", {}).get(key) for r in reports]
        vals = np.array([v for v in vals if v is not None])
        if vals.size:
            rows.append(f"  {key:28s} median {np.median(vals):8.3f}  max {vals.max():8.3f}")
    return "\n".join(rows)


def run_gate_bench(corpus: Optional[str] = None, num: int = 40, planted: int = 10,
                   seed: int = 7, hand: str = "allegro", config: Optional[str] = None,
                   verbose: bool = False) -> int:
    """Run the benchmark and print it; return 0 when both targets are met, else 1."""
    start = time.perf_counter()
    seqs = corpus_sequences(corpus, num, seed)
    print(f"{len(seqs)} corpus sequences, hand {hand}, seed {seed}")
    plans, reports = [], []
    retarget_s, gt_defects = 0.0, 0
    for seq in seqs:
        t0 = time.perf_counter()
        plan = retarget_sequence(seq, hand, touching_sides(seq))
        retarget_s += time.perf_counter() - t0
        report = ver.verify_plan(plan, seq, hand, config)
        plans.append(plan)
        reports.append(report)
        if not report.passed:
            gt = ground_truth_penetration(seq)
            gt_defects += ground_truth_defect(gt, [c.name for c in report.failures])
            if verbose:
                print(f"  refused {seq.meta.get('id', '?')}: {report.reason()} | human "
                      f"keypoints {gt['object'] * 1e3:.1f} mm inside the object, "
                      f"{gt['table'] * 1e3:.1f} mm below the table")
    passed = sum(r.passed for r in reports)
    rate = passed / max(len(reports), 1)
    print(f"\ngood plans: {passed}/{len(reports)} pass = {rate:.1%} "
          f"(target >= {PASS_TARGET:.0%}); retargeting {retarget_s:.1f} s total")
    print(f"refusals for object/table penetration whose human ground truth is itself through "
          f"the object (> {GT_OBJECT_DEPTH_M * 1e3:.0f} mm) / the table "
          f"(> {GT_TABLE_DEPTH_M * 1e3:.0f} mm): {gt_defects}/{len(reports) - passed}")
    print(failure_table(reports))
    print("free-replay tracking on good plans (report-only):")
    print(tracking_summary(reports))
    detect_ok = _planted(plans, seqs, hand, config, planted)
    print(f"\nwall time {time.perf_counter() - start:.1f} s")
    return 0 if rate >= PASS_TARGET and detect_ok else 1


def _planted(plans: List[Plan], seqs: List[HOISequence], hand: str, config: Optional[str],
             per_type: int) -> bool:
    print("\nplanted bad plans (each must fail for its named reason):")
    print(f"  {'type':18s} {'plans':>5s} {'refused':>8s} {'right reason':>13s} {'rate':>7s}"
          "  reasons seen")
    all_ok = True
    for name, planter in PLANTERS.items():
        built = [b for b in (planter(p, s) for p, s in zip(plans, seqs)) if b is not None]
        built = built[:per_type]
        refused = right = 0
        seen = collections.Counter()
        for plan, seq in built:
            report = ver.verify_plan(plan, seq, hand, config)
            names = {c.name for c in report.failures}
            seen.update(names)
            refused += not report.passed
            right += bool(names & set(EXPECTED[name]))
        rate = right / max(len(built), 1)
        all_ok &= bool(built) and rate >= DETECT_TARGET
        common = ", ".join(f"{n} {k}" for n, k in seen.most_common(4))
        print(f"  {name:18s} {len(built):5d} {refused:8d} {right:13d} {rate:7.0%}  {common}")
    return all_ok
