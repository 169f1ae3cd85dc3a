"""The gate's report: one :class:`Check` per measured value, passed or failed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List

import numpy as np

from .config import CHECKS, FIDELITY_CHECKS


@dataclass
class Check:
    """One gate check: ``passed`` when ``value`` is on the right side of ``threshold``."""

    name: str
    value: float
    threshold: float
    unit: str
    passed: bool
    side: str = ""  # "left"/"right", or "" for per-sequence checks
    mode: str = ""  # plan | scripted | free
    gating: bool = True  # False: reported only (config ``report_only``), never refuses

    def describe(self) -> str:
        """Return a one-line human-readable summary."""
        spec = CHECKS.get(self.name) or FIDELITY_CHECKS.get(self.name, ("", "max", ""))
        op = ">=" if spec[1] == "min" else "<="
        where = f"[{self.side}] " if self.side else ""
        verdict = ("ok  " if self.passed else "FAIL") if self.gating else \
            ("info" if self.passed else "over")
        return (f"{verdict} {where}{self.name} = {self.value:.4g} {self.unit} "
                f"(needs {op} {self.threshold:.4g})")


@dataclass
class VerificationReport:
    """Outcome of :func:`verify_plan`; ``passed`` only when every enabled check passed."""

    passed: bool
    checks: List[Check]
    metrics: Dict[str, Any]
    timestep: float
    sim_time_s: float
    wall_time_s: float
    hand: str = ""

    @property
    def failures(self) -> List[Check]:
        """The gating checks that failed (the reasons the plan was refused)."""
        return [c for c in self.checks if c.gating and not c.passed]

    def reason(self) -> str:
        """Why the plan was refused ("" when it passed): every failed check with its numbers."""
        return "; ".join(c.describe()[5:] for c in self.failures)

    def summary(self) -> str:
        """Return a multi-line text report."""
        head = (f"verification {'PASSED' if self.passed else 'FAILED'} ({self.hand}, "
                f"dt {self.timestep * 1e3:.2f} ms, {self.sim_time_s:.2f} s simulated in "
                f"{self.wall_time_s:.2f} s wall)")
        notes = [f"  time-scaled [{side}]: {v['duration_s']:.2f} s of plan for "
                 f"{v['source_duration_s']:.2f} s of sequence (x{v['factor']:.2f}, slowed "
                 f"for the hand's velocity limits)"
                 for side, v in (self.metrics.get("time_scaling") or {}).items()
                 if v.get("factor", 1.0) > 1.0 + 1e-6]
        return "\n".join([head] + notes + ["  " + c.describe() for c in self.checks])

    def to_dict(self) -> Dict[str, Any]:
        """Return a JSON-serialisable dictionary."""
        return dict(passed=self.passed, hand=self.hand, timestep=self.timestep,
                    sim_time_s=self.sim_time_s, wall_time_s=self.wall_time_s,
                    checks=[dict(c.__dict__) for c in self.checks],
                    failed=[c.name for c in self.failures], metrics=_jsonable(self.metrics))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value
