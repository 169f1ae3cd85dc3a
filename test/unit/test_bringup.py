"""The bring-up description shared by the launch files and ``hoigpt serve``."""

import pytest
import yaml

from hoigpt_ros.core.errors import HOIError
from hoigpt_ros.nodes.bringup import ARGUMENTS, DEFAULTS, bringup_nodes, parse_arguments, \
    ros_arguments
from hoigpt_ros.resources import share_path

pytestmark = pytest.mark.unit


def test_every_node_has_its_yaml_keyed_by_its_name():
    for spec in bringup_nodes(sim=True):
        if spec.params_file:
            with open(share_path("config", spec.params_file)) as fh:
                doc = yaml.safe_load(fh)
            assert list(doc) == [spec.name], spec.params_file
            declared = set(doc[spec.name]["ros__parameters"])
            for param in spec.overrides:  # every override names a real parameter
                assert param in declared or param == "use_sim_time", (spec.name, param)
        assert set(spec.overrides.values()) <= set(DEFAULTS)


def test_sim_adds_the_simulated_hand_only():
    names = [s.name for s in bringup_nodes(sim=False)]
    assert names == ["hoigpt_generator", "hoigpt_plan", "hoigpt_captioner"]
    assert [s.name for s in bringup_nodes(sim=True)] == names + ["sim_hand"]


def test_no_service_has_two_servers_in_one_namespace():
    remapped = {spec.name: dict(spec.remaps) for spec in bringup_nodes(sim=True)}
    assert remapped["hoigpt_generator"]["list_objects"] != "list_objects"
    assert remapped["hoigpt_captioner"]["caption_hoi"] != "caption_hoi"


def test_arguments_parse_over_the_defaults_and_name_bad_ones():
    values = parse_arguments(["hand:=leap", "side:=left"])
    assert values["hand"] == "leap" and values["side"] == "left"
    assert values["generator"] == DEFAULTS["generator"]
    with pytest.raises(HOIError, match="unknown launch argument 'hnad'"):
        parse_arguments(["hnad:=leap"])
    with pytest.raises(HOIError, match="side: must be one of"):
        parse_arguments(["side:=up"])
    with pytest.raises(HOIError, match="expected name:=value"):
        parse_arguments(["hand=leap"])
    assert all(a.description for a in ARGUMENTS)


def test_ros_arguments_carry_name_namespace_yaml_overrides_and_remaps():
    spec = next(s for s in bringup_nodes() if s.name == "hoigpt_plan")
    words = ros_arguments(spec, parse_arguments(["hand:=shadow", "namespace:=robot1/"]),
                          "/cfg/plan_node.yaml")
    text = " ".join(words)
    assert words[0] == "--ros-args" and "-r __node:=hoigpt_plan" in text
    assert "-r __ns:=/robot1" in text and "--params-file /cfg/plan_node.yaml" in text
    assert "-p default_hand:=shadow" in text and "model_dir" not in text  # '' keeps the YAML
    generator = next(s for s in bringup_nodes() if s.name == "hoigpt_generator")
    assert "-r list_objects:=generator/list_objects" in " ".join(
        ros_arguments(generator, DEFAULTS, ""))
