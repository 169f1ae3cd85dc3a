"""Recipes: a tokenizer trained in stages, each stage from the previous stage's model.

A recipe YAML (``format: hoigpt-tokenizer-recipe``; ``config/tokenizer/recipes/``) names
the corpora its stages train on and the stages in order. Each stage is a tokenizer config
trained from the previous stage's model (``--init-from``: weights, codebooks,
normalisation, a new schedule from step 0; the first stage from scratch). ``stop_at``
ends a stage at that step of its config's schedule (the schedule itself, decays
included, stays the config's), so the next stage starts from that step's model.

Every stage trains in ``<out>/<stage name>/`` (an ordinary run directory), so rerunning
a recipe resumes the stage it stopped in and skips the finished ones; the last stage's
directory is the model. ``<out>/recipe.jsonl`` gets one line per stage session (steps,
seconds), the figures a model card's recipe time is added up from.
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import yaml

from ...core.config import require_positive_ints, section_from_mapping
from ...core.errors import InvalidInput
from ..checkpoint import read_config
from ..losses import LossConfig
from ..tokenizer import TokenizerConfig
from .config import STATE_FILE, TrainConfig, load_config, parse_config
from .lineage import model_mismatch


RECIPE_FORMAT = "hoigpt-tokenizer-recipe"


LOG_NAME = "recipe.jsonl"


# A stage's name is its run directory's name.
_STAGE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class CorpusSpec:
    """A procedural corpus a recipe trains on (``hoigpt data synth --num N --seed S``)."""

    num: int = 0
    seed: int = 0


@dataclass
class StageSpec:
    """One entry of a recipe's ``stages`` list."""

    name: str = ""
    config: str = ""             # tokenizer config, relative to the recipe's folder
    data: Optional[str] = None   # a corpus of ``corpora``; None: the config's data section
    stop_at: int = 0             # the step the next stage starts from; 0: train.steps


@dataclass(frozen=True)
class Stage:
    """A validated stage: its spec, resolved config document and parsed sections."""

    spec: StageSpec
    doc: Dict[str, Any]
    model: TokenizerConfig
    loss: LossConfig
    train: TrainConfig

    @property
    def name(self) -> str:
        """Return the stage's run directory name."""
        return self.spec.name

    @property
    def stop_at(self) -> int:
        """Return the last step this stage trains."""
        return self.spec.stop_at or self.train.steps


@dataclass(frozen=True)
class Recipe:
    """A recipe file: its corpora and its stages in training order."""

    path: str
    corpora: Dict[str, CorpusSpec]
    stages: Tuple[Stage, ...]


def recipe_path(name: str) -> str:
    """Resolve ``name``: a recipe YAML path, or a recipe of ``config/tokenizer/recipes/``."""
    if os.path.isfile(name):
        return name
    from ...resources import share_path
    path = share_path("config", "tokenizer", "recipes", f"{name}.yaml", must_exist=False)
    if not path.is_file():
        raise InvalidInput(f"no such recipe file or shipped recipe: {name}", "recipe")
    return str(path)


def load_recipe(path: str) -> Recipe:
    """Read and validate a recipe; every error names the recipe key (``stages[2].data``)."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "recipe") from exc
    if not isinstance(doc, dict) or doc.get("format") != RECIPE_FORMAT:
        raise InvalidInput(f"{path} is not a {RECIPE_FORMAT} file", "recipe")
    unknown = sorted(set(doc) - {"format", "version", "corpora", "stages"})
    if unknown:
        raise InvalidInput(f"unknown key(s) {unknown}", unknown[0])
    corpora = _corpora(doc.get("corpora"))
    entries = doc.get("stages")
    if not isinstance(entries, list) or not entries:
        raise InvalidInput("must be a non-empty list of stages", "stages")
    folder = os.path.dirname(path)
    stages = tuple(_stage(entry, f"stages[{i}]", folder, corpora)
                   for i, entry in enumerate(entries))
    names = [s.name for s in stages]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InvalidInput(f"stage names must be unique, {repeated} repeat", "stages")
    check_chain(stages)
    return Recipe(path, corpora, stages)


def _corpora(data: Any) -> Dict[str, CorpusSpec]:
    if data is not None and not isinstance(data, dict):
        raise InvalidInput(f"must be a mapping, got {type(data).__name__}", "corpora")
    out = {}
    for name, spec in (data or {}).items():
        key = f"corpora.{name}"
        if not isinstance(name, str) or not _STAGE_NAME.match(name):
            raise InvalidInput("must be a folder name (letters, digits, _ . -)", key)
        corpus = section_from_mapping(CorpusSpec, spec, key)
        require_positive_ints(corpus, ("num",), key)
        if not isinstance(corpus.seed, int) or isinstance(corpus.seed, bool):
            raise InvalidInput(f"must be an integer, got {corpus.seed!r}", f"{key}.seed")
        out[name] = corpus
    return out


def _stage(entry: Any, key: str, folder: str, corpora: Dict[str, CorpusSpec]) -> Stage:
    spec = section_from_mapping(StageSpec, entry, key)
    if not isinstance(spec.name, str) or not _STAGE_NAME.match(spec.name):
        raise InvalidInput(f"must be a folder name (letters, digits, _ . -), got "
                           f"{spec.name!r}", f"{key}.name")
    if not isinstance(spec.config, str) or not spec.config:
        raise InvalidInput("must name a tokenizer config", f"{key}.config")
    if spec.data is not None and spec.data not in corpora:
        raise InvalidInput(f"must be one of the recipe's corpora {sorted(corpora)}, got "
                           f"{spec.data!r}", f"{key}.data")
    doc = load_config(os.path.join(folder, spec.config))
    try:
        model, loss, train = parse_config(doc)
    except InvalidInput as exc:
        raise InvalidInput(f"{spec.config}: {exc.message}", f"{key}.config") from exc
    stop = spec.stop_at
    if not isinstance(stop, int) or isinstance(stop, bool) or not 0 <= stop <= train.steps:
        raise InvalidInput(f"must be a step in 1..{train.steps} (train.steps), or 0 for the "
                           f"last, got {stop!r}", f"{key}.stop_at")
    return Stage(spec, doc, model, loss, train)


def check_chain(stages: Tuple[Stage, ...]) -> None:
    """Raise InvalidInput unless every stage may start from the previous one's model.

    The rules are :func:`~.lineage.initial_model`'s, checked before any training: the
    ``model`` sections agree except in what a fine-tune may change.
    """
    for index in range(1, len(stages)):
        before, stage = stages[index - 1], stages[index]
        key = model_mismatch(before.model, stage.model, stage.loss.quantize_start_step > 0)
        if key is not None:
            raise InvalidInput(
                f"{stage.name} has model.{key}={getattr(stage.model, key)!r}, "
                f"{before.name} {getattr(before.model, key)!r}: it cannot start from "
                f"{before.name}'s model", f"stages[{index}].config")


def corpus_dir(name: str, spec: CorpusSpec, root: str, progress: bool = True) -> str:
    """Return the corpus ``root/name``, generating it when missing; a foreign one is refused."""
    path = os.path.join(root, name)
    manifest_path = os.path.join(path, "manifest.json")
    if not os.path.isfile(manifest_path):
        from ...data.procedural import synthesize_corpus
        synthesize_corpus(path, spec.num, seed=spec.seed, progress=progress)
        return path
    with open(manifest_path, encoding="utf-8") as fh:
        manifest = json.load(fh)
    found = (manifest.get("seed"), (manifest.get("counts") or {}).get("sequences"))
    if found != (spec.seed, spec.num):
        raise InvalidInput(f"{path} holds seed {found[0]}, {found[1]} sequences; the recipe "
                           f"wants seed {spec.seed}, {spec.num}", f"corpora.{name}")
    return path


def stage_step(run_dir: str) -> Optional[int]:
    """Return the step a stage's run directory has reached (None: not started)."""
    if not os.path.isfile(os.path.join(run_dir, STATE_FILE)):
        return None
    return int((read_config(run_dir).get("meta") or {}).get("step", 0))


def plan(recipe: Recipe, out_dir: str) -> List[Dict[str, Any]]:
    """Each stage's run directory, start, step reached and stop, without training."""
    rows, before = [], None
    for stage in recipe.stages:
        run_dir = os.path.join(out_dir, stage.name)
        rows.append(dict(name=stage.name, config=stage.spec.config, data=stage.spec.data,
                         run_dir=run_dir, reached=stage_step(run_dir), stop_at=stage.stop_at,
                         steps=stage.train.steps, init_from=before))
        before = stage.name
    return rows


def run_recipe(recipe: Recipe, out_dir: str, corpora_dir: Optional[str] = None,
               max_minutes: Optional[float] = None, progress: bool = True) -> Dict[str, Any]:
    """Train (or resume) every stage in order; returns ``{status, model, stages}``.

    ``corpora_dir`` holds the recipe's corpora by name (default ``<out>/corpora``);
    ``max_minutes`` bounds the whole recipe, which then stops resumably.
    """
    from .loop import train_tokenizer
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise InvalidInput("a recipe trains in one process (torchrun: train one stage's "
                           "config with --init-from instead)", "recipe")
    corpora_dir = corpora_dir or os.path.join(out_dir, "corpora")
    deadline = time.time() + 60.0 * max_minutes if max_minutes else None
    done: List[Dict[str, Any]] = []
    before: Optional[str] = None
    for stage in recipe.stages:
        run_dir = os.path.join(out_dir, stage.name)
        reached = stage_step(run_dir)
        if reached is None or reached < stage.stop_at:
            left = None if deadline is None else (deadline - time.time()) / 60.0
            if left is not None and left <= 0:
                return dict(status="paused", model=run_dir, stages=done)
            data = (corpus_dir(stage.spec.data, recipe.corpora[stage.spec.data], corpora_dir,
                               progress) if stage.spec.data else None)
            summary = train_tokenizer(stage.doc, run_dir, data, reached is not None, left,
                                      stage.stop_at - (reached or 0), progress,
                                      init_from=before if reached is None else None)
            record = dict(stage=stage.name, from_step=reached or 0, to_step=summary["step"],
                          seconds=round(summary["seconds"], 1))
            _log(out_dir, record)
            done.append(record)
            if summary["step"] < stage.stop_at:
                return dict(status="paused", model=run_dir, stages=done)
        before = run_dir
    return dict(status="complete", model=before, stages=done)


def _log(out_dir: str, record: Dict[str, Any]) -> None:
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, LOG_NAME), "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")
