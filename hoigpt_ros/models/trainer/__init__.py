"""Training of the tokenizer from a YAML config, resumable, single-process or DDP.

Run as ``hoigpt train tokenizer --config config/tokenizer/default.yaml --data CORPUS
--out RUN_DIR`` (one config), ``hoigpt train tokenizer --recipe default --out DIR`` (a
recipe's stages in order, :mod:`.recipe`) or, for several processes, ``torchrun
--nproc_per_node=N -m hoigpt_ros train tokenizer ...`` (the ``WORLD_SIZE``/``RANK``
variables torchrun sets select DDP; gloo on CPU, NCCL on GPUs).

Determinism: every random draw of a step (batch order, MAE masks, codebook resets,
geometric-loss frame picks) comes from generators seeded by ``(seed, step, rank)``,
so a run resumed from a checkpoint continues exactly as an uninterrupted one would.
The run directory is a model directory (see :mod:`hoigpt_ros.models.checkpoint`) plus
``train_state.pt`` (optimizer state, step; read with ``weights_only=True``),
``train.log`` and ``metrics.jsonl``.
"""

from __future__ import annotations

from .config import (LOGGER, LOG_FILE, METRICS_FILE, STATE_FILE, TRAINABLE, TrainConfig,
                     load_config, parse_config)
from .data import BatchOrder, WindowBatches, describe_corpus, load_sequences, setup_distributed
from .lineage import (CODEBOOK_SIZE_KEYS, CODEBOOK_UPDATE_KEYS, GEOMETRIC_WEIGHTS, LINEAGE_KEYS,
                      branch_run, describe, describe_run, initial_model, model_mismatch)
from .loop import FIT_ITERATIONS, TokenizerTrainer, train_tokenizer
from .recipe import (RECIPE_FORMAT, Recipe, Stage, check_chain, load_recipe, plan, recipe_path,
                     run_recipe)

__all__ = [
    "LOGGER", "LOG_FILE", "METRICS_FILE", "STATE_FILE", "TRAINABLE", "TrainConfig", "load_config",
    "parse_config", "BatchOrder", "WindowBatches", "describe_corpus", "load_sequences",
    "setup_distributed", "CODEBOOK_SIZE_KEYS", "CODEBOOK_UPDATE_KEYS", "GEOMETRIC_WEIGHTS",
    "LINEAGE_KEYS", "branch_run", "describe", "describe_run", "initial_model", "model_mismatch",
    "FIT_ITERATIONS", "TokenizerTrainer", "train_tokenizer", "RECIPE_FORMAT", "Recipe", "Stage",
    "check_chain", "load_recipe", "plan", "recipe_path", "run_recipe",
]
