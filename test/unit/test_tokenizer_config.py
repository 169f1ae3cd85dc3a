"""The tokenizer configs of config/tokenizer/: components, stages, the shipped default."""

import glob
import os

import pytest
import yaml

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.models.checkpoint import read_config
from hoigpt_ros.models.refine import RefineConfig
from hoigpt_ros.models.trainer import RECIPE_FORMAT, load_config, parse_config

pytestmark = pytest.mark.unit

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIGS = os.path.join(REPO, "config", "tokenizer")
STAGE1 = os.path.join(CONFIGS, "stages", "stage01_reconstruction.yaml")


def _config(name):
    return load_config(os.path.join(CONFIGS, name))


def _all_configs():
    paths = sorted(glob.glob(os.path.join(CONFIGS, "**", "*.yaml"), recursive=True))
    return [p for p in paths if yaml.safe_load(open(p, encoding="utf-8")).get(
        "format") != RECIPE_FORMAT]


def _base_depth(path):
    with open(path, encoding="utf-8") as fh:
        bases = yaml.safe_load(fh).get("base") or []
    bases = [bases] if isinstance(bases, str) else bases
    return max((1 + _base_depth(os.path.join(os.path.dirname(path), b)) for b in bases),
               default=0)


def test_default_yaml_is_the_shipped_models_config():
    shipped = read_config(os.path.join(REPO, "models", "default", "tokenizer"))
    default = _config("default.yaml")
    assert parse_config(default) == parse_config({k: v for k, v in shipped.items()
                                                  if k != "meta"})
    assert RefineConfig.from_dict(default["refine"]) == RefineConfig.from_dict(shipped["refine"])
    assert default["model"]["hand_codes"] == default["model"]["object_codes"] == 1024
    assert (default["name"], default["description"]) == (shipped["name"],
                                                         shipped["description"])


def test_every_config_parses_through_a_short_base_chain():
    paths = _all_configs()
    assert len(paths) > 20
    for path in paths:
        parse_config(load_config(path))  # raises InvalidInput naming the key
        # components, stages over them, variants over a stage: nothing deeper
        assert _base_depth(path) <= 3, path


def test_ablation_configs_differ_from_stage_one_only_where_they_should():
    base = load_config(STAGE1)
    joint, naive = _config("ablation_joint.yaml"), _config("ablation_naive.yaml")
    nopen, nocon = _config("ablation_no_penetration.yaml"), _config("ablation_no_contact.yaml")
    assert joint["model"] == dict(base["model"], architecture="joint")
    assert joint["loss"] == base["loss"] and joint["train"] == base["train"]
    assert naive["model"] == dict(base["model"], cross_condition=False)
    assert nopen["loss"] == dict(base["loss"], penetration=0.0)
    assert nocon["loss"] == dict(base["loss"], contact_approach=0.0, contact_region=0.0)
    assert base["model"]["hand_codes"] == 512 and base["model"]["down_t"] == 2
    short = _config("short.yaml")
    for name in ("joint", "naive", "no_penetration", "no_contact"):
        twin, full = _config(f"short_{name}.yaml"), _config(f"ablation_{name}.yaml")
        assert twin["train"] == short["train"]
        assert twin["model"] == full["model"]
        assert twin["loss"] == dict(full["loss"], geo_start_step=short["loss"]["geo_start_step"])


def test_bases_merge_in_order_and_a_cycle_is_refused(tmp_path):
    def write(name, doc):
        with open(tmp_path / name, "w", encoding="utf-8") as fh:
            yaml.safe_dump(doc, fh)
        return str(tmp_path / name)

    write("a.yaml", dict(model=dict(width=32, depth=2)))
    write("b.yaml", dict(model=dict(width=48), loss=dict(commit=0.5)))
    doc = load_config(write("c.yaml", dict(base=["a.yaml", "b.yaml"], loss=dict(commit=0.1))))
    assert doc == dict(model=dict(width=48, depth=2), loss=dict(commit=0.1))
    write("loop1.yaml", dict(base="loop2.yaml"))
    write("loop2.yaml", dict(base=["a.yaml", "loop1.yaml"]))
    with pytest.raises(InvalidInput, match="includes itself"):
        load_config(str(tmp_path / "loop1.yaml"))
    with pytest.raises(InvalidInput, match="base"):
        load_config(write("bad.yaml", dict(base=[3])))
    with pytest.raises(InvalidInput, match="cannot read"):
        load_config(write("missing.yaml", dict(base="nope.yaml")))
