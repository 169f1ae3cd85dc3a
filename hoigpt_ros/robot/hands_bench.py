"""Benchmark: any hand (URDF + YAML) beside the built-in hand of its family, in one run.

Each hand and its family's built-in hand (``allegro``, ``leap``, ``shadow``, ``inspire``:
named by ``--family`` or found in the hand's name) retarget the same grasping corpus
sequences (the full world path users run: keypoint solve, object-aware world fit,
collision resolution, time scaling) and go through the MuJoCo gate. Per hand the table
has the mean fingertip error (mm), the gate pass rate and the world path's frames/s, each
beside the built-in hand's and as a ratio (difference for the pass rate), measured in the
same run with the two hands alternating on every sequence. Targets (issue #19): fingertip
error within :data:`ERROR_RATIO_TARGET` x and pass rate within :data:`PASS_POINTS_TARGET`
points of the built-in hand's, world path at :data:`SPEED_TARGET` frames/s or faster.

With ``--object-mesh`` (a mesh file, or ``mug`` / ``bottle`` / ``banana`` for the
real-shaped fixtures of ``core.objects.mesh_fixtures``) the first ``--object-sequences``
sequences are also run with that object in place of the corpus' one, as users run them:
the grasps re-fitted to the new surface first (``Runtime.use_object``; a sequence whose
grasp cannot be re-fitted is refused as ``object_mismatch`` for every hand), then the
same hands, one table per object.

    hoigpt bench hands --hand A.yaml [--hand B.yaml ...] [--sequences 40] [--family allegro]
                       [--object-mesh mug --object-mesh my_cup.obj] [--object-sequences 10]
"""

from __future__ import annotations

import collections
import os
import tempfile
import time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from . import verification as ver
from .gate_bench import corpus_sequences, touching_sides
from .hands import RobotHand, list_hands, load_hand
from .retarget import retarget_sequence

ERROR_RATIO_TARGET, PASS_POINTS_TARGET, SPEED_TARGET = 1.5, 10.0, 200.0
SHIPPED = ("allegro", "leap", "shadow", "inspire")


@dataclass
class HandRun:
    """What one hand did on the benchmark's sequences."""

    label: str
    family: str
    path: str  # the hand's name or YAML path (what the gate is given)
    sided: Dict[str, RobotHand] = field(default_factory=dict)  # loaded once per side
    errors_mm: List[float] = field(default_factory=list)  # per sequence, mean over sides
    passed: List[bool] = field(default_factory=list)
    frames: int = 0  # input frames retargeted (x sides)
    seconds: float = 0.0  # world-path wall time for them
    setup_s: float = 0.0  # first call: URDF, collision-mesh proxies, caches
    time_scaled: int = 0
    time_scales: List[float] = field(default_factory=list)  # plan / sequence duration
    failures: collections.Counter = field(default_factory=collections.Counter)

    @property
    def error_mm(self) -> float:
        """Mean fingertip error over the sequences (mm)."""
        return float(np.mean(self.errors_mm)) if self.errors_mm else float("nan")

    @property
    def pass_rate(self) -> float:
        """Share of plans the gate passed, in percent."""
        return 100.0 * float(np.mean(self.passed)) if self.passed else float("nan")

    @property
    def fps(self) -> float:
        """World-path frames per second."""
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


def grasp_sequences(corpus: Optional[str], num: int, seed: int) -> List[HOISequence]:
    """Return the first ``num`` corpus sequences in which some hand touches the object."""
    if num < 1:
        raise InvalidInput(f"must be >= 1, got {num}", "sequences")
    found: List[HOISequence] = []
    pool = num
    while len(found) < num:
        found = [s for s in corpus_sequences(corpus, pool, seed)
                 if np.asarray(s.contact, dtype=bool).any()][:num]
        if corpus is not None or pool >= 4 * num:
            break
        pool *= 2
    if not found:
        raise InvalidInput("no corpus sequence with a grasp", "corpus")
    return found


def object_spec(name: str, folder: str) -> dict:
    """Return the spec of ``--object-mesh NAME``: a mesh file, or a fixture written to ``folder``.

    A path that exists is a user mesh; ``mug``, ``bottle`` and ``banana`` (when no such
    file exists) are the real-shaped fixtures; anything else is an InvalidInput naming
    ``object_mesh``.
    """
    from ..core.objects.mesh import mesh_spec
    from ..core.objects.mesh_fixtures import FIXTURE_KINDS, write_object_mesh

    if os.path.isfile(name):
        return mesh_spec(name)
    if name in FIXTURE_KINDS:
        return mesh_spec(write_object_mesh(name, folder))
    raise InvalidInput(f"no such mesh file {name!r} (or a fixture: "
                       f"{', '.join(FIXTURE_KINDS)})", "object_mesh")


def with_user_object(seqs: Sequence[HOISequence], spec: dict, progress: bool = False
                     ) -> List["HOISequence | Refused"]:
    """Each sequence with the object of ``spec`` in place and its grasps re-fitted.

    A sequence whose grasp cannot make contact on the new object becomes a
    :class:`Refused` (``object_mismatch``), as the runtime refuses it.
    """
    from ..runtime.facade import Runtime
    from .grasp_refit import ObjectMismatch

    out: List["HOISequence | Refused"] = []
    for seq in seqs:
        try:
            out.append(Runtime.use_object(seq, spec)[0])
        except ObjectMismatch as exc:  # the plan is refused before the gate
            out.append(Refused("object_mismatch", exc.message))
            if progress:
                print(f"  {spec['object_id']}: {seq.meta.get('id', '?')} refused: {exc.message}")
    return out


def family_of(hand: RobotHand, family: Optional[str]) -> str:
    """Return the built-in hand to compare ``hand`` with: ``family``, else one in its name."""
    known = [n for n in list_hands() if n in SHIPPED] or list(SHIPPED)
    if family:
        if family not in known:
            raise InvalidInput(f"unknown family {family!r}; one of {', '.join(known)}",
                               "family")
        return family
    text = f"{hand.name} {os.path.basename(hand.yaml_path)}".lower()
    for name in known:
        if name in text:
            return name
    raise InvalidInput(f"cannot tell the family of hand {hand.name!r}; pass --family "
                       f"({', '.join(known)})", "family")


@dataclass(frozen=True)
class Refused:
    """A sequence refused before retargeting (its grasps do not fit the new object)."""

    check: str
    message: str


def _run_one(run: HandRun, seq: "HOISequence | Refused", config: Optional[str],
             verbose: bool = False) -> None:
    """Retarget (timed) and gate one sequence with one hand; add it to ``run``.

    The hand is loaded once per side beforehand, so the time is the world path's own
    (a two-handed plan loads its left hand inside, as every caller's does).
    """
    if isinstance(seq, Refused):  # no plan: the object's grasps could not be re-fitted
        run.passed.append(False)
        run.failures.update({seq.check})
        return
    sides = touching_sides(seq)
    start = time.perf_counter()
    plan = retarget_sequence(seq, run.sided["left" if sides == "left" else "right"], sides)
    run.seconds += time.perf_counter() - start
    run.frames += seq.num_frames * len(plan)
    run.errors_mm.append(float(np.mean([r.mean_fingertip_error_mm for r in plan.values()])))
    scale = max(r.time_scale for r in plan.values())
    run.time_scaled += scale > 1.0 + 1e-6
    run.time_scales.append(scale)
    report = ver.verify_plan(plan, seq, run.path, config)
    run.passed.append(report.passed)
    run.failures.update({c.name for c in report.failures})
    if verbose and not report.passed:
        print(f"  {run.label} refused {seq.meta.get('id', '?')}: {report.reason()}")


def _warm_up(run: HandRun, seq: HOISequence) -> None:
    """Load both sides and retarget a few frames: the one-time set-up, timed apart."""
    start = time.perf_counter()
    run.sided = {side: load_hand(run.path, side) for side in ("right", "left")}
    for side, hand in run.sided.items():
        retarget_sequence(seq.slice(0, min(4, seq.num_frames)), hand, side)
    run.setup_s = time.perf_counter() - start


def run_hands(hands: Sequence[str], seqs: Sequence["HOISequence | Refused"],
              family: Optional[str] = None,
              config: Optional[str] = None, progress: bool = False
              ) -> List[Dict[str, HandRun]]:
    """Run every hand and its family's built-in hand on ``seqs``, alternating per sequence.

    Returns one ``{"hand": HandRun, "builtin": HandRun}`` per hand (a built-in hand shared
    by several hands runs once, its runs are shared); ``progress`` prints a line per
    sequence and per refused plan.
    """
    loaded = [load_hand(h, "right") for h in hands]
    families = [family_of(h, family) for h in loaded]
    runs = {path: HandRun(h.name, fam, path) for path, h, fam in zip(hands, loaded, families)}
    builtins = {fam: HandRun(fam, fam, fam) for fam in families}
    order = list(runs.values()) + list(builtins.values())
    usable = [s for s in seqs if isinstance(s, HOISequence)]
    for run in order:
        if usable:
            _warm_up(run, usable[0])
    for k, seq in enumerate(seqs):
        for run in order:
            _run_one(run, seq, config, progress)
        if progress:
            name = seq.message if isinstance(seq, Refused) else seq.meta.get("id", "")
            print(f"  sequence {k + 1}/{len(seqs)} {name}", flush=True)
    return [{"hand": runs[p], "builtin": builtins[f]} for p, f in zip(hands, families)]


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b and np.isfinite(a) and np.isfinite(b) else "-"


def targets_met(pair: Dict[str, HandRun]) -> Dict[str, bool]:
    """Which of the issue's targets one hand meets against its built-in hand."""
    hand, ref = pair["hand"], pair["builtin"]
    return {"error": hand.error_mm <= ERROR_RATIO_TARGET * ref.error_mm,
            "pass_rate": hand.pass_rate >= ref.pass_rate - PASS_POINTS_TARGET,
            "speed": hand.fps >= SPEED_TARGET}


def format_table(pairs: Sequence[Dict[str, HandRun]]) -> str:
    """One row per hand: its figures, the built-in hand's, ratios, targets met."""
    lines = [f"{'hand':14} {'family':8} {'seqs':>4} {'err mm':>7} {'built-in':>8} "
             f"{'ratio':>5} {'pass %':>6} {'built-in':>8} {'diff':>6} {'frames/s':>8} "
             f"{'built-in':>8} {'ratio':>5} {'setup s':>7} {'slowed':>6} {'x':>4}  targets"]
    for pair in pairs:
        hand, ref = pair["hand"], pair["builtin"]
        met = targets_met(pair)
        verdict = ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in met.items())
        lines.append(
            f"{hand.label:14} {hand.family:8} {len(hand.passed):4d} {hand.error_mm:7.2f} "
            f"{ref.error_mm:8.2f} {_ratio(hand.error_mm, ref.error_mm):>5} "
            f"{hand.pass_rate:6.1f} {ref.pass_rate:8.1f} "
            f"{hand.pass_rate - ref.pass_rate:+6.1f} {hand.fps:8.0f} {ref.fps:8.0f} "
            f"{_ratio(hand.fps, ref.fps):>5} {hand.setup_s:7.2f} "
            f"{hand.time_scaled:3d}/{len(hand.passed):<2d} "
            f"{np.mean(hand.time_scales) if hand.time_scales else 1.0:4.2f}  {verdict}")
    return "\n".join(lines)


def format_refusals(pairs: Sequence[Dict[str, HandRun]]) -> str:
    """Per hand (and built-in hand): the checks that refused its plans, with counts."""
    seen, lines = set(), []
    for pair in pairs:
        for run in (pair["hand"], pair["builtin"]):
            if id(run) in seen:
                continue
            seen.add(id(run))
            common = ", ".join(f"{n} {k}" for n, k in run.failures.most_common())
            lines.append(f"  {run.label:14} {common or '(none refused)'}; time-scaled "
                         f"{run.time_scaled}/{len(run.passed)}")
    return "\n".join(lines)


def run_hands_bench(hands: Sequence[str], sequences: int = 10, family: Optional[str] = None,
                    corpus: Optional[str] = None, seed: int = 7,
                    config: Optional[str] = None, progress: bool = True,
                    object_meshes: Sequence[str] = (), object_sequences: int = 10) -> int:
    """Run the benchmark and print it; return 0 when every hand meets every target.

    The targets are judged on the corpus' objects; the object tables are for reading.
    """
    if not hands:
        raise InvalidInput("give at least one --hand HAND.yaml", "hand")
    if object_meshes and object_sequences < 1:
        raise InvalidInput(f"must be >= 1, got {object_sequences}", "object_sequences")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hoigpt-bench-objects-") as folder:
        specs = [object_spec(name, folder) for name in object_meshes]  # bad names fail first
        seqs = grasp_sequences(corpus, sequences, seed)
        print(f"hands bench: {len(seqs)} grasping corpus sequences (seed {seed}), the world "
              "path and the gate, each hand beside its family's built-in hand in the same "
              f"run; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        tables = [("the corpus' objects", run_hands(hands, seqs, family, config, progress))]
        for spec in specs:
            swapped = with_user_object(seqs[:object_sequences], spec, progress)
            refused = sum(isinstance(s, Refused) for s in swapped)
            label = (f"object {spec['object_id']} ({len(swapped)} sequences, grasps re-fitted; "
                     f"{refused} refused as object_mismatch)")
            print(f"{label}:", flush=True)
            tables.append((label, run_hands(hands, swapped, family, config, progress)))
    for label, pairs in tables:
        print(f"{label}:")
        print(format_table(pairs))
        print("refusals (gating checks failed, plans per check):")
        print(format_refusals(pairs))
    print(f"targets: error <= {ERROR_RATIO_TARGET}x the built-in hand's, pass rate within "
          f"{PASS_POINTS_TARGET:.0f} points, >= {SPEED_TARGET:.0f} frames/s; slowed: plans "
          "time-scaled for the hand's velocity limits, x: their mean duration factor")
    print(f"wall time {time.perf_counter() - start:.1f} s, load average "
          f"{os.getloadavg()[0]:.1f} (frames/s are wall-clock: compare the ratios)")
    return 0 if all(all(targets_met(p).values()) for p in tables[0][1]) else 1
