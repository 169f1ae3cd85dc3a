"""``hoigpt bench serve``: the serving targets of language -> verified trajectory.

Two figures, each printed beside its baseline in one run:

* **gate pass rate** (``--stage passrate``): for each of ``--prompts`` paraphrase prompts
  (``config/lm/paraphrases.yaml``: wording unlike the training captions) the planner's
  search, in process — sample with seed ``k`` (k = 0 .. ``--samples`` - 1), retarget
  to ``--hand``, the MuJoCo gate — recording the first sample that passes. The baseline
  is a single sample (k = 0); the goal is >= 98% within 4. Each sample is the best of
  ``--candidates`` drawn (the planner's ``candidates``); with more than 1 the same
  search with plain samples (1 candidate) runs first and both rows are printed. Each
  released plan's sequence is also judged as ``hoigpt eval paraphrases`` judges one
  (``probe.motion_content``: the prompt's hands touch, its verbs show in the object's
  motion), so the rows say how many prompts got a plan that also does what they ask.
* **latency through ROS** (``--stage latency``): ``hoigpt serve --sim`` on a private
  domain, then ``--goals`` text goals for a ~10 s plan ("... for 10 seconds") through
  ``execute_hoi`` (published, not dry), timed from sending to the result, with each
  stage's share from the feedback's arrival times. The baseline is the same request
  answered by the in-process runtime (generate + plan, no ROS).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any, Dict, List

EXIT_OK = 0


def _items(path: str, count: int) -> List[Dict[str, Any]]:
    from .language import load_paraphrases

    return load_paraphrases(path)[:count]


def _side(hands: List[str]) -> str:
    wanted = set(hands)
    return "both" if wanted == {"left", "right"} or "both" in wanted else next(iter(wanted))


def gate_pass_rate(runtime: Any, items: List[Dict[str, Any]], samples: int, hand: str,
                   progress: bool = True, candidates: int = 1) -> Dict[str, Any]:
    """Run the planner's sample search on each prompt: index of the first pass (or None).

    Samples are screened as the planner screens them (``screen_unsupported_s``'s default);
    ``screened`` counts those refused before retargeting; ``right`` the prompts whose
    first released plan the paraphrase judge passes.
    """
    from ..core import objects
    from ..core.progress import progress_bar
    from ..models.lm.probe import motion_content
    from ..nodes.plan_params import PARAMETERS

    screen_s = float(PARAMETERS["screen_unsupported_s"].default)
    report_only = bool(PARAMETERS["report_only_replays"].default)
    firsts: List[Any] = []
    seconds: List[float] = []
    screened = right = 0
    for item in progress_bar(items, desc="prompts", unit="prompt", enabled=progress):
        first = None
        for k in range(samples):
            start = time.perf_counter()
            seq = runtime.generate(item["prompt"], object_id=item["object"], seed=k,
                                   candidates=candidates)[0]
            outcome = runtime.plan(seq, hand, _side(item["hands"]), screen_s=screen_s,
                                   report_only=report_only)
            seconds.append(time.perf_counter() - start)
            screened += bool(outcome.report is not None and "screen" in outcome.report.metrics)
            if outcome.released:
                first = k
                right += bool(motion_content(seq, objects.get_object(item["object"]),
                                             item["verbs"], item["hands"])["passed"])
                break
        firsts.append(first)
    n = max(1, len(items))
    return dict(prompts=len(items), samples=samples, hand=hand, candidates=candidates,
                single=sum(f == 0 for f in firsts) / n,
                within=sum(f is not None for f in firsts) / n, right=right / n,
                screened=screened, drawn=len(seconds), firsts=firsts,
                seconds_per_sample=statistics.mean(seconds) if seconds else 0)


def _in_process_latency(runtime: Any, text: str, hand: str, goals: int) -> List[float]:
    """One sample per goal with the planner's defaults (candidates, screen, replays)."""
    from ..nodes.plan_params import PARAMETERS

    times = []
    for k in range(goals):
        start = time.perf_counter()
        seq = runtime.generate(text, object_id="mug", seed=k,
                               candidates=int(PARAMETERS["candidates"].default))[0]
        runtime.plan(seq, hand, "right",
                     screen_s=float(PARAMETERS["screen_unsupported_s"].default),
                     report_only=bool(PARAMETERS["report_only_replays"].default))
        times.append(time.perf_counter() - start)
    return times


class _StageClock:
    """Feedback callback: seconds spent in each stage (from the feedback's arrival times)."""

    def __init__(self) -> None:
        self.start = time.monotonic()
        self.last = ("", self.start)
        self.spent: Dict[str, float] = {}

    def __call__(self, feedback: Any) -> None:
        """Close the running stage; ``feedback.stage`` starts now."""
        self.switch(feedback.stage)

    def switch(self, stage: str) -> None:
        """Add the time since the last switch to the running stage; start ``stage``."""
        now = time.monotonic()
        name, since = self.last
        if name:
            self.spent[name] = self.spent.get(name, 0.0) + now - since
        self.last = (stage, now)


def ros_latency(text: str, hand: str, goals: int) -> Dict[str, Any]:
    """Serve ``--sim`` on a private domain; time ``goals`` published text goals."""
    import os

    from ..nodes.bringup import parse_arguments
    from .plan import Connection
    from .serve import Bringup
    from .node_processes import DomainClaim

    claim = DomainClaim()
    os.environ["ROS_DOMAIN_ID"] = str(claim.domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bringup = Bringup(parse_arguments([f"hand:={hand}", "rate_factor:=4.0"]), sim=True,
                      respawn=False, grace_s=15.0)
    times: List[float] = []
    stages: Dict[str, float] = {}
    codes: List[str] = []
    try:
        if not bringup.start():
            raise RuntimeError(f"the bring-up did not become ready: {bringup.watch.states}")
        connection = Connection(claim.domain, "hoigpt_bench_serve")
        try:
            client = connection.client
            client.wait_until_ready(60.0)
            for k in range(goals):
                clock = _StageClock()
                goal = client.make_goal(text=text, object_id="mug", robot_hand=hand,
                                        side="right", seed=k)
                answer = client.execute(goal, feedback_callback=clock, timeout=300.0)
                clock.switch("")  # the last stage ends with the answer
                times.append(answer.answer_s)
                codes.append(answer.code_name)
                for name, spent in clock.spent.items():
                    stages[name] = stages.get(name, 0.0) + spent
        finally:
            connection.close()
    finally:
        bringup.shutdown()
        claim.release()
    return dict(times=times, stages=stages, codes=codes)


def _bench_serve(args: argparse.Namespace) -> int:
    from ..runtime.facade import Runtime

    runtime = Runtime(args.model)
    stages = args.stage.split(",")
    if "passrate" in stages:
        items = _items(args.paraphrases, args.prompts)
        for candidates in sorted({1, args.candidates}):
            r = gate_pass_rate(runtime, items, args.samples, args.hand, not args.no_progress,
                               candidates)
            print(f"gate pass rate, {r['prompts']} paraphrase prompts, {r['hand']}, "
                  f"{candidates} candidate(s) per sample: single sample "
                  f"{100 * r['single']:.1f}% | up to {r['samples']} samples "
                  f"{100 * r['within']:.1f}% (goal >= 98%); {r['seconds_per_sample']:.2f} s "
                  f"per sample (generate + retarget + gate); {r['screened']} of {r['drawn']} "
                  "samples screened before retargeting; released and judged to do what "
                  f"the prompt says: {100 * r['right']:.1f}%", flush=True)
    if "latency" in stages:
        text = args.text
        base = _in_process_latency(runtime, text, args.hand, args.goals)
        r = ros_latency(text, args.hand, args.goals)
        total = sum(r["stages"].values()) or 1.0
        ros_median, base_median = statistics.median(r["times"]), statistics.median(base)
        print(f"language -> trajectory, {args.goals} goals {text!r}: through ROS median "
              f"{ros_median:.2f} s | in process (no ROS) {base_median:.2f} s | ratio "
              f"{ros_median / base_median:.2f} (target < 4 s, goal 2 s); answers: "
              + ", ".join(sorted(set(r["codes"]))))
        shares = (f"{name} {100 * spent / total:.0f}%" for name, spent in r["stages"].items())
        print("stage shares: " + ", ".join(shares))
    return EXIT_OK


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench serve``."""
    from ..nodes.plan_params import PARAMETERS

    p = bench_subparsers.add_parser(
        "serve", help="gate pass rate single vs several samples; language -> trajectory "
        "latency through ROS", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--stage", default="passrate,latency",
                   help="comma list of passrate, latency (default both)")
    p.add_argument("--prompts", type=int, default=100, help="paraphrase prompts (default 100)")
    p.add_argument("--samples", type=int, default=4, help="samples per prompt (default 4)")
    p.add_argument("--candidates", type=int, default=int(PARAMETERS["candidates"].default),
                   help="candidates drawn per sample (default the planner's candidates)")
    p.add_argument("--paraphrases", default="", help="paraphrase YAML (default the shipped)")
    p.add_argument("--hand", default="allegro", help="robot hand (default allegro)")
    p.add_argument("--goals", type=int, default=5, help="timed goals (default 5)")
    p.add_argument("--text", default="Pick up the mug with your right hand and put it back "
                   "down, for 10 seconds.", help="prompt of the timed goals")
    p.add_argument("--model", default=None, help="model directory (default: embedded)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_bench_serve)
