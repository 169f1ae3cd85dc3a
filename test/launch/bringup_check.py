"""Shared body of the launch_testing tests of the bring-up launch files."""

import json
import os

import launch
import launch_testing.actions
import rclpy
from launch.launch_description_sources import PythonLaunchDescriptionSource
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from hoigpt_ros.nodes.bringup import bringup_nodes
from hoigpt_ros.nodes.spin import latched_qos

LAUNCH_DIR = os.path.join(os.path.dirname(__file__), "..", "..", "launch")


def description(launch_file: str) -> launch.LaunchDescription:
    """Include ``launch/<launch_file>`` with the Allegro hand, then ReadyToTest."""
    include = launch.actions.IncludeLaunchDescription(
        PythonLaunchDescriptionSource(os.path.join(LAUNCH_DIR, launch_file)),
        launch_arguments={"hand": "allegro", "rate_factor": "4.0"}.items())
    return launch.LaunchDescription([include, launch_testing.actions.ReadyToTest()])


def check_every_node_ready(case, sim: bool) -> None:
    """Assert that every bring-up node says ready (and, with ``sim``, joint states flow)."""
    rclpy.init()
    node = rclpy.create_node("launch_test_listener")
    states, joints = {}, []

    def on_status(msg):
        data = json.loads(msg.data)
        states[data.get("node", "").rsplit("/", 1)[-1]] = data.get("state")
    node.create_subscription(String, "status", on_status, latched_qos(20))
    node.create_subscription(JointState, "joint_states", joints.append, 10)
    wanted = [spec.name for spec in bringup_nodes(sim=sim)]
    try:
        for _ in range(2400):  # 240 s: the language model loads in each node
            rclpy.spin_once(node, timeout_sec=0.1)
            if all(states.get(n) == "ready" for n in wanted) and (joints or not sim):
                break
        case.assertEqual({n: states.get(n) for n in wanted}, {n: "ready" for n in wanted})
        if sim:
            case.assertEqual(len(joints[0].name), 16)
    finally:
        node.destroy_node()
        rclpy.shutdown()
