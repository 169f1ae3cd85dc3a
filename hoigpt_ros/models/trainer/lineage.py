"""Where a run starts from: a model directory's weights (fine-tuning) or a branched run."""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import asdict
from typing import Any, Dict, Mapping, Optional, Tuple

import torch

from ...core.errors import InvalidInput
from ..checkpoint import load_model_dir, read_config, save_model_dir
from ..features import Normalizer
from ..quantizer import EMACodebook
from ..tokenizer import HOITokenizer, TokenizerConfig
from .config import METRICS_FILE, STATE_FILE, parse_config


LINEAGE_KEYS = ("initialized_from", "initialized_at_step")


def initial_model(source: str, model_cfg: TokenizerConfig, refit_codebooks: bool = False
                  ) -> Tuple[HOITokenizer, Normalizer, Dict[str, Any]]:
    """Weights, codebooks, normalisation and lineage of model directory ``source``.

    The new run gets a fresh optimizer and schedule (step 0) and keeps the source's
    normalisation, which its weights were trained with. The config's ``model`` section
    must equal the source's but for ``CODEBOOK_UPDATE_KEYS`` (the codebooks' EMA decay
    and dead-code threshold, which the new run uses) and, when the new run refits its
    codebooks by k-means (``refit_codebooks``: ``loss.quantize_start_step`` > 0), for
    ``CODEBOOK_SIZE_KEYS``: a codebook whose size changes starts empty and is fitted at
    that step. ``model.decoder_context`` may grow: the added blocks start as the
    identity. The first other key that differs is named in the error. The lineage
    (``LINEAGE_KEYS``: the source's name and step) goes into the run's meta.
    """
    if not os.path.isdir(source):
        raise InvalidInput(f"no such model directory: {source}", "init_from")
    model, normalizer, saved = load_model_dir(source)
    theirs, ours = asdict(model.config), asdict(model_cfg)
    key = model_mismatch(model.config, model_cfg, refit_codebooks)
    if key is not None:
        hint = (" (a codebook size may change only with loss.quantize_start_step > 0)"
                if key in CODEBOOK_SIZE_KEYS else "")
        raise InvalidInput(f"{source} has {key}={theirs[key]!r}, this config "
                           f"{ours[key]!r}: fine-tuning needs the same model{hint}",
                           f"model.{key}")
    if any(theirs[key] != ours[key] for key in CODEBOOK_SIZE_KEYS + ("decoder_context",)):
        model = _rebuilt_model(model, model_cfg)
    model.config = model_cfg  # the codebooks update as the new config says
    for key in model.token_keys:
        codebook = model.codebook(key)
        codebook.mu, codebook.reset_threshold = model_cfg.ema_mu, model_cfg.reset_threshold
    lineage = dict(zip(LINEAGE_KEYS, (describe_run(source),
                                      (saved.get("meta") or {}).get("step"))))
    return model, normalizer, lineage


def model_mismatch(theirs: TokenizerConfig, ours: TokenizerConfig, refit_codebooks: bool
                   ) -> Optional[str]:
    """Return the first ``model`` key a run from a ``theirs`` model may not set to ``ours``.

    Free to differ: ``CODEBOOK_UPDATE_KEYS``, ``CODEBOOK_SIZE_KEYS`` when the run refits
    its codebooks, and a ``decoder_context`` that grows. None when nothing else differs.
    """
    old, new = asdict(theirs), asdict(ours)
    free = CODEBOOK_UPDATE_KEYS + (CODEBOOK_SIZE_KEYS if refit_codebooks else ())
    if new["decoder_context"] >= old["decoder_context"]:
        free += ("decoder_context",)
    return next((key for key in new if old[key] != new[key] and key not in free), None)


def _rebuilt_model(source: HOITokenizer, model_cfg: TokenizerConfig) -> HOITokenizer:
    """Build a ``model_cfg`` model holding ``source``'s weights and same-size codebooks.

    The resized codebooks stay uninitialised (they are fitted before use); decoder
    context blocks ``source`` lacks keep their identity initialisation.
    """
    model = HOITokenizer(model_cfg)
    old = dict(source.named_modules())
    resized = tuple(f"{name}." for name, module in model.named_modules()
                    if isinstance(module, EMACodebook) and module.num_codes != old[name].num_codes)
    theirs = source.state_dict()
    model.load_state_dict({k: v if k.startswith(resized) or k not in theirs else theirs[k]
                           for k, v in model.state_dict().items()})
    return model.train(source.training)


# Model keys a fine-tune may change: how the EMA codebooks update, not what they hold.
CODEBOOK_UPDATE_KEYS = ("ema_mu", "reset_threshold")


# ... and, when it refits them by k-means, how many codes they hold.
CODEBOOK_SIZE_KEYS = ("hand_codes", "object_codes", "joint_codes")


# Loss weights that act only from ``geo_start_step`` on: runs that differ only in these
# compute exactly the same steps before it, so one may branch from the other there.
GEOMETRIC_WEIGHTS = ("penetration", "contact_approach", "contact_region")


def branch_run(source: str, out_dir: str, doc: Mapping[str, Any]) -> int:
    """Start ``out_dir`` (config ``doc``) from the checkpoint of run ``source``.

    Exact, not an approximation: allowed only when ``doc`` differs from the source's
    config in the geometric loss weights (and ``train.steps``, ``train.keep_steps``)
    alone and the source has not passed ``geo_start_step``, so the steps so far are the
    ones ``doc`` would have computed. The Table 3 geometric ablations share their
    reconstruction phase this way.
    Returns the step the branch starts at; bad combinations raise InvalidInput.
    """
    state_path = os.path.join(source, STATE_FILE)
    if not os.path.isfile(state_path):
        raise InvalidInput(f"{source} has no {STATE_FILE} to branch from", "branch_from")
    if os.path.exists(os.path.join(out_dir, STATE_FILE)):
        raise InvalidInput(f"{out_dir} already holds a run", "out")
    saved = read_config(source)
    new = {k: v for k, v in dict(doc).items() if k not in ("format", "version", "meta")}
    old_parts, new_parts = parse_config(saved), parse_config(new)
    old_loss, new_loss = (asdict(p[1]) for p in (old_parts, new_parts))
    old_train, new_train = (dict(asdict(p[2]), steps=0, keep_steps=[])  # no effect on weights
                            for p in (old_parts, new_parts))
    same = (old_parts[0] == new_parts[0] and old_train == new_train
            and all(old_loss[k] == new_loss[k] for k in old_loss if k not in GEOMETRIC_WEIGHTS)
            and (saved.get("data") or {}) == (new.get("data") or {}))
    if not same:
        raise InvalidInput(f"{source} differs from this config in more than the geometric "
                           f"loss weights {GEOMETRIC_WEIGHTS}", "branch_from")
    step = int(torch.load(state_path, map_location="cpu", weights_only=True)["step"])
    if step > new_parts[1].geo_start_step:
        raise InvalidInput(f"{source} is at step {step}, past geo_start_step "
                           f"{new_parts[1].geo_start_step}: the runs already differ",
                           "branch_from")
    model, normalizer, _ = load_model_dir(source)
    meta = dict(saved.get("meta") or {}, branched_from=describe_run(source), step=step,
                status="paused")
    os.makedirs(out_dir, exist_ok=True)
    save_model_dir(out_dir, model, normalizer, new, meta)
    for name in (STATE_FILE, METRICS_FILE):
        if os.path.isfile(os.path.join(source, name)):
            shutil.copyfile(os.path.join(source, name), os.path.join(out_dir, name))
    return step


def describe_run(run_dir: str) -> str:
    """Name a run by its config name (never by a local path)."""
    return str(read_config(run_dir).get("name") or os.path.basename(os.path.normpath(run_dir)))


def describe(doc: Mapping[str, Any]) -> Dict[str, Any]:
    """Parameter counts of the model a config builds (for docs and the bench)."""
    model_cfg, loss_cfg, train_cfg = parse_config(doc)
    model = HOITokenizer(model_cfg)
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    frozen = sum(p.numel() for p in model.parameters() if not p.requires_grad)
    return dict(trainable=trainable, frozen=frozen, model=asdict(model_cfg),
                downsample=model_cfg.downsample, steps=train_cfg.steps,
                log10_params=math.log10(max(trainable, 1)))
