"""The plan node and a simulated MuJoCo hand, wired for testing plans end to end.

    ros2 launch hoigpt_ros sim.launch.py hand:=allegro side:=right

``plan_node`` serves ``execute_hoi`` and publishes verified plans on
``joint_trajectory``, which ``sim_hand_node`` follows, publishing ``joint_states``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    hand = LaunchConfiguration("hand")
    side = LaunchConfiguration("side")
    args = [
        DeclareLaunchArgument("hand", default_value="allegro",
                              description="robot hand name or path to a hand YAML"),
        DeclareLaunchArgument("side", default_value="right", description="right or left"),
        DeclareLaunchArgument("model_dir", default_value="",
                              description="model directory ('' = embedded default)"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulated seconds per wall-clock second"),
    ]
    plan = Node(package="hoigpt_ros", executable="plan_node", name="hoigpt_plan",
                output="screen",
                parameters=[{"default_hand": hand, "default_side": side,
                             "model_dir": LaunchConfiguration("model_dir")}])
    sim = Node(package="hoigpt_ros", executable="sim_hand_node", name="sim_hand",
               output="screen",
               parameters=[{"hand": hand, "side": side,
                            "rate_factor": LaunchConfiguration("rate_factor")}])
    return LaunchDescription(args + [plan, sim])
