"""ament_python package hoigpt_ros (the repository root)."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "hoigpt_ros"


def tree(folder: str) -> list:
    """(install dir, files) pairs for every file under ``folder``, kept in place."""
    pairs = {}
    for path in glob(os.path.join(folder, "**", "*"), recursive=True):
        if os.path.isfile(path) and "__pycache__" not in path:
            dest = os.path.join("share", PACKAGE, os.path.dirname(path))
            pairs.setdefault(dest, []).append(path)
    return sorted(pairs.items())


NODES = [
    "hoigpt_generator = hoigpt_ros.nodes.generator_node:main",
    "hoigpt_captioner = hoigpt_ros.nodes.captioner_node:main",
    "hoigpt_planner = hoigpt_ros.nodes.plan_node:main",
    "hoigpt_sim_hand = hoigpt_ros.nodes.sim_hand_node:main",
    "plan_node = hoigpt_ros.nodes.plan_node:main",
    "sim_hand_node = hoigpt_ros.nodes.sim_hand_node:main",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ] + tree("launch") + tree("config") + tree("sim") + tree("models"),
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="HOIGPT-ROS maintainers",
    maintainer_email="maintainers@hoigpt-ros.invalid",
    description="HOIGPT hand-object interaction generation for ROS 2 robots.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["hoigpt = hoigpt_ros.cli:main"] + NODES},
)
