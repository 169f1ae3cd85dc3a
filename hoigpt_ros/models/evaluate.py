"""Reconstruction metrics of trained tokenizers and the ablation table (HOIGPT Table 3).

Each run directory is reconstructed (encode -> decode) on a corpus split and scored:

* ``mpjpe_mm``: mean per-joint position error of both hands' 21 keypoints (hand FK
  of the original and of the reconstructed features, with the sequence's hand scale);
* ``obj_trans_mm``: mean object translation error; ``artic_deg``: mean absolute
  articulation error; ``opening_deg``: the same over the sequences whose ground-truth
  angle moves by more than ``OPENING_RAD`` only (a lid or screen being opened or
  closed): on the procedural corpus ~5% of sequences, which ``artic_deg`` averages away
  (a decoder that never opens anything scored 1.7 deg there and ~39 deg here);
* ``iv_cm3``: hand-object interpenetration volume of the *reconstruction* (object
  voxels at ``pitch`` inside the capsule hand, ``hand_signed_distance < 0``), mean
  over every ``iv_stride``-th frame; ``pen_mm``: the mean per-frame maximum depth of
  hand surface points inside the object. Both need the object's exact model, taken
  from ``meta['object_spec']`` or the object library by id; sequences without one
  are left out of these two columns;
* ``usage_%``: share of each codebook's codes used on the split;
* ``fid`` / ``diversity`` (when an evaluator is given, :mod:`.evaluator`): Fréchet
  distance between the evaluator embeddings of the reconstructions and of the ground
  truth, and the Diversity of the reconstructions' embeddings (mean of
  ``repeats`` draws of 300 pairs; the ground-truth row: FID 0 and its own Diversity).
"""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..core import geometry, hand
from ..core.errors import InvalidInput
from ..core.sequence import ARTICULATION, HAND_SIDES, HOISequence
from .features import placement_of
from .runtime import TokenizerRuntime

COLUMNS = (("mpjpe_mm", "MPJPE mm"), ("obj_trans_mm", "Obj.trans mm"),
           ("artic_deg", "Artic. deg"), ("opening_deg", "Opening deg"), ("iv_cm3", "IV cm3"),
           ("pen_mm", "Pen.depth mm"), ("usage_%", "Usage %"))
EMBEDDING_COLUMNS = (("fid", "FID"), ("diversity", "Diversity"))
OPENING_RAD = 0.05  # ground-truth angle range (rad) above which a sequence counts as opening
# --refine of `hoigpt eval tokenizer`: the refine flags of each run's rows (None: the model's)
REFINE_MODES = dict(model=(None,), off=(False,), on=(True,), both=(False, True))


def object_model(seq: HOISequence) -> Optional[Any]:
    """Return the exact object model of ``seq`` (spec, else library id) or None."""
    from ..core import objects
    spec = seq.meta.get("object_spec")
    try:
        if spec:
            return objects.object_from_spec(spec)
        if seq.object_id in objects.list_objects():
            return objects.get_object(seq.object_id)
    except (ValueError, KeyError):
        return None
    return None


def _fk(seq: HOISequence, side: str) -> Any:
    s = 0 if side == "left" else 1
    return hand.hand_fk_from_feature(seq.hand(side).astype(np.float64), side,
                                     float(seq.hand_scale[s]))


def hand_keypoints(seq: HOISequence) -> np.ndarray:
    """(T, 42, 3) world keypoints of both hands (left then right; hand FK, metres)."""
    return np.concatenate([_fk(seq, side).keypoints for side in HAND_SIDES], axis=1)


def reconstruction_errors(gt: HOISequence, rec: HOISequence) -> Dict[str, float]:
    """MPJPE (mm), object translation error (mm) and articulation error (deg).

    ``opening_deg`` (the articulation error again) only for a ground truth whose angle
    moves by more than ``OPENING_RAD``.
    """
    errs = np.linalg.norm(hand_keypoints(gt) - hand_keypoints(rec), axis=-1)
    angle = gt.object[:, ARTICULATION]
    artic = float(np.degrees(np.mean(np.abs(angle - rec.object[:, ARTICULATION]))))
    out = dict(mpjpe_mm=1000.0 * float(np.mean(errs)),
               obj_trans_mm=1000.0 * float(np.mean(np.linalg.norm(
                   gt.object[:, :3] - rec.object[:, :3], axis=-1))),
               artic_deg=artic)
    if np.ptp(angle) > OPENING_RAD:
        out["opening_deg"] = artic
    return out


def plausibility(seq: HOISequence, obj: Any, iv_stride: int = 10, pitch: float = 0.005
                 ) -> Dict[str, float]:
    """Interpenetration volume (cm^3, mean over sampled frames) and penetration depth (mm)."""
    fks = {side: _fk(seq, side) for side in HAND_SIDES}
    surface = np.concatenate([hand.hand_surface(fks[s], s)[0] for s in HAND_SIDES], axis=1)
    depth = geometry.penetration_stats(obj, surface, seq.object.astype(np.float64))
    volumes = []
    for t in range(0, seq.num_frames, max(1, iv_stride)):
        def inside(points: np.ndarray, t: int = t) -> np.ndarray:
            sd = [hand.hand_signed_distance(points, _frame(fks[s], t), s) for s in HAND_SIDES]
            return np.minimum(*sd) < 0
        volumes.append(geometry.interpenetration_volume(obj, seq.object[t].astype(np.float64),
                                                        inside, pitch))
    return dict(iv_cm3=1e6 * float(np.mean(volumes)),
                pen_mm=1000.0 * float(np.mean(depth["per_frame_max"])))


def _frame(fk: Any, t: int) -> Any:
    return fk._replace(joints=fk.joints[t], keypoints=fk.keypoints[t],
                       transforms=fk.transforms[t])


def embedding_metrics(evaluator: Any, seqs: Sequence[HOISequence], gt_emb: np.ndarray,
                      repeats: int = 20) -> Dict[str, float]:
    """FID of ``seqs`` against ``gt_emb`` and their Diversity (mean over ``repeats`` draws).

    Empty with fewer than two sequences (neither is defined).
    """
    from .metrics import diversity, frechet_distance
    if len(seqs) < 2 or len(gt_emb) < 2:
        return {}
    emb = evaluator.embed_motions(list(seqs))
    return dict(fid=frechet_distance(gt_emb, emb),
                diversity=float(np.mean([diversity(emb, rng=np.random.default_rng(r))
                                         for r in range(max(1, repeats))])))


def evaluate_run(run_dir: str, sequences: Sequence[HOISequence], iv_stride: int = 10,
                 backend: str = "auto", refine: Optional[bool] = None,
                 evaluator: Any = None, gt_emb: Optional[np.ndarray] = None,
                 repeats: int = 20) -> Dict[str, Any]:
    """Metrics of one model directory over ``sequences`` (means over sequences).

    ``refine``: decode with the contact refinement (:mod:`.refine`); None: as the model's
    config says. The row's ``refined`` says which it was. With an ``evaluator`` (and the
    ground truth's embeddings ``gt_emb``) the row also has ``fid`` and ``diversity``.
    """
    rt = TokenizerRuntime(run_dir, backend=backend)
    refined = rt.refine_config.enabled if refine is None else bool(refine)
    rows: List[Dict[str, float]] = []
    used: Dict[str, set] = {}
    recs: List[HOISequence] = []
    for seq in sequences:
        tokens = rt.encode(seq)
        rec = rt.decode(tokens, seq.object_points, seq.object_normals, seq.num_frames,
                        seq.fps, seq.object_id, placement_of(seq.features()),
                        seq.hand_scale, refined)
        row = reconstruction_errors(seq, rec)
        obj = object_model(seq)
        if obj is not None:
            row.update(plausibility(rec, obj, iv_stride))
        rows.append(row)
        if evaluator is not None:
            recs.append(rec)
        for key, ids in tokens.items():
            used.setdefault("hand" if key.startswith("hand") else key, set()).update(
                ids.tolist())
    sizes = dict(hand=rt.config.hand_codes, object=rt.config.object_codes,
                 joint=rt.config.joint_codes)
    out: Dict[str, Any] = dict(run=run_dir, sequences=len(rows), refined=refined,
                               sequences_opening=sum("opening_deg" in r for r in rows))
    for key, _ in COLUMNS[:-1]:
        vals = [r[key] for r in rows if key in r]
        out[key] = float(np.mean(vals)) if vals else float("nan")
    out["usage"] = {k: 100.0 * len(v) / sizes[k] for k, v in used.items()}
    out["usage_%"] = "/".join(f"{v:.0f}" for v in out["usage"].values())
    if evaluator is not None:
        if gt_emb is None:
            gt_emb = evaluator.embed_motions(list(sequences))
        out.update(embedding_metrics(evaluator, recs, gt_emb, repeats))
    return out


def ground_truth_row(sequences: Sequence[HOISequence], iv_stride: int = 10,
                     evaluator: Any = None, gt_emb: Optional[np.ndarray] = None,
                     repeats: int = 20) -> Dict[str, Any]:
    """IV and penetration of the ground truth itself (the floor a tokenizer can reach).

    With an ``evaluator``: FID 0 (the set against itself) and the ground truth's Diversity.
    """
    vals = [plausibility(s, o, iv_stride) for s in sequences
            for o in [object_model(s)] if o is not None]
    row: Dict[str, Any] = dict(run="ground truth", mpjpe_mm=0.0, obj_trans_mm=0.0,
                               artic_deg=0.0, opening_deg=0.0, sequences=len(sequences),
                               **{"usage_%": "-"})
    for key in ("iv_cm3", "pen_mm"):
        row[key] = float(np.mean([v[key] for v in vals])) if vals else float("nan")
    if evaluator is not None:
        if gt_emb is None:
            gt_emb = evaluator.embed_motions(list(sequences))
        row.update(embedding_metrics(evaluator, sequences, gt_emb, repeats), fid=0.0)
    return row


def _name(row: Dict[str, Any]) -> str:
    run = row["run"]
    name = os.path.basename(os.path.normpath(run)) or run
    return name + " +refine" if row.get("refined") else name


def table_columns(rows: Sequence[Dict[str, Any]]) -> Tuple[Tuple[str, str], ...]:
    """Return the columns of ``rows``: FID and Diversity only when an evaluator scored them."""
    extra = EMBEDDING_COLUMNS if any("fid" in r for r in rows) else ()
    return COLUMNS + extra


def format_table(rows: Sequence[Dict[str, Any]]) -> str:
    """Format ``rows`` as a fixed-width text table with the footer."""
    columns = table_columns(rows)
    name_w = max([len("Tokenizer")] + [len(_name(r)) for r in rows])
    head = f"{'Tokenizer':<{name_w}}  " + "  ".join(f"{t:>12}" for _, t in columns)
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = []
        for key, _ in columns:
            v = r.get(key, "")
            digits = 3 if key in ("fid", "diversity") else 2  # unit-sphere embeddings
            cells.append(f"{v:>12.{digits}f}" if isinstance(v, float) else f"{str(v):>12}")
        lines.append(f"{_name(r):<{name_w}}  " + "  ".join(cells))
    lines.append("")
    lines.append("Usage % = hand/object codebook (joint ablation: its single codebook). "
                 "IV and Pen.depth are of the reconstruction.")
    opening = [r.get("sequences_opening") for r in rows if "sequences_opening" in r]
    lines.append(f"Opening deg = Artic. deg over the {opening[0] if opening else 0} "
                 f"sequences whose object opens or closes (angle range > {OPENING_RAD} rad; "
                 "nan: none).")
    if any(r.get("refined") for r in rows):
        lines.append("+refine: decoded with the contact refinement (hands moved out of the "
                     "object after decoding; tokens unchanged).")
    if any("fid" in r for r in rows):
        lines.append("FID / Diversity: evaluator embeddings of the reconstructions against "
                     "the ground truth's (Diversity: 300 random pairs).")
    return "\n".join(lines)


def tokenizer_result(rows: Sequence[Dict[str, Any]], notes: Sequence[str] = ()
                     ) -> Dict[str, Any]:
    """``rows`` as an evaluation result (:mod:`.eval_report`: markdown, plot; no CIs)."""
    columns = [c for c in table_columns(rows) if c[0] != "usage_%"]
    out_rows = [dict(method=_name(r), metrics={
        k: dict(mean=float(r[k]), ci=None) for k, _ in columns
        if isinstance(r.get(k), (int, float))}) for r in rows]
    return dict(table="tokenizer", title="Table 3: HOI tokenizer reconstruction",
                columns=[list(c) for c in columns], rows=out_rows, notes=list(notes))


def evaluate_runs(runs: Sequence[str], sequences: Sequence[HOISequence], iv_stride: int = 10,
                  with_ground_truth: bool = True, refine: str = "model",
                  evaluator: Any = None, repeats: int = 20) -> List[Dict[str, Any]]:
    """Rows for every run (and optionally the ground-truth reference row).

    ``refine``: ``model`` (each model's own setting), ``off``, ``on`` or ``both`` (a row
    without and one with the contact refinement per run). ``evaluator``: add FID and
    Diversity columns.
    """
    if refine not in REFINE_MODES:
        raise InvalidInput(f"must be one of {tuple(REFINE_MODES)}, got {refine!r}", "refine")
    if not runs:
        raise InvalidInput("give at least one run directory", "runs")
    if not sequences:
        raise InvalidInput("the split has no sequences", "split")
    gt_emb = evaluator.embed_motions(list(sequences)) if evaluator is not None else None
    emb = dict(evaluator=evaluator, gt_emb=gt_emb, repeats=repeats)
    rows = [ground_truth_row(sequences, iv_stride, **emb)] if with_ground_truth else []
    return rows + [evaluate_run(r, sequences, iv_stride, refine=m, **emb)
                   for r in runs for m in REFINE_MODES[refine]]
