"""The plan node as a separate process over real Fast DDS, driven through HOIClient.

Action semantics, the gate before publish, readiness, parameters, file roots, cancel.
"""

import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import DescribeParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_ros.cli.stress import hovering_plan, plan_through_table  # noqa: E402,F401
from hoigpt_ros.nodes import limits as lim  # noqa: E402
from hoigpt_ros.resources import share_path  # noqa: E402

from .ros_process import RosClient, copy_hand, start_process, stop_process  # noqa: E402

pytestmark = pytest.mark.integration
R = ExecuteHOI.Result


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    ros = RosClient("plan_test_client")
    client = ros.hoi_client()
    published = []
    ros.node.create_subscription(JointTrajectory, "joint_trajectory", published.append, 10)
    work = tmp_path_factory.mktemp("plan")
    allowed = work / "allowed"
    allowed.mkdir()
    log = str(work / "plan_node.log")
    params = share_path("config", "plan_node.yaml")  # the shipped file, then overrides
    proc = start_process(["-m", "hoigpt_ros.nodes.plan_node", "--ros-args", "--params-file",
                          str(params), "-p", f"allowed_dirs:=[{allowed}]", "-p",
                          "queue_length:=8"], ros.domain, log)
    assert client.wait_until_ready(90.0), open(log).read()
    yield {"ros": ros, "client": client, "published": published, "proc": proc, "log": log,
           "allowed": allowed}
    assert proc.poll() is None, "plan node died: " + open(log).read()
    assert stop_process(proc) == 0, open(log).read()[-3000:]
    client.close()
    ros.close()


def goal(seq=None, **fields):
    from hoigpt_ros.client import HOIClient

    fields.setdefault("robot_hand", "allegro")
    fields.setdefault("side", "right")
    return HOIClient.make_goal(seq if seq is not None else hovering_plan(), **fields)


def test_ready_status_is_latched_and_describes_the_node(ros):
    status = ros["client"].status
    assert status["state"] == "ready" and status["queue_length"] == 8
    assert status["limits"]["max_frames"] == lim.Limits().max_frames
    assert {"running", "queued", "node", "model_dir"} <= set(status)


def test_catalogue_services(ros):
    objects = ros["client"].list_objects()
    ids = {o.object_id for o in objects}
    assert len(objects) >= 12 and {"box", "mug", "laptop"} <= ids
    assert any(o.articulated for o in objects)
    hands = {h.name: h for h in ros["client"].list_robot_hands()}
    assert {"allegro", "leap", "shadow", "inspire"} <= set(hands)
    allegro = hands["allegro"]
    assert len(allegro.joint_names) == 16
    assert all(lo < hi for lo, hi in zip(allegro.lower_limits, allegro.upper_limits))


def call(ros, srv_type, name, request):
    client = ros["ros"].node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(request)
        assert ros["client"].spin_until(future.done, 30.0)
        return future.result()
    finally:
        ros["ros"].node.destroy_client(client)


def test_parameters_have_descriptions_ranges_and_read_only_flags(ros):
    names = list(lim.PARAMETERS)
    described = call(ros, DescribeParameters, "/hoigpt_plan/describe_parameters",
                     DescribeParameters.Request(names=names)).descriptors
    by_name = {d.name: d for d in described}
    for name, spec in lim.PARAMETERS.items():
        d = by_name[name]
        assert d.description == spec.description and d.read_only == spec.read_only, name
        if spec.low is not None:
            ranges = d.integer_range or d.floating_point_range
            assert (ranges[0].from_value, ranges[0].to_value) == (spec.low, spec.high), name
    assert by_name["allowed_dirs"].type == ParameterType.PARAMETER_STRING_ARRAY
    answers = call(ros, SetParameters, "/hoigpt_plan/set_parameters", SetParameters.Request(
        parameters=[Parameter("max_frames", value=10 ** 5).to_parameter_msg(),
                    Parameter("rate_hz", value=5000.0).to_parameter_msg(),
                    Parameter("default_hand", value="nohand").to_parameter_msg(),
                    Parameter("default_side", value="left").to_parameter_msg()])).results
    assert [a.successful for a in answers] == [False, False, False, True]
    assert "read-only" in answers[0].reason or "read only" in answers[0].reason.lower()
    call(ros, SetParameters, "/hoigpt_plan/set_parameters", SetParameters.Request(
        parameters=[Parameter("default_side", value="right").to_parameter_msg()]))


def test_passing_plan_is_published(ros):
    before = len(ros["published"])
    stages = []
    answer = ros["client"].execute(goal(), feedback_callback=lambda fb: stages.append(
        fb.stage))
    assert answer.ok, answer.error_message
    result = answer.result
    assert result.report.passed and answer.published
    assert len(result.trajectory.joint_names) == 16 and len(result.trajectory.points) == 30
    assert len(result.wrist_poses) == 30
    assert stages[:3] == ["parsing", "retargeting", "verifying"] == answer.stages[:3]
    assert stages[-1] == "publishing"
    assert ros["client"].spin_until(lambda: len(ros["published"]) > before, 10)
    assert ros["published"][-1].joint_names == result.trajectory.joint_names


def test_dry_run_is_not_published(ros):
    before = len(ros["published"])
    answer = ros["client"].execute(goal(dry_run=True))
    assert answer.ok and not answer.published
    assert len(answer.result.trajectory.points) == 30  # released, returned, not published
    ros["client"].spin_until(lambda: False, 1.0)
    assert len(ros["published"]) == before


def test_failing_plan_is_refused_and_not_published(ros):
    before = len(ros["published"])
    answer = ros["client"].execute(goal(plan_through_table()))
    assert answer.status == "ABORTED" and answer.error_code == R.VERIFICATION_FAILED
    assert not answer.report.passed and not answer.published
    assert not answer.result.trajectory.points  # a refused plan is not handed out either
    failed = [c.name for c in answer.report.checks if not c.passed]
    assert any("penetration" in name for name in failed), failed
    assert "penetration" in answer.error_message
    ros["client"].spin_until(lambda: False, 1.0)
    assert len(ros["published"]) == before


@pytest.mark.parametrize("edit, status, code, field", [
    (lambda g: setattr(g, "robot_hand", "nohand"), "REJECTED", R.UNKNOWN_HAND, "robot_hand"),
    (lambda g: setattr(g.object, "object_id", "unicorn"), "REJECTED", R.UNKNOWN_OBJECT,
     "object_id"),
    (lambda g: setattr(g.sequence, "fps", -1.0), "REJECTED", R.INVALID_INPUT,
     "sequence.fps"),
    (lambda g: setattr(g, "side", "middle"), "REJECTED", R.INVALID_INPUT, "side"),
    (lambda g: setattr(g.sequence, "frames", g.sequence.frames[:1]), "REJECTED",
     R.INVALID_INPUT, "sequence.frames"),
])
def test_bad_goals_get_error_codes_and_node_stays_up(ros, edit, status, code, field):
    g = goal(hovering_plan(10), text="lift the box")
    edit(g)
    answer = ros["client"].execute(g)
    assert (answer.status, answer.error_code) == (status, code), answer.error_message
    assert field in answer.error_message
    assert ros["proc"].poll() is None


def test_text_goal_draws_samples_until_the_gate_passes(ros):
    g = goal(text="lift the box with the right hand", object_id="box", dry_run=True, seed=3)
    g.sequence = type(g.sequence)()
    answer = ros["client"].execute(g, timeout=240.0)
    assert answer.error_code in (R.SUCCESS, R.VERIFICATION_FAILED), answer.error_message
    attempts = answer.result.attempts
    samples = lim.PARAMETERS["max_samples"].default
    assert 1 <= len(attempts) <= samples
    assert [a.passed for a in attempts[:-1]] == [False] * (len(attempts) - 1)
    if answer.error_code == R.SUCCESS:  # the first sample that passed ends the search
        assert attempts[-1].passed and answer.result.report.passed
        assert len(answer.result.plan.frames) > 0 and not answer.published
    else:
        assert len(attempts) == samples and f"none of {samples} samples" in \
            answer.error_message
    assert "generating" in answer.stages


def test_files_only_under_the_allowed_dirs(ros):
    allowed = ros["allowed"]
    hand = copy_hand(allowed)
    answer = ros["client"].execute(goal(robot_hand=str(hand), dry_run=True))
    assert answer.ok, answer.error_message
    (allowed / "binary.yaml").write_bytes(bytes(range(256)) * 8)
    (allowed / "escape.yaml").write_text("name: e\nurdf: /etc/passwd\n")
    refusals = {}
    for name in ("/etc/shadow", "/etc/passwd", "/nonexistent.yaml", str(allowed / "x.yaml"),
                 str(allowed / "binary.yaml"), str(allowed / "escape.yaml")):
        answer = ros["client"].execute(goal(robot_hand=name))
        assert answer.error_code == R.INVALID_INPUT, (name, answer.error_message)
        refusals[name] = answer.error_message
        assert "root:" not in answer.error_message and "/etc/" not in answer.error_message
    outside = {refusals[n] for n in ("/etc/shadow", "/etc/passwd", "/nonexistent.yaml",
                                     str(allowed / "x.yaml"))}
    assert len(outside) == 1  # whether a file exists is not revealed
    assert "UTF-8" in refusals[str(allowed / "binary.yaml")] or "text" in refusals[
        str(allowed / "binary.yaml")]
    assert "robot_hand.urdf" in refusals[str(allowed / "escape.yaml")]


def wait_for_stage(client, flight, stage, timeout=60.0):
    def reached():
        client._advance(flight)
        return stage in flight.stages or flight.done
    return client.spin_until(reached, timeout)


@pytest.mark.parametrize("stage", ["retargeting", "verifying"])
def test_cancel_inside_a_stage_ends_canceled_promptly(ros, stage):
    client = ros["client"]
    flight = client.send(goal(hovering_plan(900), dry_run=True))
    assert wait_for_stage(client, flight, stage)
    assert not flight.done, "the goal ended before it could be canceled"
    latency = client.cancel(flight)
    asked = time.monotonic()
    assert latency is not None and latency < 1.0
    answer = client.wait([flight], 60.0)[0]
    ended = time.monotonic() - asked
    assert answer.status == "CANCELED" and answer.error_code == R.CANCELED, answer
    assert ended < 5.0, f"canceled in {stage} but ended {ended:.1f} s later"


def test_canceled_waiting_goal_leaves_the_queue_at_once(ros):
    client = ros["client"]
    running = client.send(goal(hovering_plan(300), dry_run=True))
    waiting = client.send(goal(dry_run=True))
    assert wait_for_stage(client, running, "retargeting")
    assert client.cancel(waiting) is not None
    answer = client.wait([waiting], 10.0)[0]
    assert answer.status == "CANCELED" and not running.done
    assert client.wait([running], 120.0)[0].ok


def test_a_full_queue_rejects_with_a_reason(ros):
    client = ros["client"]
    flights = [client.send(goal(hovering_plan(10), dry_run=True)) for _ in range(10)]
    answers = client.wait(flights, 180.0)
    codes = [a.status for a in answers]
    assert codes.count("SUCCEEDED") == 8 and codes.count("REJECTED") == 2, codes
    for answer in answers:
        if answer.status == "REJECTED":
            assert answer.code_name == "QUEUE_FULL" and "queue_length is 8" in \
                answer.error_message, answer
