"""HOIGPT-ROS bring-up: generator, planner and captioner (no simulated hand).

    ros2 launch hoigpt_ros hoigpt_bringup.launch.py hand:=allegro side:=right

The arguments and nodes are those of :mod:`hoigpt_ros.nodes.bringup` (``hoigpt serve``
starts the same set as child processes where ``ros2 launch`` is not installed); each
node reads its ``config/<node>.yaml`` (``ros__parameters`` form) and the overrides the
arguments name. ``hoigpt_sim.launch.py`` adds the simulated MuJoCo hand.
"""

from launch import LaunchDescription

from hoigpt_ros.nodes.bringup_launch import nodes_and_arguments


def generate_launch_description() -> LaunchDescription:
    """Return the bring-up without the simulated hand."""
    return LaunchDescription(nodes_and_arguments(sim=False))
