"""``ros2 launch`` entities of the bring-up (:mod:`.bringup`), for the files in ``launch/``.

Imports ``launch`` and ``launch_ros``: only the launch files use this module.
"""

from __future__ import annotations

from typing import List

from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ..resources import share_path
from .bringup import ARGUMENTS, bringup_nodes


def nodes_and_arguments(sim: bool) -> List[object]:
    """Declare every shared argument and one ``launch_ros`` Node per bring-up node."""
    entities: List[object] = [
        DeclareLaunchArgument(a.name, default_value=a.default, description=a.description,
                              **({"choices": list(a.choices)} if a.choices else {}))
        for a in ARGUMENTS]
    for spec in bringup_nodes(sim):
        parameters: list = [str(share_path("config", spec.params_file))] if spec.params_file \
            else []
        parameters.append({param: LaunchConfiguration(argument)
                           for param, argument in spec.overrides.items()})
        entities.append(Node(package="hoigpt_ros", executable=spec.executable,
                             name=spec.name, namespace=LaunchConfiguration("namespace"),
                             output="screen", parameters=parameters,
                             remappings=list(spec.remaps.items()),
                             arguments=["--ros-args", "--log-level",
                                        LaunchConfiguration("log_level")]))
    return entities
