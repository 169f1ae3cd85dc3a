"""End to end over real DDS: ExecuteHOI on the plan node -> gate -> joint_trajectory ->
the simulated MuJoCo hand follows it (the scenario of launch/sim.launch.py)."""

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from rclpy.action import ActionClient  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from hoigpt_msgs.action import ExecuteHOI  # noqa: E402
from hoigpt_ros.nodes import conversions as conv  # noqa: E402

from .ros_process import RosClient, spin_until, start_process, stop_process  # noqa: E402
from .test_plan_node import hovering_plan  # noqa: E402

pytestmark = pytest.mark.integration


def curling_plan(frames: int = 45):
    """The hovering plan with the right index and middle fingers curling (nothing touched)."""
    from hoigpt_ros.core import rotations as rot

    seq = hovering_plan(frames)
    curl = np.linspace(0.0, 0.9, frames)
    for joint in (1, 2, 4, 5):  # index and middle, first two segments
        aa = np.stack([np.zeros(frames), curl, np.zeros(frames)], axis=1)
        seq.right[:, 3 + 6 * joint:9 + 6 * joint] = rot.matrix_to_rotation_6d(
            rot.axis_angle_to_matrix(aa))
    return seq


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    client = RosClient("e2e_client")
    node, executor, domain = client.node, client.executor, client.domain
    logs = tmp_path_factory.mktemp("e2e")
    plan = start_process(["-m", "hoigpt_ros.nodes.plan_node"], domain, str(logs / "plan.log"))
    sim = start_process(["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args", "-p",
                         "hand:=allegro", "-p", "side:=right", "-p", "rate_factor:=2.0"],
                        domain, str(logs / "sim.log"))
    states = []
    node.create_subscription(JointState, "joint_states", states.append, 10)
    yield {"node": node, "executor": executor, "states": states, "logs": logs}
    for proc in (plan, sim):
        stop_process(proc)
    client.close()


def test_verified_plan_drives_the_simulated_hand(system):
    node, executor = system["node"], system["executor"]
    client = ActionClient(node, ExecuteHOI, "execute_hoi")
    assert client.wait_for_server(timeout_sec=60.0), (system["logs"] / "plan.log").read_text()
    assert spin_until(node, executor, lambda: bool(system["states"]), 60.0), \
        (system["logs"] / "sim.log").read_text()
    # The trajectory topic is volatile (a controller must never replay an old plan), so
    # wait until discovery has matched the plan node's publisher and the hand's subscriber.
    assert spin_until(node, executor, lambda: node.count_publishers("joint_trajectory") >= 1
                      and node.count_subscribers("joint_trajectory") >= 1, 30.0)
    spin_until(node, executor, lambda: False, 2.0)
    goal = ExecuteHOI.Goal(robot_hand="allegro", side="right",
                           sequence=conv.sequence_to_msg(curling_plan()))
    sent = client.send_goal_async(goal)
    assert spin_until(node, executor, sent.done, 20.0)
    result_future = sent.result().get_result_async()
    assert spin_until(node, executor, result_future.done, 120.0)
    result = result_future.result().result
    assert result.error_code == ExecuteHOI.Result.SUCCESS, result.error_message
    assert result.published
    final = dict(zip(result.trajectory.joint_names, result.trajectory.points[-1].positions))
    moved = max(abs(v) for v in final.values())
    assert moved > 0.3, "the plan should curl some fingers"

    def converged():
        last = system["states"][-1]
        got = dict(zip(last.name, last.position))
        return all(abs(got[name] - target) < 0.05 for name, target in final.items())

    ok = spin_until(node, executor, converged, 30.0)
    got = dict(zip(system["states"][-1].name, system["states"][-1].position))
    worst = max(final, key=lambda n: abs(got[n] - final[n]))
    assert ok, (f"joint states did not reach the trajectory's last point: {worst} is "
                f"{got[worst]:.3f}, target {final[worst]:.3f}\n"
                + (system["logs"] / "sim.log").read_text()[-2000:])
