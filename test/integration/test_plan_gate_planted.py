"""A refused plan planted behind a lying gate cannot reach ``joint_trajectory``.

The plan node runs in this process (real rclpy, its own domain) with
``verification.gate`` replaced by one that calls a refused plan passed and hands back
the raw candidate (or a ReleasedPlan forged around its constructor). The node must not
publish it: the goal ends INTERNAL_ERROR (a bug, not an input error) and nothing
arrives on ``joint_trajectory``; with the real gate the same plan is refused.
"""

import threading

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_ros.cli.stress import hovering_plan, plan_through_table  # noqa: E402
from hoigpt_ros.robot import verification  # noqa: E402

from .ros_process import RosClient  # noqa: E402

pytestmark = pytest.mark.integration
R = ExecuteHOI.Result


@pytest.fixture(scope="module")
def system():
    from hoigpt_ros.nodes.plan_node import PlanNode

    ros = RosClient("planted_client")
    plan_node = PlanNode(context=ros.context)
    executor = MultiThreadedExecutor(num_threads=3, context=ros.context)
    executor.add_node(plan_node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    client = ros.hoi_client()
    published = []
    ros.node.create_subscription(JointTrajectory, "joint_trajectory", published.append, 10)
    assert client.wait_until_ready(60.0)
    yield {"client": client, "published": published, "node": plan_node}
    client.close()
    executor.shutdown(timeout_sec=5.0)
    plan_node.destroy_node()
    ros.close()
    spinner.join(5.0)


def lying_gate(forge):
    real = verification.gate

    def gate(results, seq, hand_name, config=None, obj=None, cancel=None):
        report, _ = real(results, seq, hand_name, config, obj, cancel)
        assert not report.passed  # the planted plan really is refused...
        report.passed = True  # ...and this gate says otherwise
        return report, forge(results)
    return gate


def forged(results):
    plan = object.__new__(verification.ReleasedPlan)
    return plan


@pytest.mark.parametrize("forge", [dict, lambda r: r, forged], ids=["dict", "same", "forged"])
def test_a_refused_plan_behind_a_lying_gate_is_not_published(system, monkeypatch, forge):
    monkeypatch.setattr(verification, "gate", lying_gate(forge))
    client = system["client"]
    answer = client.execute(client.make_goal(plan_through_table(), robot_hand="allegro",
                                             side="right"))
    assert answer.error_code == R.INTERNAL_ERROR and answer.status == "ABORTED", answer
    assert not answer.published and not answer.result.trajectory.points
    client.spin_until(lambda: False, 1.0)
    assert system["published"] == []


def test_the_real_gate_refuses_it_and_releases_a_good_plan(system):
    client = system["client"]
    refused = client.execute(client.make_goal(plan_through_table(), robot_hand="allegro"))
    assert refused.error_code == R.VERIFICATION_FAILED and not refused.published
    client.spin_until(lambda: False, 0.5)
    assert system["published"] == []
    good = client.execute(client.make_goal(hovering_plan(), robot_hand="allegro"))
    assert good.ok and good.published
    assert client.spin_until(lambda: len(system["published"]) == 1, 10.0)
