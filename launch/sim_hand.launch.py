"""Bring up the simulated MuJoCo robot hand for testing plans over DDS.

    ros2 launch hoigpt_ros sim_hand.launch.py hand:=allegro side:=right rate_factor:=1.0

The node subscribes to ``joint_trajectory`` and publishes ``joint_states``,
``object_pose`` and a latched ``status`` (``ready`` once the scene is built), all
relative to the launch namespace. ``use_sim_time:=true`` makes it follow ``/clock``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    args = [
        DeclareLaunchArgument("hand", default_value="allegro",
                              description="robot hand name or path to a hand YAML"),
        DeclareLaunchArgument("side", default_value="right", description="right or left"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulated seconds per wall-clock second"),
        DeclareLaunchArgument("object_id", default_value="",
                              description="library object placed in the scene ('' = none)"),
        DeclareLaunchArgument("namespace", default_value="", description="node namespace"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="follow /clock instead of the wall clock"),
    ]
    sim_hand = Node(
        package="hoigpt_ros", executable="sim_hand_node", name="sim_hand",
        namespace=LaunchConfiguration("namespace"), output="screen",
        parameters=[{
            "hand": LaunchConfiguration("hand"),
            "side": LaunchConfiguration("side"),
            "rate_factor": LaunchConfiguration("rate_factor"),
            "object_id": LaunchConfiguration("object_id"),
            "use_sim_time": LaunchConfiguration("use_sim_time"),
        }])
    return LaunchDescription(args + [sim_hand])
