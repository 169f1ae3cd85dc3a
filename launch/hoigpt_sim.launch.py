"""HOIGPT-ROS bring-up plus the simulated MuJoCo hand: language in, a hand that moves.

    ros2 launch hoigpt_ros hoigpt_sim.launch.py hand:=allegro side:=right

The generator, planner and captioner of ``hoigpt_bringup.launch.py`` and ``sim_hand``,
which follows the planner's ``joint_trajectory`` and publishes ``joint_states``; the
same arguments (:data:`hoigpt_ros.nodes.bringup.ARGUMENTS`). ``hoigpt serve --sim``
starts the same set without ``ros2 launch``.
"""

from launch import LaunchDescription

from hoigpt_ros.nodes.bringup_launch import nodes_and_arguments


def generate_launch_description() -> LaunchDescription:
    """Return the bring-up with the simulated hand."""
    return LaunchDescription(nodes_and_arguments(sim=True))
