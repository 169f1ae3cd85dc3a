"""The language stage of ``hoigpt bench stress`` (``--stages language``).

The generator's ``complete_hoi`` and ``caption_hoi`` and the captioner node (its
``caption_hoi`` and its ``observed_frames`` stream) under malformed input:

* every edit of the planner's malformed-goal catalogue that changes the *sequence*
  (frames, frame rate, numbers, sequence strings, object spec JSON, object ids;
  :func:`~.stress_cases.malformed_goals`)
  applied to a ``complete_hoi`` goal's ``partial`` and to a ``caption_hoi`` request's
  ``sequence``, plus each interface's own bad fields (completion mode, ``frame_known``,
  duration, text; ``num_captions``, ``sample``);
* ``--bad-frames`` malformed ``HOIFrame`` messages on the captioner's ``observed_frames``
  (NaN / infinite / huge positions, zero quaternions, wrong keypoint counts, time going
  back), which it must drop and count in its ``status``.

None may be answered INTERNAL_ERROR or left unanswered, each node stays up, and a valid
request afterwards succeeds. An accepted request is listed (it is not an error for
every edit: captions of a sequence are not read when captioning it).
"""

from __future__ import annotations

import collections
import copy
import os
import sys
import time
from typing import Any, Callable, Dict, List, Tuple

from .node_processes import start_process
from .stress import NodeUnderTest, answer_label
from .stress_cases import BIG, hovering_plan, malformed_goals

CAPTIONER_NODE = "hoigpt_captioner"
SEQUENCE_CLASSES = ("frames", "fps", "numbers", "strings", "json", "objects")
Edit = Callable[[Any], None]


class _Holder:
    """Gives the planner's goal edits (which act on ``goal.sequence``) another message.

    It has no other field, so an edit of one (robot hand, side, text) raises
    AttributeError.
    """

    __slots__ = ("sequence",)

    def __init__(self, sequence: Any) -> None:
        self.sequence = sequence


def _base_sequence() -> Any:
    from ..nodes.conversions import sequence_to_msg

    return sequence_to_msg(hovering_plan(30))


def sequence_edits(work_dir: str) -> List[Tuple[str, Edit]]:
    """(label, edit of an ``HOISequence`` message) from the planner's catalogue.

    The edits that touch other goal fields (robot hand, side, object) do not apply to a
    sequence and are left out (tried on a holder: they raise AttributeError).
    """
    base = _base_sequence()
    out = []
    for cls, label, edit in malformed_goals(work_dir):
        if cls not in SEQUENCE_CLASSES:
            continue
        try:
            edit(_Holder(copy.deepcopy(base)))
        except AttributeError:
            continue
        out.append((f"{cls}: {label}", lambda msg, e=edit: _apply(e, msg)))
    return out


def _apply(edit: Edit, msg: Any) -> None:
    """Apply a goal edit to ``msg`` in place (an edit may replace the whole sequence)."""
    holder = _Holder(msg)
    edit(holder)
    if holder.sequence is not msg:
        for name in msg.get_fields_and_field_types():
            setattr(msg, name, getattr(holder.sequence, name))


def _complete_field_cases() -> List[Tuple[str, Dict[str, Any]]]:
    nan, inf = float("nan"), float("inf")
    cases: List[Tuple[str, Dict[str, Any]]] = [
        (f"mode {m}", {"mode": m}) for m in (3, 7, 255)]
    cases += [(f"duration {d:g}", {"duration": d}) for d in (nan, inf, -inf, -1.0, 1e9)]
    cases += [("1 MiB text", {"text": "t" * BIG}),
              ("control characters in text", {"text": "\x1b[2J\x00" * 50}),
              ("frame_known too short", {"mode": 1, "frame_known": [True] * 3}),
              ("frame_known too long", {"mode": 1, "frame_known": [True] * 31}),
              ("frame_known nothing known", {"mode": 1, "frame_known": [False] * 30})]
    return cases


def _caption_field_cases() -> List[Tuple[str, Dict[str, Any]]]:
    return [("num_captions 2", {"num_captions": 2}),
            ("num_captions 1000", {"num_captions": 1000}),
            ("num_captions 2^32-1", {"num_captions": 2 ** 32 - 1}),
            ("sample true", {"sample": True})]


def _tally(codes: collections.Counter, bad: List[str], accepted: List[str], label: str,
           answer: Any) -> None:
    codes[answer_label(answer)] += 1
    if answer.error_code == 99 or answer.status in ("TIMEOUT", "UNAVAILABLE"):
        bad.append(f"{label}: {answer_label(answer)} {answer.error_message[:120]}")
    elif answer.ok:
        accepted.append(label)


def run_malformed_complete(gut: NodeUnderTest, work_dir: str, timeout: float
                           ) -> Dict[str, Any]:
    """Malformed ``complete_hoi`` goals, one at a time."""
    from hoigpt_msgs.action import CompleteHOI

    codes: collections.Counter = collections.Counter()
    bad: List[str] = []
    accepted: List[str] = []
    for label, edit in sequence_edits(work_dir):
        partial = _base_sequence()
        edit(partial)
        goal = CompleteHOI.Goal(partial=partial, mode=CompleteHOI.Goal.MODE_PREDICT)
        _tally(codes, bad, accepted, label, gut.client.complete(goal=goal, timeout=timeout))
    for label, fields in _complete_field_cases():
        goal = CompleteHOI.Goal(partial=_base_sequence(), mode=CompleteHOI.Goal.MODE_PREDICT)
        for key, value in fields.items():
            setattr(goal, key, value)
        _tally(codes, bad, accepted, label, gut.client.complete(goal=goal, timeout=timeout))
    return dict(count=sum(codes.values()), codes=codes, bad=bad, accepted=accepted)


def run_malformed_caption(gut: NodeUnderTest, work_dir: str, timeout: float
                          ) -> Dict[str, Any]:
    """Malformed ``caption_hoi`` requests to the node ``gut`` talks to."""
    from hoigpt_msgs.srv import CaptionHOI

    codes: collections.Counter = collections.Counter()
    bad: List[str] = []
    accepted: List[str] = []
    for label, edit in sequence_edits(work_dir):
        sequence = _base_sequence()
        edit(sequence)
        answer = gut.client.caption(request=CaptionHOI.Request(sequence=sequence),
                                    timeout=timeout)
        _tally(codes, bad, accepted, label, answer)
    for label, fields in _caption_field_cases():
        request = CaptionHOI.Request(sequence=_base_sequence(), **fields)
        _tally(codes, bad, accepted, label, gut.client.caption(request=request,
                                                               timeout=timeout))
    return dict(count=sum(codes.values()), codes=codes, bad=bad, accepted=accepted)


def bad_frames(count: int) -> List[Tuple[str, Any]]:
    """``count`` (label, malformed ``HOIFrame``) pairs, cycling through the kinds."""
    from ..nodes.conversions import sequence_to_msg

    good = sequence_to_msg(hovering_plan(2)).frames[0]
    nan, inf = float("nan"), float("inf")

    def frame(edit: Callable[[Any], None]) -> Any:
        out = copy.deepcopy(good)
        edit(out)
        return out

    def point(x: float) -> Any:
        from geometry_msgs.msg import Point
        return Point(x=x, y=0.0, z=0.0)
    kinds: List[Tuple[str, Callable[[Any], None]]] = [
        ("wrist x NaN", lambda f: setattr(f.right.wrist.position, "x", nan)),
        ("wrist z inf", lambda f: setattr(f.right.wrist.position, "z", inf)),
        ("wrist y 1e30", lambda f: setattr(f.left.wrist.position, "y", 1e30)),
        ("object x -inf", lambda f: setattr(f.object.pose.position, "x", -inf)),
        ("zero quaternion", lambda f: [setattr(f.right.wrist.orientation, a, 0.0)
                                       for a in "xyzw"]),
        ("finger NaN", lambda f: f.right.finger_axis_angle.__setitem__(4, nan)),
        ("5 keypoints", lambda f: setattr(f.right, "keypoints", [point(0.0)] * 5)),
        ("21 keypoints, one NaN", lambda f: setattr(
            f.left, "keypoints", [point(0.01 * k) for k in range(20)] + [point(nan)])),
        ("scale -1", lambda f: setattr(f.right, "scale", -1.0)),
        ("articulation NaN", lambda f: setattr(f.object, "articulation", nan)),
    ]
    return [(kinds[k % len(kinds)][0], frame(kinds[k % len(kinds)][1]))
            for k in range(count)]


class CaptionerUnderTest(NodeUnderTest):
    """A captioner node process and a client on the same private domain."""

    def start(self, timeout: float = 180.0) -> float:
        """Start the captioner; returns the seconds until its status said ready."""
        from hoigpt_msgs.msg import HOIFrame

        self.log = os.path.join(self.work_dir, "captioner.log")
        args = ["-m", "hoigpt_ros.nodes.captioner_node", "--ros-args"]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={value}"]
        began = time.monotonic()
        self.client.status = {}
        self.proc = start_process(args, self.domain, self.log, self.source,
                                  self.memory_limit_mb)
        self.frames_pub = self.node.create_publisher(HOIFrame, "observed_frames", 1000)
        if not self.client.spin_until(lambda: self.status.get("state") == "ready", timeout):
            raise RuntimeError("the captioner did not start:\n" + self.log_tail())
        return time.monotonic() - began

    @property
    def status(self) -> Dict[str, Any]:
        """Return the captioner's latest state announcement, found by its node name."""
        for name, data in self.client.statuses.items():
            if name.rsplit("/", 1)[-1] == CAPTIONER_NODE:
                return data
        return {}


def run_bad_frames(cut: CaptionerUnderTest, count: int) -> Dict[str, Any]:
    """Publish ``count`` malformed frames; the status must count every one as rejected."""
    before = int(cut.status.get("rejected_frames", 0))
    kinds: collections.Counter = collections.Counter()
    cut.client.spin_until(lambda: cut.node.count_subscribers("observed_frames") > 0, 10.0)
    for label, msg in bad_frames(count):
        cut.frames_pub.publish(msg)
        kinds[label] += 1
        cut.client.spin_until(lambda: False, 0.002)
    counted = cut.client.spin_until(
        lambda: int(cut.status.get("rejected_frames", 0)) - before >= count, 30.0)
    rejected = int(cut.status.get("rejected_frames", 0)) - before
    return dict(sent=count, rejected=rejected, all_counted=counted, kinds=kinds,
                last=str(cut.status.get("last_rejection", ""))[:120])


def _valid_caption(gut: NodeUnderTest, timeout: float) -> Any:
    from ..data import procedural

    return gut.client.caption(procedural.generate_sequence(9), timeout=timeout)


def run_language_stage(work_dir: str, args: Any) -> Dict[str, Any]:
    """Run the language stage with ``hoigpt bench stress``'s arguments; return the figures."""
    from .stress_generator import GeneratorUnderTest

    figures: Dict[str, Any] = {}
    gut = GeneratorUnderTest(work_dir, os.path.abspath(args.source), args.memory_limit_mb)
    try:
        figures["complete"] = run_malformed_complete(gut, work_dir, args.timeout)
        figures["generator_caption"] = run_malformed_caption(gut, work_dir, args.timeout)
        after = _valid_caption(gut, args.timeout)
        figures["generator_after"] = f"{answer_label(after)} in {after.answer_s:.2f} s"
        figures["generator_ok"] = after.ok and gut.alive
    finally:
        figures["generator_exit_code"] = gut.close()
    cut = CaptionerUnderTest(work_dir, os.path.abspath(args.source), args.memory_limit_mb,
                             {"object_id": "can"})
    try:
        figures["frames"] = run_bad_frames(cut, args.bad_frames)
        figures["captioner_caption"] = run_malformed_caption(cut, work_dir, args.timeout)
        after = _valid_caption(cut, args.timeout)
        figures["captioner_after"] = f"{answer_label(after)} in {after.answer_s:.2f} s"
        figures["captioner_ok"] = after.ok and cut.alive
    finally:
        figures["captioner_exit_code"] = cut.close()
    parts = ("complete", "generator_caption", "captioner_caption")
    figures["ok"] = (all(not figures[p]["bad"] for p in parts) and figures["generator_ok"]
                     and figures["captioner_ok"] and figures["frames"]["all_counted"]
                     and figures["generator_exit_code"] == 0
                     and figures["captioner_exit_code"] == 0)
    return figures


def _codes(counter: Dict[str, int]) -> str:
    return ", ".join(f"{k} x{v}" for k, v in sorted(counter.items(), key=lambda kv: -kv[1]))


def print_language_report(figures: Dict[str, Any], out=sys.stdout) -> None:
    """Print the language stage's figures."""
    w = out.write
    for part, name in (("complete", "generator complete_hoi"),
                       ("generator_caption", "generator caption_hoi"),
                       ("captioner_caption", "captioner caption_hoi")):
        r = figures[part]
        w(f"{name}: {r['count']} malformed: {_codes(r['codes'])}; {len(r['bad'])} "
          f"INTERNAL_ERROR or unanswered; accepted {len(r['accepted'])}"
          + (f" ({', '.join(r['accepted'][:4])})" if r["accepted"] else "") + "\n")
        for line in r["bad"][:10]:
            w(f"  {line}\n")
    f = figures["frames"]
    w(f"captioner observed_frames: {f['sent']} malformed frames, {f['rejected']} counted "
      f"rejected in its status ({'all' if f['all_counted'] else 'NOT all'}); last: "
      f"{f['last']}\n")
    w(f"valid caption afterwards: generator {figures['generator_after']}, captioner "
      f"{figures['captioner_after']}; exit codes after SIGINT: generator "
      f"{figures['generator_exit_code']}, captioner {figures['captioner_exit_code']}\n")


def add_arguments(parser: Any) -> None:
    """Add the language stage's options to ``hoigpt bench stress``."""
    parser.add_argument("--bad-frames", type=int, default=200,
                        help="malformed HOIFrames published to the captioner (stage language)")


__all__ = ["sequence_edits", "bad_frames", "run_language_stage", "print_language_report",
           "add_arguments", "CaptionerUnderTest"]
