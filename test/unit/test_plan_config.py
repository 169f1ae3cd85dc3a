"""config/plan_node.yaml holds exactly the plan node's parameters at their defaults."""

import pytest
import yaml

from hoigpt_ros.nodes import limits as lim
from hoigpt_ros.resources import share_path

pytestmark = pytest.mark.unit


def test_the_parameter_file_matches_the_declared_defaults():
    with open(share_path("config", "plan_node.yaml")) as fh:
        data = yaml.safe_load(fh)
    params = data["hoigpt_plan"]["ros__parameters"]
    expected = {name: spec.default for name, spec in lim.PARAMETERS.items()
                if not isinstance(spec.default, list)}  # string arrays stay commented out
    assert params == expected
    for name, value in params.items():
        assert type(value) is type(lim.PARAMETERS[name].default), name


def test_the_hands_parameter_picks_what_text_goals_are_generated_with():
    from hoigpt_ros.core.errors import InvalidInput
    from hoigpt_ros.nodes.generator_link import HAND_SOURCES, generation_hands
    assert lim.PARAMETERS["hands"].default == "prompt" and "prompt" in HAND_SOURCES
    assert generation_hands("prompt", "left") is None  # the generator reads the text
    assert generation_hands("robot_side", "left") == "left"
    assert generation_hands("both", "right") == "both"
    with pytest.raises(InvalidInput) as err:
        generation_hands("third", "right")
    assert err.value.field == "hands"
