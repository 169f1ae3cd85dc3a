"""Verify a plan and release it: the only maker of a :class:`ReleasedPlan`."""

from __future__ import annotations

import copy
import time
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Tuple

import numpy as np

from ...core.errors import InvalidInput
from .. import mujoco_scene as ms
from .config import CHECKS, FIDELITY_CHECKS, VerificationConfig, load_config
from .report import Check, VerificationReport
from .timeline import build_timeline, plan_source_time
from .fidelity import fidelity_hand, fidelity_metrics
from .simulation import replay
from .metrics import (free_metrics, plan_metrics, probe_depths, scripted_metrics, support_metrics,
                      _make_check)


def _needs(cfg: VerificationConfig, mode: str, report_only: bool = True) -> bool:
    """Whether a replay of ``mode`` has a check to run (``report_only``: reported ones count)."""
    return any(cfg.checks.get(n) is not None and (report_only or n not in cfg.report_only)
               for n, (_, _, m) in CHECKS.items() if m == mode)


def _validate_inputs(results: Mapping[str, Any], seq: Any) -> None:
    if not isinstance(results, Mapping) or not results:
        raise InvalidInput("must be a non-empty dict side -> RetargetResult", "results")
    for side in results:
        if side not in ms.SIDES:
            raise InvalidInput(f"keys must be 'left'/'right', got {side!r}", "results")
    if seq is None:
        raise InvalidInput("a sequence (object track and contact labels) is required", "seq")
    seq.validate()


def _object_geometry(seq: Any, obj: Any, cfg: VerificationConfig) -> \
        Optional[ms.ObjectGeometry]:
    geometry = ms.object_geometry(obj) if obj is not None else ms.object_for_sequence(seq)
    if geometry is not None and cfg.simulation.object_mass_kg > 0:
        geometry = ms.ObjectGeometry(geometry.primitives, geometry.hinge,
                                     cfg.simulation.object_mass_kg, geometry.name,
                                     geometry.sdf_model)
    return geometry


def verify_plan(results: Mapping[str, Any], seq: Any, hand_name: Any,
                config: Any = None, obj: Any = None,
                cancel: Optional[Callable[[], None]] = None,
                report_only: bool = True) -> VerificationReport:
    """Replay ``results`` (side -> RetargetResult) with ``seq``'s object; check every metric.

    ``hand_name`` is a hand name (``allegro``), a URDF path or a hand description;
    ``obj`` overrides the object of ``seq`` (an ``ObjectModel`` or ``ObjectGeometry``);
    ``cancel`` is called before each replay and during it (:func:`replay`).
    ``report_only=False`` skips a replay whose checks are all report-only (the free
    replay with the shipped config: the verdict is the same, the report lacks its
    figures and lists it under ``skipped``).
    """
    cfg = load_config(config)
    _validate_inputs(results, seq)
    wall = time.perf_counter()
    descs = [ms.describe_hand(hand_name, side) for side in results]
    name = descs[0].name
    geometry = _object_geometry(seq, obj, cfg)
    checks: List[Check] = []
    metrics: Dict[str, Any] = {"sides": {}, "object": {}, "skipped": []}
    sim_time = 0.0
    for mode in ("scripted", "free"):
        if mode == "free" and geometry is None:
            metrics["skipped"].append("free replay: the sequence has no object")
            continue
        if mode == "free" and not _needs(cfg, "free"):
            continue
        if mode == "free" and not _needs(cfg, "free", report_only):
            metrics["skipped"].append("free replay: its checks are report-only (not asked for)")
            continue
        if cancel is not None:
            cancel()
        scene = ms.build_scene(descs, geometry, cfg.scene_options(name, mode))
        tl = build_timeline(results, seq, scene, cfg.simulation.settle_time_s)
        every = max(1, int(round(1.0 / (cfg.simulation.sample_rate_hz * tl.timestep))))
        rec = replay(scene, tl, every, cancel=cancel)
        sim_time += float(tl.step_time[-1])
        metrics[f"{mode}_wall_time_s"] = rec.wall_time_s
        if mode == "scripted":
            sdf = geometry.sdf_model if geometry is not None else None
            for side, track in tl.hands.items():
                exact = probe_depths(rec, tl, sdf, side) if side in rec.probes else None
                values = dict(plan_metrics(track, scene.hands[side].description),
                              **scripted_metrics(rec, tl, side, cfg.simulation, exact))
                metrics["sides"][side] = values
                checks += _side_checks(values, cfg, side)
            support = support_metrics(rec, tl, cfg.simulation)
            metrics["support"] = support
            checks += [c for c in [_make_check("unsupported_object",
                                               support["unsupported_object"], cfg)] if c]
        else:
            values = free_metrics(rec, tl)
            metrics["object"] = values
            checks += [c for c in (_make_check(n, values[n], cfg)
                                   for n, (_, _, m) in CHECKS.items() if m == "free") if c]
    checks += _fidelity_checks(results, seq, hand_name, geometry, cfg, metrics)
    metrics["time_scaling"] = _time_scaling(results)
    return VerificationReport(passed=all(c.passed for c in checks if c.gating), checks=checks,
                              metrics=metrics, timestep=cfg.simulation.timestep_s,
                              sim_time_s=sim_time, wall_time_s=time.perf_counter() - wall,
                              hand=name)


def _fidelity_checks(results: Mapping[str, Any], seq: Any, hand_name: Any,
                     geometry: Optional[ms.ObjectGeometry], cfg: VerificationConfig,
                     metrics: Dict[str, Any]) -> List[Check]:
    """Return the fidelity checks of every side (``fidelity.py``); note skipped ones."""
    if all(cfg.fidelity.get(n) is None for n in FIDELITY_CHECKS):
        return []
    sdf = geometry.sdf_model if geometry is not None else None
    if sdf is None:
        metrics["skipped"].append("contact_tip_distance_mean: the object has no exact shape")
    out: List[Check] = []
    for side, result in results.items():
        hand = fidelity_hand(hand_name, side)
        if hand is None:
            metrics["skipped"].append("fidelity checks: the hand was given without a hand "
                                      "YAML (no fingertip map)")
            return []
        values = fidelity_metrics(result, seq, hand, sdf)
        metrics["sides"].setdefault(side, {}).update(values)
        out += [c for c in (_make_check(n, values[n], cfg, side) for n in FIDELITY_CHECKS
                            if n in values) if c]
    return out


def _time_scaling(results: Mapping[str, Any]) -> Dict[str, Any]:
    """Per side: plan duration against the sequence time it shows (factor > 1: slowed)."""
    out = {}
    for side, result in results.items():
        t = np.asarray(result.time_from_start, dtype=np.float64)
        source = plan_source_time(result)
        span = float(source[-1] - source[0])
        duration = float(t[-1] - t[0])
        out[side] = dict(duration_s=duration, source_duration_s=span,
                         factor=duration / span if span > 0 else 1.0,
                         max_factor=float((getattr(result, "meta", None) or {})
                                          .get("time_scaling", {}).get("max_factor", 1.0)))
    return out


def _side_checks(values: Dict[str, float], cfg: VerificationConfig, side: str) -> List[Check]:
    out = []
    for n, (_, _, mode) in CHECKS.items():
        if mode in ("plan", "scripted") and n in values:
            check = _make_check(n, values[n], cfg, side)
            if check is not None:
                out.append(check)
    return out


_RELEASE_KEY = object()  # held by gate() alone: the only maker of a ReleasedPlan


def _read_only_copy(results: Mapping[str, Any]) -> Dict[str, Any]:
    """Deep copy of a plan whose arrays cannot be written (what passed is what is released)."""
    out = {}
    for side, result in results.items():
        frozen = copy.deepcopy(result)
        for value in vars(frozen).values() if hasattr(frozen, "__dict__") else ():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        out[side] = frozen
    return out


class ReleasedPlan(Mapping):
    """A plan that passed the gate: ``side -> RetargetResult``, read-only, with its report.

    Only :func:`gate` can make one (the constructor needs a key private to this module),
    so code that publishes trajectories can demand this type and nothing else; a refused
    or unverified plan (a plain dict, a ``RetargetResult``) is a ``TypeError`` there.
    """

    __slots__ = ("_results", "_report")

    def __init__(self, key: object, results: Mapping[str, Any],
                 report: VerificationReport) -> None:
        if key is not _RELEASE_KEY:
            raise TypeError("a ReleasedPlan is made only by verification.gate")
        if not isinstance(report, VerificationReport) or not report.passed:
            raise TypeError("only a plan whose verification passed can be released")
        object.__setattr__(self, "_results", dict(results))
        object.__setattr__(self, "_report", report)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a ReleasedPlan is read-only")

    def __getitem__(self, side: str) -> Any:
        return self._results[side]

    def __iter__(self) -> Iterator[str]:
        return iter(self._results)

    def __len__(self) -> int:
        return len(self._results)

    @property
    def report(self) -> VerificationReport:
        """The passing report of the replay that released this plan."""
        return self._report

    def __repr__(self) -> str:
        return f"ReleasedPlan({sorted(self._results)}, hand={self._report.hand!r})"


def gate(results: Mapping[str, Any], seq: Any, hand_name: Any, config: Any = None,
         obj: Any = None, cancel: Optional[Callable[[], None]] = None,
         report_only: bool = True) -> Tuple[VerificationReport, Optional[ReleasedPlan]]:
    """Verify and release: ``(report, ReleasedPlan)`` when the plan passed, ``(report, None)``.

    This is the only path by which a trajectory is released to a robot. The plan is copied
    (read-only) before the replay, and the copy that was replayed is the one released.
    ``report_only``: as :func:`verify_plan`.
    """
    frozen = _read_only_copy(results) if isinstance(results, Mapping) else results
    report = verify_plan(frozen, seq, hand_name, config, obj, cancel, report_only)
    return report, (ReleasedPlan(_RELEASE_KEY, frozen, report) if report.passed else None)
