"""A cheap look at a generated sequence before it is retargeted and replayed.

The robot path makes contact only where the human hand's contact labels say so (the world
fit attracts robot fingertips to labelled contacts), so a sample whose object travels for
seconds with no labelled contact cannot pass the gate's ``unsupported_object`` check. The
planner's sample search refuses such samples here, in milliseconds, instead of after the
retargeting and the MuJoCo replays (seconds), and draws the next one.

The same definitions as the scripted replay's support check, on the human sequence: a frame
needs support when the object stands more than ``support_lift_m`` above its lowest pose in
the sequence or moves or turns (or its hinge turns) faster than the thresholds; it is
supported when a hand the plan retargets is labelled in contact.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from ...core import rotations as rot
from ...core.sequence import ARTICULATION, HAND_SIDES, labelled_contact, longest_run
from .config import SimulationConfig
from .metrics import needs_support
from .report import Check, VerificationReport

SCREEN_CHECK = "unsupported_object"


def unsupported_seconds(seq: Any, sim: SimulationConfig, sides: Sequence[str] = HAND_SIDES
                        ) -> float:
    """Longest stretch (s) in which ``seq``'s object needs a hand and none is labelled.

    Only the hands in ``sides`` count: a plan for the left hand alone gets no support from
    a right hand the robot will not have.
    """
    obj = np.asarray(seq.object, np.float64)
    if len(obj) < 2:
        return 0.0
    fps = float(seq.fps)
    needs = needs_support(obj[:, :3], rot.rotation_6d_to_matrix(obj[:, 3:ARTICULATION]),
                          obj[:, ARTICULATION], obj[:, 2] - obj[:, 2].min(), 1.0 / fps, sim)
    touched = labelled_contact(seq, sides)
    return longest_run(needs & ~touched) / fps


def screen_sequence(seq: Any, sim: SimulationConfig, limit_s: float, hand: str = "",
                    sides: Sequence[str] = HAND_SIDES) -> VerificationReport:
    """One-check report: ``passed`` unless the unsupported stretch is over ``limit_s``.

    ``sides``: the hands the plan retargets (the only ones that can support the object).
    """
    start = time.perf_counter()
    value = unsupported_seconds(seq, sim, sides)
    check = Check(SCREEN_CHECK, value, float(limit_s), "s", value <= limit_s, mode="screen")
    return VerificationReport(passed=check.passed, checks=[check],
                              metrics={"screen": {"unsupported_s": value}},
                              timestep=sim.timestep_s, sim_time_s=0.0,
                              wall_time_s=time.perf_counter() - start, hand=hand)
