"""The simulated hand node as a separate process, driven over real Fast DDS."""

import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")

from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

from hoigpt_ros.robot.mujoco_scene import describe_hand  # noqa: E402

from .ros_process import (spin_until, start_process, stop_process,  # noqa: E402
                          unique_domain_id)

pytestmark = pytest.mark.integration
HAND = "allegro"
TOLERANCE_RAD = 0.03


@pytest.fixture(scope="module")
def ros():
    """rclpy in this process on a private domain."""
    domain = unique_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("sim_hand_test_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    state = {"domain": domain, "node": node, "executor": executor, "joints": [],
             "poses": []}
    node.create_subscription(JointState, "joint_states", state["joints"].append, 10)
    node.create_subscription(PoseStamped, "object_pose", state["poses"].append, 10)
    state["pub"] = node.create_publisher(JointTrajectory, "joint_trajectory", 10)
    yield state
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture(scope="module")
def sim_node(ros, tmp_path_factory):
    """The node under test, started as its own process."""
    log = str(tmp_path_factory.mktemp("sim_hand") / "sim_hand.log")
    proc = start_process(["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args",
                          "-p", f"hand:={HAND}", "-p", "side:=right",
                          "-p", "rate_factor:=2.0", "-p", "publish_rate_hz:=50.0",
                          "-p", "object_id:=box"], ros["domain"], log)
    yield {"proc": proc, "log": log}
    stop_process(proc)


def wait_for_states(ros, timeout=60.0) -> bool:
    return spin_until(ros["node"], ros["executor"], lambda: len(ros["joints"]) > 0, timeout)


def trajectory(names, targets, seconds=0.8) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(names)
    point = JointTrajectoryPoint()
    point.positions = [float(v) for v in targets]
    point.time_from_start = Duration(sec=int(seconds), nanosec=int((seconds % 1) * 1e9))
    msg.points = [point]
    return msg


def latest_positions(ros, names) -> np.ndarray:
    msg = ros["joints"][-1]
    by_name = dict(zip(msg.name, msg.position))
    return np.array([by_name[n] for n in names])


def converge(ros, names, targets, timeout=20.0) -> bool:
    def close() -> bool:
        return bool(ros["joints"]) and np.max(np.abs(
            latest_positions(ros, names) - targets)) < TOLERANCE_RAD
    return spin_until(ros["node"], ros["executor"], close, timeout)


def test_no_node_means_no_joint_states(ros):
    # Without the node process nothing answers: the convergence check must fail.
    assert not spin_until(ros["node"], ros["executor"], lambda: len(ros["joints"]) > 0, 1.5)


def test_joint_states_converge_to_trajectory_targets(ros, sim_node):
    assert wait_for_states(ros), open(sim_node["log"]).read()
    hand = describe_hand(HAND, "right")
    names = list(reversed(hand.joint_names))  # order differs on purpose: match by name
    lo, hi = hand.lower[::-1], hand.upper[::-1]
    targets = lo + 0.4 * (hi - lo)
    assert not converge(ros, names, targets, timeout=0.2)  # not there before the command
    ros["pub"].publish(trajectory(names, targets))
    assert converge(ros, names, targets), latest_positions(ros, names) - targets
    assert ros["poses"] and ros["poses"][-1].header.frame_id == "world"
    assert abs(ros["poses"][-1].pose.position.x - 0.3) < 0.02  # the box rests on the table


def test_bad_trajectories_are_rejected_and_node_stays_up(ros, sim_node):
    assert wait_for_states(ros), open(sim_node["log"]).read()
    hand = describe_hand(HAND, "right")
    before = latest_positions(ros, hand.joint_names)
    ros["pub"].publish(trajectory(["no_such_joint"], [0.5]))
    ros["pub"].publish(trajectory(hand.joint_names[:1], [float("nan")]))
    count = len(ros["joints"])
    assert spin_until(ros["node"], ros["executor"], lambda: len(ros["joints"]) > count + 20,
                      10.0)
    assert sim_node["proc"].poll() is None
    np.testing.assert_allclose(latest_positions(ros, hand.joint_names), before,
                               atol=TOLERANCE_RAD)
    time.sleep(0.2)
    log = open(sim_node["log"]).read()
    assert "rejected trajectory" in log and "no_such_joint" in log
    # ...and a good trajectory afterwards still works
    targets = hand.lower + 0.6 * (hand.upper - hand.lower)
    ros["pub"].publish(trajectory(hand.joint_names, targets, 0.5))
    assert converge(ros, hand.joint_names, targets)
