"""End to end over real DDS: ExecuteHOI on the plan node -> gate -> joint_trajectory ->
the simulated MuJoCo hand follows it (the scenario of launch/sim.launch.py); the hand
killed and restarted mid-trajectory leaves the planner unaffected."""

import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")

from sensor_msgs.msg import JointState  # noqa: E402

from hoigpt_ros.cli.stress import hovering_plan  # noqa: E402

from .ros_process import RosClient, start_process, stop_process  # noqa: E402

pytestmark = pytest.mark.integration
SIM_ARGS = ["-m", "hoigpt_ros.nodes.sim_hand_node", "--ros-args", "-p", "hand:=allegro",
            "-p", "side:=right", "-p", "rate_factor:=2.0"]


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
    ros = RosClient("e2e_client")
    logs = tmp_path_factory.mktemp("e2e")
    # publish_wait_s: the plan waits for the hand's subscription to match the volatile
    # topic (this node seeing both ends does not mean the two have matched each other)
    plan = start_process(["-m", "hoigpt_ros.nodes.plan_node", "--ros-args", "-p",
                          "publish_wait_s:=10.0"], ros.domain, str(logs / "plan.log"))
    state = {"ros": ros, "client": ros.hoi_client(), "states": [], "logs": logs,
             "plan": plan}
    state["sim"] = start_process(SIM_ARGS, ros.domain, str(logs / "sim.log"))
    ros.node.create_subscription(JointState, "joint_states", state["states"].append, 10)
    yield state
    for proc in (plan, state["sim"]):
        stop_process(proc)
    state["client"].close()
    ros.close()


def ready(system):
    client, node = system["client"], system["ros"].node
    assert client.wait_until_ready(90.0), (system["logs"] / "plan.log").read_text()
    assert client.spin_until(lambda: bool(system["states"]), 60.0), \
        (system["logs"] / "sim.log").read_text()
    # The trajectory topic is volatile (a controller must never replay an old plan), so
    # wait until discovery has matched the plan node's publisher and the hand's subscriber.
    assert client.spin_until(lambda: node.count_publishers("joint_trajectory") >= 1
                             and node.count_subscribers("joint_trajectory") >= 1, 30.0)


def test_verified_plan_drives_the_simulated_hand(system):
    ready(system)
    client = system["client"]
    answer = client.execute(client.make_goal(curling_plan(), robot_hand="allegro",
                                             side="right"))
    assert answer.ok, answer.error_message
    assert answer.published and answer.result.subscribers >= 1
    trajectory = answer.result.trajectory
    final = dict(zip(trajectory.joint_names, trajectory.points[-1].positions))
    moved = max(abs(v) for v in final.values())
    assert moved > 0.3, "the plan should curl some fingers"

    def converged():
        last = system["states"][-1]
        got = dict(zip(last.name, last.position))
        return all(abs(got[name] - target) < 0.05 for name, target in final.items())

    ok = client.spin_until(converged, 30.0)
    got = dict(zip(system["states"][-1].name, system["states"][-1].position))
    worst = max(final, key=lambda n: abs(got[n] - final[n]))
    assert ok, (f"joint states did not reach the trajectory's last point: {worst} is "
                f"{got[worst]:.3f}, target {final[worst]:.3f}\n"
                + (system["logs"] / "sim.log").read_text()[-2000:])


def test_killing_the_hand_mid_trajectory_leaves_the_planner_unaffected(system):
    ready(system)
    client = system["client"]
    answer = client.execute(client.make_goal(curling_plan(240), robot_hand="allegro"))
    assert answer.ok and answer.published, answer.error_message
    count = len(system["states"])
    assert client.spin_until(lambda: len(system["states"]) > count + 5, 10.0)
    system["sim"].kill()  # mid-trajectory: 8 s of motion at rate_factor 2
    system["sim"].wait(10)
    objects = client.list_objects()  # the planner answers as before
    assert len(objects) >= 12 and client.state == "ready"
    dry = client.execute(client.make_goal(hovering_plan(), robot_hand="allegro",
                                          dry_run=True))
    assert dry.ok, dry.error_message
    restarted = time.monotonic()
    system["sim"] = start_process(SIM_ARGS, system["ros"].domain,
                                  str(system["logs"] / "sim_restarted.log"))
    count = len(system["states"])
    # back at all (the 5 s target is a speed goal: timed by `hoigpt bench stress`, not here)
    assert client.spin_until(lambda: len(system["states"]) > count, 30.0)
    print(f"simulated hand back {time.monotonic() - restarted:.1f} s after its restart")
    assert system["plan"].poll() is None
    again = client.execute(client.make_goal(curling_plan(), robot_hand="allegro"))
    assert again.ok and again.published, again.error_message
    assert again.result.subscribers >= 1  # waited for the restarted hand to match
