"""The simulated hand with ``use_sim_time``: it follows ``/clock``, not the wall clock.

Also its readiness (the latched ``status`` topic) and read-only parameters.
"""

import json

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")

from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from hoigpt_ros.nodes.spin import latched_qos  # noqa: E402
from hoigpt_ros.robot.mujoco_scene import describe_hand  # noqa: E402

from .ros_process import RosClient, start_process, stop_process  # noqa: E402
from .test_sim_hand_dds import trajectory  # noqa: E402

pytestmark = pytest.mark.integration
T0 = 1000.0  # s: the simulated clock starts far from the wall clock


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    ros = RosClient("sim_clock_client")
    state = {"ros": ros, "joints": [], "status": []}
    node = ros.node
    node.create_subscription(JointState, "joint_states", state["joints"].append, 50)
    node.create_subscription(String, "status", lambda m: state["status"].append(
        json.loads(m.data)), latched_qos())
    state["clock"] = node.create_publisher(Clock, "/clock", 10)
    state["pub"] = node.create_publisher(JointTrajectory, "joint_trajectory", 10)
    log = str(tmp_path_factory.mktemp("sim_clock") / "sim_hand.log")
    proc = start_process(["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args", "-p",
                          "hand:=allegro", "-p", "use_sim_time:=true", "-p",
                          "publish_rate_hz:=50.0"], ros.domain, log)
    state.update(proc=proc, log=log, now=T0)
    yield state
    assert stop_process(proc) == 0
    ros.close()


def spin(state, predicate, timeout):
    from .ros_process import spin_until

    return spin_until(state["ros"].node, state["ros"].executor, predicate, timeout)


def tick(state, seconds, step=0.01):
    """Advance the simulated clock by ``seconds`` in ``step``s, letting messages flow."""
    for _ in range(int(round(seconds / step))):
        state["now"] += step
        sec = int(state["now"])
        state["clock"].publish(Clock(clock=rclpy.time.Time(
            seconds=sec, nanoseconds=int(round((state["now"] - sec) * 1e9))).to_msg()))
        state["ros"].executor.spin_once(timeout_sec=0.002)


def caught_up(state, timeout=20.0):
    """Tick on until the hand has published a state stamped at the clock's latest time.

    The hand steps its physics in a 50 Hz timer of the simulated clock, so a state
    stamped one timer period behind the clock still has physics to run (a timer already
    due fires later, even with the clock stopped); only a state stamped at the clock's
    latest time says the physics has caught up with it.
    """
    def latest():
        if not state["joints"]:
            return False
        stamp = state["joints"][-1].header.stamp
        return stamp.sec + stamp.nanosec * 1e-9 >= state["now"] - 1e-3
    for _ in range(int(timeout / 2.0)):
        if spin(state, latest, 2.0):
            return
        tick(state, 0.01)  # the clock's latest time was between two timer periods
    raise AssertionError(f"no joint state stamped at the clock's time {state['now']:.3f}")


def position(state, name):
    msg = state["joints"][-1]
    return dict(zip(msg.name, msg.position))[name]


def test_ready_on_the_status_topic(sim):
    assert spin(sim, lambda: any(s["state"] == "ready" for s in sim["status"]), 60.0), \
        open(sim["log"]).read()
    ready = [s for s in sim["status"] if s["state"] == "ready"][-1]
    assert ready["use_sim_time"] is True and ready["joints"] == 16


def test_without_the_clock_nothing_moves_with_it_stamps_are_clock_time(sim):
    assert spin(sim, lambda: any(s["state"] == "ready" for s in sim["status"]), 60.0)
    before = len(sim["joints"])
    spin(sim, lambda: False, 1.0)  # wall time passes, the simulated clock does not
    assert len(sim["joints"]) == before
    assert spin(sim, lambda: (tick(sim, 0.1), len(sim["joints"]) > before + 2)[1], 30.0)
    stamp = sim["joints"][-1].header.stamp
    assert abs(stamp.sec + stamp.nanosec * 1e-9 - sim["now"]) < 0.2


def test_the_physics_follows_the_clock(sim):
    assert spin(sim, lambda: (tick(sim, 0.05), bool(sim["joints"]))[1], 60.0)
    hand = describe_hand("allegro", "right")
    name = hand.joint_names[1]
    target = float(hand.lower[1] + 0.8 * (hand.upper[1] - hand.lower[1]))
    start = position(sim, name)
    assert abs(start - target) > 0.3
    sim["pub"].publish(trajectory([name], [target], seconds=0.5))
    spin(sim, lambda: sim["ros"].node.count_subscribers("joint_trajectory") > 0, 5.0)
    tick(sim, 0.1)
    caught_up(sim)
    early = position(sim, name)
    assert abs(early - target) > 0.2, "0.1 s of clock time cannot finish a 0.5 s move"
    spin(sim, lambda: False, 1.0)  # a second of wall time, no clock: no progress
    assert abs(position(sim, name) - early) < 0.05
    tick(sim, 1.5)
    caught_up(sim)
    assert abs(position(sim, name) - target) < 0.05, (position(sim, name), target)
    assert np.isfinite(position(sim, name))


def test_parameters_are_read_only_with_ranges(sim):
    from rcl_interfaces.srv import DescribeParameters

    client = sim["ros"].node.create_client(DescribeParameters, "/sim_hand/describe_parameters")
    try:
        assert client.wait_for_service(timeout_sec=30.0)
        future = client.call_async(DescribeParameters.Request(
            names=["hand", "rate_factor", "publish_rate_hz"]))
        assert spin(sim, future.done, 30.0)
        hand, rate, publish = future.result().descriptors
    finally:
        sim["ros"].node.destroy_client(client)
    assert hand.read_only and rate.read_only and publish.read_only
    assert hand.description.startswith("Robot hand")
    assert (rate.floating_point_range[0].from_value, rate.floating_point_range[0].to_value) \
        == (0.01, 100.0)
    assert publish.floating_point_range[0].to_value == 1000.0
