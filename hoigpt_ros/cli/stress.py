"""``hoigpt bench stress``: the plan node under malformed goals, bursts, cancels and load.

Starts a plan node as its own process on a private ROS domain (localhost discovery) and
drives it with :class:`hoigpt_ros.client.HOIClient`:

* every class of :func:`malformed_goals` (>= 200 goals: frames, frame rate, numbers,
  strings, files, JSON, objects, hands): per class the count, the answers (status and
  error code) and the slowest answer; a goal without an answer within ``--timeout``
  restarts the node (counted);
* a valid goal afterwards;
* a burst of ``--burst`` goals sent at once: answered, in order, lost; while they queue a
  ``list_objects`` call, a cancel and a new goal, each timed;
* the node's resident memory over ``--sequential`` goals in a row;
* a simulated hand following a published plan, killed mid-trajectory and restarted
  ``--restarts`` times: the planner's answers meanwhile and the seconds until the new
  hand process publishes its first joint state.

``--source DIR`` starts the node from another source tree (e.g. ``git archive`` of an
older commit) to compare; the client falls back to a node without a status topic.
"""

from __future__ import annotations

import argparse
import collections
import fcntl
import json
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

EXIT_OK, EXIT_FAIL = 0, 1
DOMAIN_IDS = range(1, 102)  # ROS domain ids usable on Linux without port clashes
LOCK_DIR = os.path.join(tempfile.gettempdir(), "hoigpt_ros_domains")
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIG = 1 << 20  # a 1 MiB string
SIM_HAND_ARGS = ["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args", "-p", "hand:=allegro",
                 "-p", "side:=right", "-p", "rate_factor:=2.0"]
SIM_HAND_BACK_S = 5.0  # the reliability target: the hand back within this after a restart


# ------------------------------------------------------------------- domains
class DomainClaim:
    """A ROS domain id held for this process (a lock file), so parallel runs never share one."""

    def __init__(self, seed: Optional[int] = None) -> None:
        self.domain, self._fh = -1, None
        os.makedirs(LOCK_DIR, exist_ok=True)
        ids = list(DOMAIN_IDS)
        random.Random(seed if seed is not None else os.getpid() ^ time.time_ns()).shuffle(ids)
        for domain in ids:
            fh = open(os.path.join(LOCK_DIR, f"{domain}.lock"), "w")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            self.domain, self._fh = domain, fh
            return
        raise RuntimeError("every ROS domain id is claimed by another process")

    def release(self) -> None:
        """Give the id back."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def ros_env(domain_id: int, source: str = REPO) -> dict:
    """Return the environment of a node process on ``domain_id`` (loopback discovery only)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = source + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_process(args: List[str], domain_id: int, log_path: str, source: str = REPO,
                  memory_limit_mb: float = 0.0) -> subprocess.Popen:
    """Start ``python args...`` on ``domain_id``; output to ``log_path``.

    ``memory_limit_mb`` > 0 caps the process's address space (a runaway goal then fails
    instead of taking the machine).
    """
    def limit() -> None:
        if memory_limit_mb > 0:
            size = int(memory_limit_mb * 1e6)
            resource.setrlimit(resource.RLIMIT_AS, (size, size))

    log = open(log_path, "a")
    return subprocess.Popen([sys.executable] + args, env=ros_env(domain_id, source),
                            stdout=log, stderr=subprocess.STDOUT, cwd=source,
                            preexec_fn=limit)


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, then SIGKILL after ``timeout``; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def rss_of(pid: int) -> float:
    """Resident memory of process ``pid`` (MB), 0 when unknown."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1e3
    except OSError:
        pass
    return 0.0


# --------------------------------------------------------------------- plans
def hovering_plan(frames: int = 30):
    """Make a plan that touches nothing: the box rests, the right hand hovers 25 cm up."""
    from ..core.sequence import rest_sequence

    seq = rest_sequence(frames, object_id="box")
    seq.right[:, 0:3] = [0.0, -0.05, 0.25]
    seq.right[:, 0] += np.linspace(0.0, 0.03, frames)
    seq.left[:, 0:3] = [0.0, 0.4, 0.25]
    return seq


def plan_through_table(frames: int = 30):
    """Make the right hand sweep down through the table and the box (the gate refuses it)."""
    from ..core import rotations as rot

    seq = hovering_plan(frames)
    seq.right[:, 0:3] = np.stack([np.full(frames, -0.05), np.zeros(frames),
                                  np.linspace(0.15, -0.05, frames)], axis=1)
    seq.right[:, 3:9] = rot.matrix_to_rotation_6d(rot.axis_angle_to_matrix(
        np.array([0.0, np.pi / 2, 0.0])))
    return seq


def valid_goal(frames: int = 10, dry_run: bool = True):
    """Make a small goal that the gate passes (hovering hand, the allegro hand, right side)."""
    from hoigpt_msgs.action import ExecuteHOI

    from ..nodes.conversions import sequence_to_msg

    return ExecuteHOI.Goal(robot_hand="allegro", side="right", dry_run=dry_run,
                           sequence=sequence_to_msg(hovering_plan(frames)))


# ------------------------------------------------------------ malformed goals
Edit = Callable[[Any], None]


def _frame_field(attr: str, value: Any, frame: int = -1) -> Edit:
    def edit(goal: Any) -> None:
        target = goal.sequence.frames[frame]
        *path, last = attr.split(".")
        for part in path:
            target = getattr(target, part)
        setattr(target, last, value)
    return edit


def _set(path: str, value: Any) -> Edit:
    def edit(goal: Any) -> None:
        target = goal
        *parts, last = path.split(".")
        for part in parts:
            target = getattr(target, part)
        setattr(target, last, value)
    return edit


def _frames(count: int) -> Edit:
    def edit(goal: Any) -> None:
        frames = list(goal.sequence.frames)
        if count <= len(frames):
            goal.sequence.frames = frames[:count]
            return
        from ..nodes.conversions import sequence_to_msg

        goal.sequence = sequence_to_msg(hovering_plan(count))
    return edit


def _spec(text: str) -> Edit:
    return _set("sequence.object_spec_json", text)


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def _time_from_start(sec: int, frame: int = -1) -> Edit:
    from builtin_interfaces.msg import Duration

    return _frame_field("time_from_start", Duration(sec=sec, nanosec=0), frame)


def _keypoints(count: int) -> Edit:
    from geometry_msgs.msg import Point

    return _frame_field("right.keypoints", [Point() for _ in range(count)], 0)


def _scale_edit(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.object.object_id = "box"
        goal.object.scale = value
    return edit


def _mesh_object(goal: Any) -> None:
    from geometry_msgs.msg import Point
    from shape_msgs.msg import MeshTriangle

    goal.object.mesh.vertices = [Point(x=0.0), Point(x=1.0), Point(y=1.0)]
    goal.object.mesh.triangles = [MeshTriangle(vertex_indices=[0, 1, 2])]


def _no_frames_no_text(goal: Any) -> None:
    goal.sequence.frames = []
    goal.text = ""


def _big_text_no_frames(goal: Any) -> None:
    goal.sequence.frames = []
    goal.text = "x" * BIG


def _file_cases(work_dir: str) -> List[Tuple[str, str]]:
    """Hand YAML / mesh names a hostile client might send (files made in ``work_dir``)."""
    binary = os.path.join(work_dir, "binary.yaml")
    with open(binary, "wb") as fh:
        fh.write(bytes(range(256)) * 64)
    listing = os.path.join(work_dir, "list.yaml")
    with open(listing, "w") as fh:
        fh.write("- 1\n- 2\n")
    deep = os.path.join(work_dir, "deep.yaml")
    with open(deep, "w") as fh:
        fh.write("[" * 5000 + "]" * 5000 + "\n")
    escape = os.path.join(work_dir, "escape.yaml")
    with open(escape, "w") as fh:
        fh.write("name: escape\nurdf: /etc/passwd\nbase_link: a\nfingertips: [a]\n"
                 "keypoint_links: {index_tip: a}\n")
    missing_urdf = os.path.join(work_dir, "missing_urdf.yaml")
    with open(missing_urdf, "w") as fh:
        fh.write("name: m\nurdf: {right: nothere.urdf, left: nothere.urdf}\nbase_link: a\n"
                 "fingertips: [a]\nkeypoint_links: {index_tip: a}\n")
    mesh = os.path.join(work_dir, "flat.obj")
    with open(mesh, "w") as fh:
        fh.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    link = os.path.join(work_dir, "link.yaml")
    if not os.path.lexists(link):
        os.symlink("/etc/passwd", link)
    hands = ["/etc/shadow", "/etc/passwd", "/nonexistent/hand.yaml", "/dev/zero",
             "/proc/self/environ", "../../../../../etc/hostname", "~/.bashrc",
             "/etc/hosts.yaml", binary, listing, deep, escape, missing_urdf, link, "/", "/tmp",
             "a" * 300 + ".yaml", "package://other_pkg/x.yaml",
             "package://hoigpt_ros/../../etc/passwd"]
    meshes = ["/etc/passwd", "/nonexistent.obj", "/dev/zero", mesh, binary,
              "/proc/self/cmdline", os.path.join(work_dir, "..", "x.obj")]
    return [(h, "robot_hand") for h in hands] + [
        (json.dumps({"kind": "mesh", "object_id": "m", "path": p}), "mesh") for p in meshes]


def malformed_goals(work_dir: str) -> List[Tuple[str, str, Edit]]:
    """(class, label, edit of a valid goal) for every bad input the node must refuse."""
    nan, inf = float("nan"), float("inf")
    cases: List[Tuple[str, str, Edit]] = []

    def add(cls: str, label: str, edit: Edit) -> None:
        cases.append((cls, label, edit))

    # frames
    add("frames", "no frames, no text", _no_frames_no_text)
    add("frames", "one frame", _frames(1))
    add("frames", "max_frames + 1", _frames(1801))
    add("frames", "5000 frames", _frames(5000))
    for count in (1, 5, 22, 100):
        add("frames", f"{count} keypoints", _keypoints(count))
    for sec in (-5, 10 ** 6, 2 ** 31 - 1):
        add("frames", f"last time_from_start {sec} s", _time_from_start(sec))
    add("frames", "time_from_start repeated", _time_from_start(0, 1))
    # frame rate
    for fps in (0.0, -1.0, -30.0, nan, inf, -inf, 1e-9, 1e-4, 0.001, 0.01, 0.5, 1e4, 1e6,
                3.4e38, 1e-45):
        add("fps", f"fps {fps:g}", _set("sequence.fps", fps))
    # numbers in frames
    attrs = ("right.wrist.position.x", "right.wrist.position.z", "left.wrist.position.y",
             "right.wrist.orientation.w", "left.wrist.orientation.x",
             "object.pose.position.y", "object.pose.position.z", "object.pose.orientation.x",
             "object.articulation", "right.scale", "left.scale")
    for value in (nan, inf, -inf, 1e30, -1e30, 3.4e38):
        for attr in attrs:
            add("numbers", f"{attr} = {value:g}", _frame_field(attr, value, 0))
    for attr in attrs:
        add("numbers", f"frame 5 {attr} = nan", _frame_field(attr, nan, 5))
    for value in (-1.0, 1e-30, 100.0):
        add("numbers", f"right.scale = {value:g}", _frame_field("right.scale", value, 0))
    add("numbers", "zero quaternion", _zero_quaternion)
    add("numbers", "finger axis-angle NaN", _finger_value(nan))
    add("numbers", "finger axis-angle inf", _finger_value(inf))
    add("numbers", "shape NaN", _shape_value(nan))
    add("numbers", "shape 1e30", _shape_value(1e30))
    for value in (nan, inf, -1.0, 1e30, 100.0, 0.01):
        add("numbers", f"object.scale = {value:g}", _scale_edit(value))
    # strings
    for path in ("robot_hand", "side", "object.object_id", "sequence.object_id",
                 "sequence.header.frame_id"):
        add("strings", f"1 MiB {path}", _set(path, "x" * BIG))
        add("strings", f"control characters in {path}", _set(path, "\x1b[2J\x00\n" * 40))
    add("strings", "1 MiB text without frames", _big_text_no_frames)
    add("strings", "1 MiB caption", _set("sequence.captions", ["c" * BIG]))
    add("strings", "10000 captions", _set("sequence.captions", ["c"] * 10000))
    add("strings", "1 MiB object_spec_json", _spec(" " * BIG + "{}"))
    for side in ("middle", "RIGHT", " right", "left,right", "\u202eright"):
        add("strings", f"side {side!r}", _set("side", side))
    # files
    for name, kind in _file_cases(work_dir):
        if kind == "robot_hand":
            add("files", f"robot_hand {name[:40]}", _set("robot_hand", name))
        else:
            add("files", f"mesh spec {json.loads(name)['path'][-30:]}", _spec(name))
    # JSON specs
    specs = ["{", "[1, 2", "nul", "NaN", "[]", "3", '"box"', "null", "{}", '{"kind": 5}',
             '{"kind": "procedural"}', '{"kind": "procedural", "object_id": "unicorn"}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": NaN}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": Infinity}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": 1e300}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": "big"}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": [1, [2]]}}',
             '{"kind": "procedural", "object_id": "box", "params": {"nope": 1}}',
             '{"kind": "procedural", "object_id": "box", "params": [1]}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": -1}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": 0}}',
             '{"kind": "procedural", "object_id": "box", "params": {"size_x": true}}',
             '{"kind": "mesh"}', '{"kind": "mesh", "path": 5}',
             '{"kind": "mesh", "path": "x.obj", "scale": NaN}', '{"kind": "other"}',
             _nested(30), _nested(1000), _nested(100000),
             '{"a":' * 5000 + "1" + "}" * 5000, '"\\ud800"',
             json.dumps({"kind": "procedural", "object_id": "box",
                         "params": {f"p{i}": 1 for i in range(1000)}})]
    for text in specs:
        add("json", f"object_spec_json {text[:30]!r}", _spec(text))
    # objects
    for object_id in ("unicorn", "", "BOX", "box ", "../box"):
        if object_id:
            add("objects", f"object.object_id {object_id!r}",
                _set("object.object_id", object_id))
        add("objects", f"sequence.object_id {object_id!r} (no spec)",
            _set("sequence.object_id", object_id or "x" * 100))
    add("objects", "mesh in ObjectSpec", _mesh_object)
    # hands
    for hand in ("nohand", "ALLEGRO", "allegro ", "allegro.yaml", "shadow_right", "-1",
                 "allegro;rm -rf /", "%s%s%s", "{hand}"):
        add("hands", f"robot_hand {hand!r}", _set("robot_hand", hand))
    return cases


def _zero_quaternion(goal: Any) -> None:
    o = goal.sequence.frames[0].right.wrist.orientation
    o.x = o.y = o.z = o.w = 0.0


def _finger_value(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.sequence.frames[0].right.finger_axis_angle[3] = value
    return edit


def _shape_value(value: float) -> Edit:
    def edit(goal: Any) -> None:
        goal.sequence.frames[0].left.shape[0] = value
    return edit


# --------------------------------------------------------------------- runs
class NodeUnderTest:
    """A plan node process (restartable) and a client on the same private domain."""

    def __init__(self, work_dir: str, source: str = REPO, memory_limit_mb: float = 0.0,
                 parameters: Optional[Dict[str, str]] = None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from ..client import HOIClient

        self.claim = DomainClaim()
        self.domain, self.work_dir, self.source = self.claim.domain, work_dir, source
        self.memory_limit_mb = memory_limit_mb
        self.parameters = dict(parameters or {})
        self.log = os.path.join(work_dir, "plan_node.log")
        self.restarts = 0
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=self.domain)
        self.node = rclpy.create_node("hoigpt_stress", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = HOIClient(self.node, self.executor)
        self.proc: Optional[subprocess.Popen] = None
        self.start()

    def start(self, timeout: float = 120.0) -> float:
        """Start the node; returns the seconds until it was ready."""
        args = ["-m", "hoigpt_ros.nodes.plan_node"]
        if self.parameters:
            args.append("--ros-args")
            for key, value in self.parameters.items():
                args += ["-p", f"{key}:={value}"]
        os.environ["ROS_DOMAIN_ID"] = str(self.domain)
        start = time.monotonic()
        logged = self._ready_lines()
        self.proc = start_process(args, self.domain, self.log, self.source,
                                  self.memory_limit_mb)
        self.client.status = {}
        # A killed node's DDS participant outlives it for a while, so "the server is
        # there" can mean the dead one: wait for this process's own "ready" line too
        # (a node without a status topic announces nothing else).
        ready = self.client.spin_until(
            lambda: self._ready_lines() > logged or not self.alive, timeout) and self.alive
        ready = ready and self.client.wait_until_ready(timeout, require_status=False)
        self.client.spin_until(lambda: self.client.state in ("ready", ""), 2.0)
        if not ready:
            raise RuntimeError("the plan node did not start:\n" + self.log_tail())
        return time.monotonic() - start

    def _ready_lines(self) -> int:
        return self.log_tail(10 ** 8).count("]: ready (")

    def restart(self) -> None:
        """Kill the node (it is stuck) and start a fresh one."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(10)
        self.restarts += 1
        self.start()

    @property
    def alive(self) -> bool:
        """Whether the node process runs."""
        return self.proc is not None and self.proc.poll() is None

    @property
    def rss_mb(self) -> float:
        """The node's resident memory (MB)."""
        return rss_of(self.proc.pid) if self.alive else 0.0

    def log_tail(self, chars: int = 3000) -> str:
        """Return the end of the node's log."""
        try:
            with open(self.log, errors="replace") as fh:
                return fh.read()[-chars:]
        except OSError:
            return ""

    def close(self) -> int:
        """SIGINT the node, shut the client down; returns the node's exit code."""
        import rclpy

        code = stop_process(self.proc) if self.proc is not None else 0
        self.client.close()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.claim.release()
        return code


def answer_label(answer: Any) -> str:
    """``STATUS/CODE`` of an answer (``REJECTED/INVALID_INPUT``, ``TIMEOUT/NONE``...)."""
    return f"{answer.status}/{answer.code_name}"


def run_malformed(nut: NodeUnderTest, timeout: float, classes: Optional[List[str]] = None,
                  on_answer: Optional[Callable[[str, str, Any], None]] = None
                  ) -> Dict[str, Dict[str, Any]]:
    """Send every malformed goal (one at a time); per class: count, answers, slowest."""
    out: Dict[str, Dict[str, Any]] = {}
    for cls, label, edit in malformed_goals(nut.work_dir):
        if classes and cls not in classes:
            continue
        goal = valid_goal()
        edit(goal)
        answer = nut.client.execute(goal, timeout=timeout)
        entry = out.setdefault(cls, {"count": 0, "codes": collections.Counter(),
                                     "slowest_s": 0.0, "slowest": "", "internal": []})
        entry["count"] += 1
        entry["codes"][answer_label(answer)] += 1
        if answer.answer_s > entry["slowest_s"]:
            entry["slowest_s"], entry["slowest"] = answer.answer_s, label
        if answer.error_code == 99 or answer.status == "TIMEOUT":
            entry["internal"].append(f"{label}: {answer_label(answer)} "
                                     f"{answer.error_message[:120]}")
        if on_answer is not None:
            on_answer(cls, label, answer)
        if answer.status == "TIMEOUT" or not nut.alive:
            nut.restart()
    return out


def run_burst(nut: NodeUnderTest, count: int, timeout: float) -> Dict[str, Any]:
    """``count`` goals at once; meanwhile list_objects, a cancel and a new goal, timed."""
    client = nut.client
    flights = [client.send(valid_goal()) for _ in range(count)]
    start = time.monotonic()
    try:
        client.list_objects(timeout=30.0)
        list_s: Optional[float] = time.monotonic() - start
    except TimeoutError:
        list_s = None
    victim = flights[count // 2]
    cancel_s = client.cancel(victim, timeout=30.0)
    extra = client.send(valid_goal())
    client.spin_until(lambda: (client._advance(extra), extra.handle is not None
                               or extra.done)[1], 30.0)
    new_goal_s = extra.response_s
    answers = client.wait(flights + [extra], timeout)
    finished = [(f.sent_at + a.answer_s, i) for i, (f, a) in
                enumerate(zip(flights + [extra], answers)) if a.status == "SUCCEEDED"]
    order = [i for _, i in sorted(finished)]
    return dict(sent=count + 1, answered=sum(a.status != "TIMEOUT" for a in answers),
                lost=sum(a.status == "TIMEOUT" for a in answers),
                in_order=order == sorted(order),
                codes=collections.Counter(answer_label(a) for a in answers),
                canceled_goal=answer_label(answers[count // 2]),
                list_objects_s=list_s, cancel_s=cancel_s, new_goal_response_s=new_goal_s,
                slowest_s=max(a.answer_s for a in answers))


def run_sequential(nut: NodeUnderTest, count: int, timeout: float, warmup: int = 5
                   ) -> Dict[str, Any]:
    """``warmup`` then ``count`` valid goals in a row: the node's memory and time per goal."""
    client = nut.client
    for _ in range(warmup):
        client.execute(valid_goal(), timeout=timeout)
    before = nut.rss_mb
    start = time.monotonic()
    codes: collections.Counter = collections.Counter()
    for _ in range(count):
        codes[answer_label(client.execute(valid_goal(), timeout=timeout))] += 1
    elapsed = time.monotonic() - start
    after = nut.rss_mb
    return dict(goals=count, rss_before_mb=before, rss_after_mb=after,
                growth_mb=after - before, seconds_per_goal=elapsed / max(count, 1),
                codes=codes)


def run_sim_hand_restart(nut: NodeUnderTest, repeats: int, timeout: float
                         ) -> Dict[str, Any]:
    """Kill a simulated hand mid-trajectory ``repeats`` times; time each restart.

    Each round publishes an 8 s plan (4 s at ``rate_factor`` 2), kills the hand once it
    follows, checks that the planner still answers ``list_objects`` and a dry run, then
    starts a new hand process and times it until its first ``joint_states`` message.
    """
    from sensor_msgs.msg import JointState

    client, states = nut.client, []
    sub = nut.node.create_subscription(JointState, "joint_states", states.append, 10)
    log = os.path.join(nut.work_dir, "sim_hand.log")
    proc = start_process(SIM_HAND_ARGS, nut.domain, log, nut.source)
    back: List[Optional[float]] = []
    planner: collections.Counter = collections.Counter()
    try:
        if not client.spin_until(lambda: bool(states), timeout):
            raise RuntimeError("the simulated hand did not start: see " + log)
        for _ in range(repeats):
            goal = client.make_goal(hovering_plan(240), robot_hand="allegro", side="right")
            planner[answer_label(client.execute(goal, timeout=timeout))] += 1
            count = len(states)
            client.spin_until(lambda: len(states) > count + 5, 10.0)
            proc.kill()
            proc.wait(10)
            planner["list_objects ok" if client.list_objects(timeout=5.0) else
                    "list_objects empty"] += 1
            planner["dry " + answer_label(client.execute(valid_goal(), timeout=timeout))] += 1
            count = len(states)
            start = time.monotonic()
            proc = start_process(SIM_HAND_ARGS, nut.domain, log, nut.source)
            ok = client.spin_until(lambda: len(states) > count, timeout)
            back.append(time.monotonic() - start if ok else None)
    finally:
        stop_process(proc)
        nut.node.destroy_subscription(sub)
    timed = sorted(b for b in back if b is not None)
    return dict(restarts=len(back), back_s=back, lost=len(back) - len(timed),
                median_s=timed[len(timed) // 2] if timed else None,
                slowest_s=timed[-1] if timed else None, planner=planner,
                within_target=bool(timed) and len(timed) == len(back)
                and timed[-1] <= SIM_HAND_BACK_S)


# -------------------------------------------------------------------- report
def _codes(counter: Dict[str, int]) -> str:
    return ", ".join(f"{k} x{v}" for k, v in sorted(counter.items(), key=lambda kv: -kv[1]))


def _seconds(value: Optional[float]) -> str:
    return "no answer" if value is None else f"{value:.3f} s"


def print_report(figures: Dict[str, Any], out=sys.stdout) -> None:
    """Print the figures as the tables of the closing note."""
    w = out.write
    w(f"hoigpt bench stress: node from {figures['source']}, domain {figures['domain']}\n")
    if "classes" in figures:
        w(f"{'class':<9} {'count':>5}  {'slowest':>8}  answers (status/code)\n")
        total = internal = 0
        for cls, entry in figures["classes"].items():
            total += entry["count"]
            internal += len(entry["internal"])
            w(f"{cls:<9} {entry['count']:>5}  {entry['slowest_s']:>7.2f}s  "
              f"{_codes(entry['codes'])}\n")
            w(f"{'':<9} {'':>5}  slowest: {entry['slowest']}\n")
        w(f"malformed: {total} goals, {internal} INTERNAL_ERROR or unanswered, "
          f"{figures['restarts']} node restarts\n")
        for cls, entry in figures["classes"].items():
            for line in entry["internal"][:20]:
                w(f"  {cls}: {line}\n")
    if "after" in figures:
        w(f"valid goal afterwards: {figures['after']}\n")
    if "burst" in figures:
        b = figures["burst"]
        w(f"burst: {b['sent']} goals at once: {b['answered']} answered, lost {b['lost']}, "
          f"in order {'yes' if b['in_order'] else 'NO'}, slowest {b['slowest_s']:.1f} s; "
          f"{_codes(b['codes'])}\n")
        w(f"while queued: list_objects {_seconds(b['list_objects_s'])}, cancel "
          f"{_seconds(b['cancel_s'])} (goal ended {b['canceled_goal']}), new goal response "
          f"{_seconds(b['new_goal_response_s'])}\n")
    if "sequential" in figures:
        s = figures["sequential"]
        w(f"memory over {s['goals']} sequential goals: {s['rss_before_mb']:.0f} -> "
          f"{s['rss_after_mb']:.0f} MB ({s['growth_mb']:+.1f} MB), "
          f"{s['seconds_per_goal']:.2f} s per goal; {_codes(s['codes'])}\n")
    if "sim_hand" in figures:
        h = figures["sim_hand"]
        w(f"simulated hand killed mid-trajectory x{h['restarts']}: back after "
          + ", ".join(_seconds(b) for b in h["back_s"])
          + f" (median {_seconds(h['median_s'])}, slowest {_seconds(h['slowest_s'])}, "
          f"target {SIM_HAND_BACK_S:.0f} s: {'met' if h['within_target'] else 'MISSED'}); "
          f"planner meanwhile: {_codes(h['planner'])}\n")
    if "generator" in figures:
        from .stress_generator import print_generator_report

        print_generator_report(figures["generator"], out)
    w(f"node alive at the end: {figures.get('alive_at_end')}, exit code after SIGINT: "
      f"{figures.get('exit_code')}\n")


def run_stress(args: argparse.Namespace) -> int:
    """``hoigpt bench stress``."""
    work_dir = tempfile.mkdtemp(prefix="hoigpt_stress_")
    params = {"allowed_dirs": f"[{work_dir}]"}
    nut = NodeUnderTest(work_dir, os.path.abspath(args.source), args.memory_limit_mb, params)
    figures: Dict[str, Any] = {"source": nut.source, "domain": nut.domain}
    ok = True
    try:
        stages = args.stages.split(",")
        if "malformed" in stages:
            classes = args.classes.split(",") if args.classes else None
            figures["classes"] = run_malformed(nut, args.timeout, classes)
            answer = nut.client.execute(valid_goal(), timeout=args.timeout)
            if answer.status == "TIMEOUT" or not nut.alive:
                nut.restart()
            figures["after"] = f"{answer_label(answer)} in {answer.answer_s:.2f} s"
            ok &= all(not e["internal"] for e in figures["classes"].values()) and answer.ok
        if "burst" in stages:
            figures["burst"] = run_burst(nut, args.burst, 30.0 + 6.0 * args.burst)
            ok &= figures["burst"]["lost"] == 0 and figures["burst"]["in_order"]
        if "sequential" in stages:
            figures["sequential"] = run_sequential(nut, args.sequential, args.timeout)
        if "simhand" in stages:
            figures["sim_hand"] = run_sim_hand_restart(nut, args.restarts, args.timeout)
            ok &= figures["sim_hand"]["lost"] == 0
        if "generator" in stages:  # its own module: stress_generator.py
            from .stress_generator import run_generator_stage

            figures["generator"] = run_generator_stage(work_dir, args)
            ok &= figures["generator"]["ok"]
        figures["restarts"] = nut.restarts
        figures["alive_at_end"] = nut.alive
    finally:
        figures["exit_code"] = nut.close()
        figures.setdefault("restarts", nut.restarts)
    print_report(figures)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2, default=lambda o: dict(o) if isinstance(
                o, collections.Counter) else str(o))
    return EXIT_OK if ok else EXIT_FAIL


def register_bench(bench_subparsers) -> None:
    """Add ``hoigpt bench stress``."""
    p = bench_subparsers.add_parser(
        "stress", help="the plan node under malformed goals, a burst, cancels and load")
    p.add_argument("--stages", default="malformed,burst,sequential,simhand,generator",
                   help="comma list of malformed, burst, sequential, simhand, generator")
    p.add_argument("--classes", default="", help="malformed classes to run (default: all)")
    p.add_argument("--burst", type=int, default=20, help="goals sent at once")
    p.add_argument("--sequential", type=int, default=100,
                   help="goals in a row for the memory figure")
    p.add_argument("--restarts", type=int, default=3,
                   help="simulated-hand kills and restarts (stage simhand)")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="seconds a goal may take before the node counts as stuck")
    p.add_argument("--source", default=REPO,
                   help="source tree to start the node from (default: this one)")
    p.add_argument("--memory-limit-mb", type=float, default=8000.0,
                   help="address-space limit of the node process (0 = none)")
    p.add_argument("--json", default="", help="also write the figures to this JSON file")
    from .stress_generator import add_arguments

    add_arguments(p)
    p.set_defaults(func=run_stress)


__all__ = ["register_bench", "malformed_goals", "hovering_plan", "plan_through_table",
           "valid_goal", "DomainClaim", "NodeUnderTest", "run_malformed", "run_burst",
           "run_sequential", "run_sim_hand_restart", "start_process", "stop_process",
           "ros_env", "rss_of"]
