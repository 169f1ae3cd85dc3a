"""The generator stage of ``hoigpt bench stress`` (``--stages generator``).

Starts a ``hoigpt_generator`` process on a private domain and drives it through
:class:`~hoigpt_ros.client.HOIClient`: ``--generator-malformed`` malformed
``generate_hoi`` goals (random fields, NaN / inf, 1 MB strings, unknown objects,
meshes with 0 triangles or more than ``max_mesh_triangles``), counted by answer (none
may be INTERNAL_ERROR or unanswered) and followed by a valid goal; ``--burst`` goals at
once (none lost); then ``--generator-goals`` goals in a row with the node's resident
memory before and after (the target is under 2 GB).
"""

from __future__ import annotations

import collections
import math
import os
import random
import sys
import time
from typing import Any, Callable, Dict, List, Tuple

from .node_processes import rss_of, start_process
from .stress import NodeUnderTest, answer_label
from .stress_cases import BIG

PROMPT = "pick up the mug with the right hand"
RSS_TARGET_MB = 2000.0
Build = Callable[[], Any]


def _cube_mesh(triangles: int) -> Tuple[list, list]:
    """Return a small box's vertices and ``triangles`` triangles of valid indices."""
    vertices = [(x, y, z) for x in (0.0, 0.05) for y in (0.0, 0.05) for z in (0.0, 0.05)]
    fan = [(0, 1, 2), (1, 3, 2), (4, 6, 5), (5, 6, 7)]
    return vertices, [fan[k % 4] for k in range(triangles)]


def malformed_generate_goals(count: int, huge_triangles: int, seed: int = 0
                             ) -> List[Tuple[str, Build]]:
    """``count`` (label, goal builder) pairs: the fixed cases, then random field values."""
    from ..client import HOIClient

    make = HOIClient.make_generate_goal
    fixed: List[Tuple[str, Build]] = [
        ("empty text", lambda: make("", "mug")),
        ("1 MB text", lambda: make("a" * BIG, "mug")),
        ("1 MB object id", lambda: make(PROMPT, "m" * BIG)),
        ("unknown object", lambda: make(PROMPT, "unicorn")),
        ("no object", lambda: make(PROMPT)),
        ("mesh, 0 triangles", lambda: make(PROMPT, mesh=(_cube_mesh(0)[0], []))),
        (f"mesh, {huge_triangles} triangles",
         lambda: make(PROMPT, mesh=_cube_mesh(huge_triangles))),
        ("mesh and id", lambda: make(PROMPT, "mug", mesh=_cube_mesh(4))),
    ]
    rng = random.Random(seed)
    numbers = [math.nan, math.inf, -math.inf, -1.0, -1e-9, 1e9, 3.4e38]  # bad for each
    fields = {"duration": numbers, "temperature": numbers, "scale": numbers,
              "num_samples": [17, 1000, 2 ** 32 - 1], "candidates": [9, 1000, 2 ** 32 - 1],
              "hands": ["third", "LEFT", "left,right", "x" * 100000]}
    out = list(fixed)
    while len(out) < count:
        name = rng.choice(sorted(fields))
        value = rng.choice(fields[name])
        out.append((f"{name}={value!r}",
                    lambda n=name, v=value: make(PROMPT, "mug", **{n: v})))
    return out[:count]


class GeneratorUnderTest(NodeUnderTest):
    """A generator node process and a client on the same private domain."""

    def start(self, timeout: float = 180.0) -> float:
        """Start the generator; returns the seconds until it was ready."""
        self.log = os.path.join(self.work_dir, "generator.log")
        args = ["-m", "hoigpt_ros.nodes.generator_node", "--ros-args"]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={value}"]
        began = time.monotonic()
        self.proc = start_process(args, self.domain, self.log, self.source,
                                  self.memory_limit_mb)
        if not self.client.wait_for_generator(timeout):
            raise RuntimeError("the generator did not start:\n" + self.log_tail())
        return time.monotonic() - began


def run_malformed_generate(gut: GeneratorUnderTest, count: int, huge_triangles: int,
                           timeout: float) -> Dict[str, Any]:
    """Send the malformed goals one at a time; count answers, list INTERNAL / unanswered."""
    codes: collections.Counter = collections.Counter()
    bad: List[str] = []
    for label, build in malformed_generate_goals(count, huge_triangles):
        answer = gut.client.generate(goal=build(), timeout=timeout)
        codes[answer_label(answer)] += 1
        if answer.error_code == 99 or answer.status == "TIMEOUT" or answer.ok:
            bad.append(f"{label}: {answer_label(answer)} {answer.error_message[:120]}")
    after = gut.client.generate(PROMPT, "mug", duration=1.0, timeout=timeout)
    return dict(count=count, codes=codes, bad=bad, alive=gut.alive,
                after=f"{answer_label(after)} in {after.answer_s:.2f} s", after_ok=after.ok)


def run_generate_burst(gut: GeneratorUnderTest, count: int, timeout: float) -> Dict[str, Any]:
    """``count`` valid goals at once; every one must come back SUCCEEDED."""
    flights = [gut.client.send_generate(PROMPT, "mug", duration=1.0, seed=k)
               for k in range(count)]
    answers = gut.client.wait(flights, timeout)
    return dict(sent=count, lost=sum(a.status == "TIMEOUT" for a in answers),
                codes=collections.Counter(answer_label(a) for a in answers),
                slowest_s=max(a.answer_s for a in answers))


def run_generate_memory(gut: GeneratorUnderTest, count: int, timeout: float
                        ) -> Dict[str, Any]:
    """``count`` goals in a row: the node's resident memory before, after and at most."""
    before = peak = rss_of(gut.proc.pid)
    codes: collections.Counter = collections.Counter()
    for k in range(count):
        answer = gut.client.generate(PROMPT, "mug", duration=2.0, seed=k, timeout=timeout)
        codes[answer_label(answer)] += 1
        peak = max(peak, rss_of(gut.proc.pid))
    return dict(goals=count, rss_before_mb=before, rss_after_mb=rss_of(gut.proc.pid),
                rss_peak_mb=peak, under_target=peak < RSS_TARGET_MB, codes=codes)


def run_generator_stage(work_dir: str, args: Any) -> Dict[str, Any]:
    """Run the generator stage with ``hoigpt bench stress``'s arguments; return the figures."""
    gut = GeneratorUnderTest(work_dir, os.path.abspath(args.source), args.memory_limit_mb,
                             {"queue_length": str(max(64, args.burst + 1))})
    figures: Dict[str, Any] = {"domain": gut.domain}
    try:
        figures["malformed"] = run_malformed_generate(
            gut, args.generator_malformed, args.huge_triangles, args.timeout)
        figures["burst"] = run_generate_burst(gut, args.burst, 30.0 + 10.0 * args.burst)
        figures["memory"] = run_generate_memory(gut, args.generator_goals, args.timeout)
        figures["alive_at_end"] = gut.alive
    finally:
        figures["exit_code"] = gut.close()
    m, b, r = figures["malformed"], figures["burst"], figures["memory"]
    figures["ok"] = (not m["bad"] and m["after_ok"] and b["lost"] == 0
                     and b["codes"] == {"SUCCEEDED/SUCCESS": b["sent"]} and r["under_target"]
                     and figures["exit_code"] == 0)
    return figures


def _codes(counter: Dict[str, int]) -> str:
    return ", ".join(f"{k} x{v}" for k, v in sorted(counter.items(), key=lambda kv: -kv[1]))


def print_generator_report(figures: Dict[str, Any], out=sys.stdout) -> None:
    """Print the generator stage's figures."""
    w = out.write
    m, b, r = figures["malformed"], figures["burst"], figures["memory"]
    w(f"generator (domain {figures['domain']}): {m['count']} malformed goals: "
      f"{_codes(m['codes'])}; {len(m['bad'])} INTERNAL_ERROR, unanswered or accepted\n")
    for line in m["bad"][:20]:
        w(f"  {line}\n")
    w(f"generator valid goal afterwards: {m['after']}\n")
    w(f"generator burst: {b['sent']} goals at once, lost {b['lost']}, slowest "
      f"{b['slowest_s']:.1f} s; {_codes(b['codes'])}\n")
    w(f"generator memory over {r['goals']} goals: {r['rss_before_mb']:.0f} -> "
      f"{r['rss_after_mb']:.0f} MB, peak {r['rss_peak_mb']:.0f} MB (target < "
      f"{RSS_TARGET_MB:.0f} MB: {'met' if r['under_target'] else 'MISSED'}); "
      f"{_codes(r['codes'])}\n")
    w(f"generator alive at the end: {figures.get('alive_at_end')}, exit code after "
      f"SIGINT: {figures.get('exit_code')}\n")


def add_arguments(parser: Any) -> None:
    """Add the generator stage's options to ``hoigpt bench stress``."""
    parser.add_argument("--generator-malformed", type=int, default=200,
                        help="malformed generate_hoi goals (stage generator)")
    parser.add_argument("--generator-goals", type=int, default=100,
                        help="goals in a row for the generator's memory figure")
    parser.add_argument("--huge-triangles", type=int, default=200001,
                        help="triangles of the oversized mesh (over max_mesh_triangles; "
                        "10^7 takes minutes to build in Python)")


__all__ = ["malformed_generate_goals", "GeneratorUnderTest", "run_generator_stage",
           "run_malformed_generate", "run_generate_burst", "run_generate_memory",
           "print_generator_report", "add_arguments"]
