"""The plan node as a separate process: ExecuteHOI over real Fast DDS, gate before publish."""


import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from action_msgs.msg import GoalStatus  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_msgs.srv import ListObjects, ListRobotHands  # noqa: E402
from hoigpt_ros.core import rotations as rot  # noqa: E402
from hoigpt_ros.core.sequence import rest_sequence  # noqa: E402
from hoigpt_ros.nodes import conversions as conv  # noqa: E402

from .ros_process import RosClient, spin_until, start_process, stop_process  # noqa: E402

pytestmark = pytest.mark.integration


def hovering_plan(frames: int = 30):
    """A plan that cannot touch anything: the box rests, the right hand hovers 25 cm up."""
    seq = rest_sequence(frames, object_id="box")
    seq.right[:, 0:3] = [0.0, -0.05, 0.25]
    seq.right[:, 0] += np.linspace(0.0, 0.03, frames)
    seq.left[:, 0:3] = [0.0, 0.4, 0.25]
    return seq


def plan_through_table(frames: int = 30):
    """The right hand sweeps down through the table and the box: must be refused."""
    seq = hovering_plan(frames)
    seq.right[:, 0:3] = np.stack([np.full(frames, -0.05), np.zeros(frames),
                                  np.linspace(0.15, -0.05, frames)], axis=1)
    seq.right[:, 3:9] = rot.matrix_to_rotation_6d(rot.axis_angle_to_matrix(
        np.array([0.0, np.pi / 2, 0.0])))
    return seq


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    client = RosClient("plan_test_client")
    node, executor, domain = client.node, client.executor, client.domain
    published = []
    node.create_subscription(JointTrajectory, "joint_trajectory", published.append, 10)
    log = str(tmp_path_factory.mktemp("plan") / "plan_node.log")
    proc = start_process(["-m", "hoigpt_ros.nodes.plan_node"], domain, log)
    state = {"node": node, "executor": executor, "published": published, "proc": proc,
             "log": log}
    state["client"] = ActionClient(node, ExecuteHOI, "execute_hoi")
    assert state["client"].wait_for_server(timeout_sec=60.0), open(log).read()
    yield state
    assert proc.poll() is None, "plan node died: " + open(log).read()
    stop_process(proc)
    client.close()


def execute(ros, goal, timeout=120.0):
    feedback = []
    future = ros["client"].send_goal_async(
        goal, feedback_callback=lambda m: feedback.append(m.feedback.stage))
    assert spin_until(ros["node"], ros["executor"], future.done, 20.0)
    handle = future.result()
    assert handle.accepted
    result_future = handle.get_result_async()
    assert spin_until(ros["node"], ros["executor"], result_future.done, timeout), \
        open(ros["log"]).read()
    wrapped = result_future.result()
    return wrapped.status, wrapped.result, feedback


def call(ros, srv_type, name):
    client = ros["node"].create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=30.0)
    future = client.call_async(srv_type.Request())
    assert spin_until(ros["node"], ros["executor"], future.done, 30.0)
    return future.result()


def test_catalogue_services(ros):
    objects = call(ros, ListObjects, "list_objects").objects
    ids = {o.object_id for o in objects}
    assert len(objects) >= 12 and {"box", "mug", "laptop"} <= ids
    assert any(o.articulated for o in objects)
    hands = {h.name: h for h in call(ros, ListRobotHands, "list_robot_hands").hands}
    assert {"allegro", "leap", "shadow", "inspire"} <= set(hands)
    assert len(hands["allegro"].joint_names) == 16
    allegro = hands["allegro"]
    assert all(lo < hi for lo, hi in zip(allegro.lower_limits, allegro.upper_limits))


def test_passing_plan_is_published(ros):
    goal = ExecuteHOI.Goal(robot_hand="allegro", side="right",
                           sequence=conv.sequence_to_msg(hovering_plan()))
    before = len(ros["published"])
    status, result, stages = execute(ros, goal)
    assert result.error_code == ExecuteHOI.Result.SUCCESS, result.error_message
    assert status == GoalStatus.STATUS_SUCCEEDED
    assert result.report.passed and result.published
    assert len(result.trajectory.joint_names) == 16 and len(result.trajectory.points) == 30
    assert len(result.wrist_poses) == 30
    assert stages[:3] == ["parsing", "retargeting", "verifying"]
    assert spin_until(ros["node"], ros["executor"], lambda: len(ros["published"]) > before, 10)
    assert ros["published"][-1].joint_names == result.trajectory.joint_names


def test_dry_run_is_not_published(ros):
    goal = ExecuteHOI.Goal(robot_hand="allegro", side="right", dry_run=True,
                           sequence=conv.sequence_to_msg(hovering_plan()))
    before = len(ros["published"])
    _, result, _ = execute(ros, goal)
    assert result.error_code == ExecuteHOI.Result.SUCCESS and not result.published
    spin_until(ros["node"], ros["executor"], lambda: False, 1.0)
    assert len(ros["published"]) == before


def test_failing_plan_is_refused_and_not_published(ros):
    goal = ExecuteHOI.Goal(robot_hand="allegro", side="right",
                           sequence=conv.sequence_to_msg(plan_through_table()))
    before = len(ros["published"])
    status, result, _ = execute(ros, goal)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == ExecuteHOI.Result.VERIFICATION_FAILED
    assert not result.report.passed and not result.published
    failed = [c.name for c in result.report.checks if not c.passed]
    assert any("penetration" in name for name in failed), failed
    assert "penetration" in result.error_message
    spin_until(ros["node"], ros["executor"], lambda: False, 1.0)
    assert len(ros["published"]) == before


@pytest.mark.parametrize("edit, code, field", [
    (lambda g: setattr(g, "robot_hand", "nohand"), ExecuteHOI.Result.UNKNOWN_HAND,
     "robot_hand"),
    (lambda g: setattr(g.object, "object_id", "unicorn"), ExecuteHOI.Result.UNKNOWN_OBJECT,
     "object_id"),
    (lambda g: setattr(g.sequence, "fps", -1.0), ExecuteHOI.Result.INVALID_INPUT,
     "sequence.fps"),
    (lambda g: setattr(g, "side", "middle"), ExecuteHOI.Result.INVALID_INPUT, "side"),
    (lambda g: setattr(g, "sequence", type(g.sequence)()), ExecuteHOI.Result.MODEL_ERROR,
     "text"),
])
def test_bad_goals_get_error_codes_and_node_stays_up(ros, edit, code, field):
    goal = ExecuteHOI.Goal(robot_hand="allegro", side="right", text="lift the box",
                           sequence=conv.sequence_to_msg(hovering_plan(10)))
    edit(goal)
    status, result, _ = execute(ros, goal)
    assert status == GoalStatus.STATUS_ABORTED
    assert result.error_code == code, result.error_message
    assert field in result.error_message
    assert ros["proc"].poll() is None
