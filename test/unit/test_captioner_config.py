"""config/captioner_node.yaml holds exactly the captioner node's parameters at their defaults."""

import pytest
import yaml

from hoigpt_ros.resources import share_path

pytest.importorskip("rclpy", reason="rclpy missing: run `make setup`")
pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")
from hoigpt_ros.nodes.captioner_node import PARAMETERS  # noqa: E402
from hoigpt_ros.runtime.segmentation import SegmentationConfig  # noqa: E402

pytestmark = pytest.mark.unit


def test_the_parameter_file_matches_the_declared_defaults():
    with open(share_path("config", "captioner_node.yaml")) as fh:
        params = yaml.safe_load(fh)["hoigpt_captioner"]["ros__parameters"]
    expected = {name: spec.default for name, spec in PARAMETERS.items()
                if not isinstance(spec.default, list)}
    assert params == expected
    for name, value in params.items():
        assert type(value) is type(PARAMETERS[name].default), name


def test_the_segmentation_defaults_are_the_node_defaults():
    config = SegmentationConfig.from_values({n: s.default for n, s in PARAMETERS.items()})
    assert config == SegmentationConfig()
