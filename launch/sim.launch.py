"""The plan node and a simulated MuJoCo hand, wired for testing plans end to end.

    ros2 launch hoigpt_ros sim.launch.py hand:=allegro side:=right

``plan_node`` serves ``execute_hoi`` and publishes verified plans on
``joint_trajectory``, which ``sim_hand_node`` follows, publishing ``joint_states``.
The plan node reads its limits and defaults from ``config/plan_node.yaml`` (``plan_params``);
both nodes announce readiness on their latched ``status`` topic. ``use_sim_time:=true``
makes the simulated hand follow ``/clock``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    hand = LaunchConfiguration("hand")
    side = LaunchConfiguration("side")
    sim_time = LaunchConfiguration("use_sim_time")
    params = os.path.join(get_package_share_directory("hoigpt_ros"), "config",
                          "plan_node.yaml")
    args = [
        DeclareLaunchArgument("hand", default_value="allegro",
                              description="robot hand name or path to a hand YAML"),
        DeclareLaunchArgument("side", default_value="right", description="right or left"),
        DeclareLaunchArgument("model_dir", default_value="",
                              description="model directory ('' = embedded default)"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulated seconds per clock second"),
        DeclareLaunchArgument("plan_params", default_value=params,
                              description="ros__parameters file of the plan node"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="follow /clock instead of the wall clock"),
    ]
    plan = Node(package="hoigpt_ros", executable="plan_node", name="hoigpt_plan",
                output="screen",
                parameters=[LaunchConfiguration("plan_params"),
                            {"default_hand": hand, "default_side": side,
                             "model_dir": LaunchConfiguration("model_dir"),
                             "use_sim_time": sim_time}])
    sim = Node(package="hoigpt_ros", executable="sim_hand_node", name="sim_hand",
               output="screen",
               parameters=[{"hand": hand, "side": side,
                            "rate_factor": LaunchConfiguration("rate_factor"),
                            "use_sim_time": sim_time}])
    return LaunchDescription(args + [plan, sim])
