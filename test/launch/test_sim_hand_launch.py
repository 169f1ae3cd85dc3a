"""launch_testing: the sim hand launch file brings up a node that publishes joint states.

Standard launch_testing form. The registry wheels used by ``make setup`` carry no
``launch_testing``; there the test is skipped with that reason, and
``test/integration/test_sim_hand_dds.py`` covers the same scenario by starting the
node executable as a process and talking to it over DDS.
"""

import os
import unittest

import pytest

launch_testing = pytest.importorskip(
    "launch_testing", reason="launch_testing is not installed (not published as a wheel); "
    "the same scenario runs in test/integration/test_sim_hand_dds.py")

import launch  # noqa: E402
import launch_ros  # noqa: E402
import launch_testing.actions  # noqa: E402
import rclpy  # noqa: E402
from launch.launch_description_sources import PythonLaunchDescriptionSource  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

pytestmark = pytest.mark.launch
LAUNCH_FILE = os.path.join(os.path.dirname(__file__), "..", "..", "launch",
                           "sim_hand.launch.py")


@pytest.mark.launch_test
def generate_test_description():
    include = launch.actions.IncludeLaunchDescription(
        PythonLaunchDescriptionSource(LAUNCH_FILE),
        launch_arguments={"hand": "allegro", "rate_factor": "4.0"}.items())
    assert launch_ros  # the Node action used by the launch file
    return launch.LaunchDescription([include, launch_testing.actions.ReadyToTest()])


class TestJointStates(unittest.TestCase):
    def test_joint_states_published(self):
        rclpy.init()
        node = rclpy.create_node("launch_test_listener")
        received = []
        node.create_subscription(JointState, "joint_states", received.append, 10)
        try:
            for _ in range(200):
                rclpy.spin_once(node, timeout_sec=0.1)
                if received:
                    break
            self.assertTrue(received, "no joint_states within 20 s")
            self.assertEqual(len(received[0].name), 16)
        finally:
            node.destroy_node()
            rclpy.shutdown()
