"""``hoigpt`` subcommands of the evaluation suite and its evaluator.

* ``hoigpt eval t2hoi|hoi2t|predict|interpolate|hands-from-object|all --data CORPUS
  [--split test] [--model DIR] [--evaluator DIR] [--repeats 20] [--quick]
  [--json OUT.json] [--markdown OUT.md] [--plot OUT.png] [--seed S]``: the paper's
  Tables 1, 4, 2, 2, 5 (``all``: every one, sharing caches; the outputs get the table
  name appended) — see :mod:`hoigpt_ros.models.eval_tables`;
* ``hoigpt train evaluator --config config/evaluator/default.yaml --data CORPUS
  --out DIR [--resume] [--max-minutes M]``.

``hoigpt eval tokenizer`` (Table 3) lives in :mod:`.tokenizer`; both share the ``eval``
group through :func:`.tokenizer.group`.
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any, Dict, List

from ..core.errors import InvalidInput
from .tokenizer import group

TABLE_NAMES = ("t2hoi", "hoi2t", "predict", "interpolate", "hands-from-object")
_HELP = {
    "t2hoi": "text to HOI (paper Table 1): FID, Diversity, R-Precision, MMDist, MModality, "
             "IV, penetration",
    "hoi2t": "HOI to text (paper Table 4): R-Precision, MMDist, content of the captions",
    "predict": "motion prediction from the first 20%% (paper Table 2): FID, ADE, FDE",
    "interpolate": "motion interpolation of the middle 50%% (paper Table 2): FID, ADE",
    "hands-from-object": "hands for an object trajectory (paper Table 5): FID, Diversity, "
                         "R-Precision, IV",
    "all": "every table above on one shared context",
}


def _settings(args: argparse.Namespace) -> Any:
    from ..models.eval_suite import EvalSettings
    if args.quick:
        settings = EvalSettings.quick_settings(args.seed, args.repeats)
    else:
        settings = EvalSettings(repeats=args.repeats or 20, seed=args.seed)
    for name in ("max_sequences", "samples", "plausibility_items", "train_pool"):
        value = getattr(args, name)
        if value is not None:
            setattr(settings, name, value)
    return settings.validate()


def _suffixed(path: str, name: str) -> str:
    if not path:
        return ""
    stem, ext = os.path.splitext(path)
    return f"{stem}-{name}{ext}"


def _eval(args: argparse.Namespace) -> int:
    from ..models.eval_report import format_text, write_json, write_outputs
    from ..models.eval_suite import EvalContext
    from ..models.eval_tables import run_table
    if not args.data:
        raise InvalidInput("give the corpus directory", "data")
    t0 = time.time()
    ctx = EvalContext(args.data, args.split, args.evaluator, args.model, _settings(args),
                      progress=not args.no_progress)
    names = TABLE_NAMES if args.table == "all" else (args.table,)
    results: List[Dict[str, Any]] = []
    for name in names:
        result = run_table(name, ctx)
        results.append(result)
        print(format_text(result))
        print()
        if args.table == "all":
            write_outputs(result, "", _suffixed(args.markdown, name), _suffixed(args.plot, name))
        else:
            write_outputs(result, args.json, args.markdown, args.plot)
    if args.table == "all":
        if args.json:
            write_json(dict(tables=results, seconds=round(time.time() - t0, 1)), args.json)
        if args.markdown:
            from ..models.eval_report import format_markdown, write_text
            write_text("\n".join(format_markdown(r) for r in results), args.markdown)
    print(f"evaluation took {time.time() - t0:.1f} s")
    return 0


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, help="corpus directory (hoigpt data synth)")
    p.add_argument("--split", default="test", help="split to evaluate (default test)")
    p.add_argument("--model", help="model directory with the language model (default: "
                   "$HOIGPT_MODEL_DIR, else models/default); its row is left out without one")
    p.add_argument("--evaluator", help="evaluator directory (default models/default/evaluator)")
    p.add_argument("--repeats", type=int, help="repetitions per metric (default 20; "
                   "--quick: 3)")
    p.add_argument("--quick", action="store_true",
                   help="reduced protocol (64 items, 3 repetitions, 400 training sequences)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-sequences", type=int, help="test items (default 128; quick 64)")
    p.add_argument("--samples", type=int, help="draws per item of a stochastic method "
                   "(default 2; quick 2)")
    p.add_argument("--plausibility-items", type=int,
                   help="items per draw whose IV / penetration is computed (default 32)")
    p.add_argument("--train-pool", type=int,
                   help="search the first N training sequences (default all; quick 400)")
    p.add_argument("--json", help="write the result as JSON")
    p.add_argument("--markdown", help="write the table as markdown")
    p.add_argument("--plot", help="write a PNG bar chart with the 95%% CIs as error bars")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _train(args: argparse.Namespace) -> int:
    from ..models.evaluator_train import train_evaluator
    from ..models.trainer import load_config
    from ..resources import share_path
    config = args.config or str(share_path("config", "evaluator", "default.yaml",
                                           must_exist=False))
    if not os.path.isfile(config):
        raise InvalidInput(f"no such config: {config}", "config")
    if not args.data or not os.path.isdir(args.data):
        raise InvalidInput(f"no such corpus directory: {args.data}", "data")
    doc = load_config(config)
    out = args.out or os.path.join("runs", "evaluator",
                                   os.path.splitext(os.path.basename(config))[0])
    summary = train_evaluator(doc, out, args.data, args.resume, args.max_minutes,
                              progress=not args.no_progress)
    if int(os.environ.get("RANK", "0")) == 0:
        figures = ", ".join(f"{k} {v:.3f}" for k, v in summary.items()
                            if k.startswith("val_") and isinstance(v, float))
        print(f"{summary['status']} at step {summary['step']} in {summary['seconds']:.0f} s; "
              f"model directory: {out}" + (f"; {figures}" if figures else ""))
    return 0


def register(subparsers: Any) -> None:
    """Add ``hoigpt eval <table>`` and ``hoigpt train evaluator``."""
    sub = group(subparsers, "eval", "evaluate models")
    for name in TABLE_NAMES + ("all",):
        p = sub.add_parser(name, help=_HELP[name])
        _add_common(p)
        p.set_defaults(func=_eval, table=name)
    p = group(subparsers, "train", "train a model").add_parser(
        "evaluator", help="train the text-HOI evaluator (contrastive)")
    p.add_argument("--config", help="YAML config (default config/evaluator/default.yaml)")
    p.add_argument("--data", required=True, help="corpus directory (train and val splits)")
    p.add_argument("--out", help="model directory (default runs/evaluator/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--max-minutes", type=float, help="stop (resumably) after this long")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train)
