"""Tokenizer recipes: stages trained in order, each from the previous stage's model."""

import json
import os

import pytest
import torch
import yaml

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.models.checkpoint import load_model_dir, read_config
from hoigpt_ros.models.trainer import (load_recipe, parse_config, plan, recipe_path, run_recipe,
                                       train_tokenizer)

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHIPPED = os.path.join(REPO, "models", "default", "tokenizer")

# A tiny model and schedule: a step takes a few tens of milliseconds.
TINY = dict(
    model=dict(width=32, code_dim=32, depth=2, hand_codes=64, object_codes=64, joint_codes=64,
               pointnet_dim=32, num_points=128),
    loss=dict(geo_frames=2, geo_object_points=32, geo_hand_points=32),
    train=dict(steps=6, batch_size=4, warmup_steps=1, val_every=3, val_batches=1,
               ckpt_every=0, log_every=2),
    data=dict(synthetic=dict(sequences=4, frames=64)))


def _write(path, doc):
    with open(path, "w", encoding="utf-8") as fh:
        yaml.safe_dump(doc, fh)
    return str(path)


@pytest.fixture(scope="module")
def tiny_recipe(tmp_path_factory):
    """Three stages: stopped early, codebooks resized and refitted, codebooks frozen."""
    folder = tmp_path_factory.mktemp("configs")
    _write(folder / "tiny.yaml", TINY)
    _write(folder / "refit.yaml", dict(base="tiny.yaml", model=dict(hand_codes=96),
                                       loss=dict(quantize_start_step=2),
                                       train=dict(steps=4, fit_windows=3)))
    _write(folder / "frozen.yaml", dict(base=["tiny.yaml", "refit.yaml"],
                                        loss=dict(quantize_start_step=0, codebook_freeze_step=1),
                                        train=dict(steps=3)))
    stages = [dict(name="first", config="tiny.yaml", stop_at=4),
              dict(name="second", config="refit.yaml"),
              dict(name="third", config="frozen.yaml")]
    recipe = dict(format="hoigpt-tokenizer-recipe", version=1, stages=stages)
    return _write(folder / "recipe.yaml", recipe)


@pytest.fixture(scope="module")
def recipe_run(tiny_recipe, tmp_path_factory):
    """The tiny recipe trained in one go: ``(out_dir, summary)``."""
    torch.set_num_threads(1)
    out = str(tmp_path_factory.mktemp("recipe_run"))
    return out, run_recipe(load_recipe(tiny_recipe), out, progress=False)


def _weights(run_dir):
    model, _, _ = load_model_dir(run_dir)
    return model.state_dict()


def test_recipe_trains_each_stage_from_the_previous_ones_model(tiny_recipe, recipe_run):
    out, summary = recipe_run
    assert summary["status"] == "complete" and summary["model"] == os.path.join(out, "third")
    metas = {name: read_config(os.path.join(out, name))["meta"]
             for name in ("first", "second", "third")}
    assert metas["first"]["step"] == 4 and "initialized_from" not in metas["first"]
    # each stage starts at step 0 of its own schedule from the previous stage's last step
    assert (metas["second"]["initialized_at_step"], metas["second"]["step"]) == (4, 4)
    assert (metas["third"]["initialized_at_step"], metas["third"]["step"]) == (4, 3)
    model, _, _ = load_model_dir(summary["model"])
    assert model.codebook("hand_left").num_codes == 96  # resized where the stage refits
    with open(os.path.join(out, "recipe.jsonl"), encoding="utf-8") as fh:
        log = [json.loads(line) for line in fh]
    assert [(r["stage"], r["from_step"], r["to_step"]) for r in log] == [
        ("first", 0, 4), ("second", 0, 4), ("third", 0, 3)]
    # a finished recipe trains nothing more
    again = run_recipe(load_recipe(tiny_recipe), out, progress=False)
    assert again["status"] == "complete" and again["stages"] == []


def test_an_interrupted_recipe_resumes_to_the_same_model(tiny_recipe, recipe_run, tmp_path):
    recipe = load_recipe(tiny_recipe)
    straight, broken = recipe_run[0], str(tmp_path / "broken")
    paused = run_recipe(recipe, broken, max_minutes=1e-9, progress=False)
    assert paused["status"] == "paused"
    # the first stage half done, as a killed or time-limited run leaves it
    train_tokenizer(recipe.stages[0].doc, os.path.join(broken, "first"), max_steps=2,
                    progress=False)
    assert [row["reached"] for row in plan(recipe, broken)] == [2, None, None]
    summary = run_recipe(recipe, broken, progress=False)
    assert summary["status"] == "complete"
    assert [(r["stage"], r["from_step"]) for r in summary["stages"]] == [
        ("first", 2), ("second", 0), ("third", 0)]
    ours, theirs = _weights(summary["model"]), _weights(os.path.join(straight, "third"))
    assert ours.keys() == theirs.keys()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours)


def _recipe_error(tmp_path, stages, corpora=None):
    doc = dict(format="hoigpt-tokenizer-recipe", stages=stages)
    if corpora is not None:
        doc["corpora"] = corpora
    path = _write(tmp_path / "bad_recipe.yaml", doc)
    with pytest.raises(InvalidInput) as info:
        load_recipe(path)
    return info.value.message


def test_recipe_errors_name_the_key(tiny_recipe, tmp_path):
    configs = os.path.dirname(tiny_recipe)
    tiny = os.path.join(configs, "tiny.yaml")
    _write(os.path.join(configs, "wider.yaml"), dict(base="tiny.yaml", model=dict(width=48)))
    wider = os.path.join(configs, "wider.yaml")
    assert "stages[0].data" in _recipe_error(
        tmp_path, [dict(name="a", config=tiny, data="corpus_x")], dict(corpus_y=dict(num=4)))
    assert "stages[0].stop_at" in _recipe_error(tmp_path, [dict(name="a", config=tiny,
                                                                stop_at=7)])
    message = _recipe_error(tmp_path, [dict(name="a", config=tiny),
                                       dict(name="b", config=wider)])
    assert "stages[1].config" in message and "model.width" in message
    assert "repeat" in _recipe_error(tmp_path, [dict(name="a", config=tiny),
                                                dict(name="a", config=tiny)])
    assert "stages[0].name" in _recipe_error(tmp_path, [dict(name="../a", config=tiny)])
    assert "corpora.c.num" in _recipe_error(tmp_path, [dict(name="a", config=tiny)],
                                            dict(c=dict(num=0)))
    assert "stages[0].step" in _recipe_error(tmp_path, [dict(name="a", config=tiny, step=3)])
    with pytest.raises(InvalidInput, match="recipe"):
        load_recipe(tiny)  # a config is not a recipe
    with pytest.raises(InvalidInput, match="no such recipe"):
        recipe_path("no_such_recipe")


def test_a_corpus_that_is_not_the_recipes_is_refused(tmp_path):
    from hoigpt_ros.data.corpus_io import write_corpus
    from hoigpt_ros.models.synthetic import synthetic_sequences
    from hoigpt_ros.models.trainer.recipe import CorpusSpec, corpus_dir
    write_corpus(synthetic_sequences(2, 16, 0, "train"), str(tmp_path / "corpus_a"),
                 manifest_extra=dict(seed=3))
    assert corpus_dir("corpus_a", CorpusSpec(num=2, seed=3), str(tmp_path)).endswith("corpus_a")
    with pytest.raises(InvalidInput, match="corpora.corpus_a"):
        corpus_dir("corpus_a", CorpusSpec(num=2, seed=1), str(tmp_path))


def test_train_cli_runs_and_plans_a_recipe(tiny_recipe, tmp_path, capsys):
    from hoigpt_ros.cli import main
    out = str(tmp_path / "run")
    code = main(["train", "tokenizer", "--recipe", tiny_recipe, "--out", out, "--dry-run"])
    assert code == 0 and not os.path.exists(out)
    printed = capsys.readouterr().out
    assert "second: refit.yaml" in printed and "from first; not started" in printed
    code = main(["train", "tokenizer", "--recipe", tiny_recipe, "--config", tiny_recipe,
                 "--out", out])
    assert code == 2 and "--config cannot be combined with --recipe" in capsys.readouterr().err
    code = main(["train", "tokenizer", "--dry-run", "--out", out])
    assert code == 2 and "need --recipe" in capsys.readouterr().err


# -------------------------------------------------------- the shipped recipe
def _sections(doc):
    return parse_config({k: v for k, v in doc.items() if k != "meta"})


def test_the_default_recipe_ends_in_the_shipped_models_config():
    recipe = load_recipe(recipe_path("default"))  # the whole chain is checked on loading
    shipped = read_config(SHIPPED)
    last = recipe.stages[-1]
    assert (last.model, last.loss, last.train) == _sections(shipped)
    meta = shipped["meta"]
    # the shipped model started from the second-to-last stage's end, on its corpus
    assert meta["initialized_at_step"] == recipe.stages[-2].stop_at
    corpus = recipe.corpora[last.spec.data]
    assert f"seed {corpus.seed}, {corpus.num} sequences ({last.spec.data})" in meta["data"]
    assert recipe.stages[0].model.hand_codes == 512 and last.model.hand_codes == 1024
