"""launch_testing: `hoigpt_bringup.launch.py` starts the generator, planner and captioner,
and each announces ready.

Standard launch_testing form. The registry wheels used by ``make setup`` carry no
``launch_testing``; there the test is skipped with that reason, and
``test/integration/test_serve_bringup.py`` runs the same scenario through
``hoigpt serve`` (the same nodes, YAML and arguments as child processes) over DDS.
"""

import unittest

import pytest

launch_testing = pytest.importorskip(
    "launch_testing", reason="launch_testing is not installed (not published as a wheel); "
    "the same scenario runs in test/integration/test_serve_bringup.py")

import launch_ros  # noqa: E402

from .bringup_check import check_every_node_ready, description  # noqa: E402

pytestmark = pytest.mark.launch


@pytest.mark.launch_test
def generate_test_description():
    assert launch_ros  # the Node action used by the launch file
    return description("hoigpt_bringup.launch.py")


class TestBringup(unittest.TestCase):
    def test_every_node_ready(self):
        check_every_node_ready(self, sim=False)
