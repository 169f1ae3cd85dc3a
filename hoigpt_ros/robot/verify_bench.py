"""Benchmark: MuJoCo verification of a 10 s, 16-DoF (Allegro) plan.

Prints the real-time factor (simulated plan seconds per wall second) of the whole gate
(scripted + free replay) and of each replay, beside the baseline of real time (1x) and
the target (>= 10x on 2 cores), for each time step measured.

    hoigpt bench verify [--hand allegro] [--seconds 10] [--timesteps 0.002 0.001]
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from ..core.sequence import rest_sequence
from . import mujoco_scene as ms
from . import verification as ver

TARGET_RTF = 10.0


def synthetic_plan(hand: ms.HandDescription, seconds: float, fps: float = 30.0):
    """Build a plan: the wrist sweeps over a box while every finger joint oscillates."""
    n = int(seconds * fps) + 1
    t = np.arange(n) / fps
    seq = rest_sequence(n, fps, object_id="box")
    seq.contact = np.zeros((n, 2), dtype=bool)
    wrist = np.zeros((n, 7))
    wrist[:, 0] = -0.15 + 0.03 * np.sin(0.5 * t)
    wrist[:, 2] = 0.25
    wrist[:, 6] = 1.0
    mid, half = 0.5 * (hand.lower + hand.upper), 0.3 * (hand.upper - hand.lower)
    phase = np.linspace(0, np.pi, len(hand.joint_names))
    q = mid + half * np.sin(0.8 * t[:, None] + phase)
    plan = ver.JointPlan(list(hand.joint_names), q, t, wrist, hand=hand.name)
    return {"right": plan}, seq


def run(hand_name: str, seconds: float, timestep: float) -> dict:
    """Verify once (after a warm-up) and return the timings."""
    hand = ms.describe_hand(hand_name, "right")
    results, seq = synthetic_plan(hand, seconds)
    cfg = ver.config_from_dict({"simulation": {"timestep_s": timestep},
                                "checks": {name: 1e9 for name in ver.CHECKS}})
    ver.verify_plan(results, seq, hand, cfg)  # warm-up: imports, first compile
    start = time.perf_counter()
    report = ver.verify_plan(results, seq, hand, cfg)
    wall = time.perf_counter() - start
    return dict(dofs=len(hand.joint_names), wall=wall, gate_rtf=seconds / wall,
                scripted_rtf=seconds / report.metrics["scripted_wall_time_s"],
                free_rtf=seconds / report.metrics["free_wall_time_s"],
                steps=int(round(report.sim_time_s / timestep)))


def print_verify_bench(hand: str = "allegro", seconds: float = 10.0,
                       timesteps: Sequence[float] = (0.002, 0.001)) -> None:
    """Print the benchmark table: one row per simulation time step."""
    print(f"verify: {seconds:.0f} s plan, hand {hand}; baseline real time = 1x, "
          f"target >= {TARGET_RTF:.0f}x")
    print(f"{'dt (ms)':>8} {'DoF':>4} {'steps':>7} {'wall (s)':>9} {'gate RTF':>9} "
          f"{'scripted':>9} {'free':>9} {'target':>7}")
    for dt in timesteps:
        r = run(hand, seconds, dt)
        ok = "met" if r["gate_rtf"] >= TARGET_RTF else "MISSED"
        print(f"{dt * 1e3:8.2f} {r['dofs']:4d} {r['steps']:7d} {r['wall']:9.3f} "
              f"{r['gate_rtf']:8.1f}x {r['scripted_rtf']:8.1f}x {r['free_rtf']:8.1f}x "
              f"{ok:>7}")
