"""``hoigpt`` subcommands of the HOI tokenizer.

* ``hoigpt train tokenizer --config C [--data CORPUS] [--out RUN] [--resume]
  [--init-from MODEL] [--max-minutes M]`` (also under
  ``torchrun --nproc_per_node=N -m hoigpt_ros ...``)
* ``hoigpt train tokenizer --recipe default [--out DIR] [--corpora DIR] [--dry-run]``
  (the shipped tokenizer's stages in order, resumable)
* ``hoigpt tokenize SEQ.npz --model DIR --out tokens.json``
* ``hoigpt detokenize tokens.json --model DIR --object-from SEQ.npz --out recon.npz``
* ``hoigpt eval tokenizer --runs R1 R2 ... --data CORPUS --split test [--evaluator DIR]``
* ``hoigpt export tokenizer --model DIR`` (ONNX graphs next to the weights)
* ``hoigpt bench tokenizer [--model DIR]``

``train``, ``eval`` and ``export`` are shared groups: another module may add its own
``hoigpt train <name>``; :func:`group` reuses a group parser that already exists.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any, Dict, List, Optional

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from ..resources import share_path

TOKENS_FORMAT = "hoigpt-tokens"


def default_config_path() -> str:
    """``config/tokenizer/default.yaml`` of the source tree or the installed share dir."""
    path = share_path("config", "tokenizer", "default.yaml", must_exist=False)
    if not path.is_file():
        raise InvalidInput("no default tokenizer config found; pass --config", "config")
    return str(path)


def group(subparsers: Any, name: str, help_text: str) -> Any:
    """Return the sub-subparsers of group ``name`` (``train``/``eval``/``export``)."""
    parser = subparsers.choices.get(name)
    if parser is None:
        parser = subparsers.add_parser(name, help=help_text)
        parser.set_defaults(func=lambda args, p=parser: (p.print_help(), 2)[1])
    for action in parser._actions:  # reuse the group another module already made
        if isinstance(action, argparse._SubParsersAction):
            return action
    return parser.add_subparsers(dest=f"{name}_target", metavar="TARGET")


# --------------------------------------------------------------------- train
def _train(args: argparse.Namespace) -> int:
    from ..models.trainer import load_config, train_tokenizer
    if args.recipe:
        return _train_recipe(args)
    if args.corpora or args.dry_run:
        raise InvalidInput("--corpora and --dry-run need --recipe", "recipe")
    config_path = args.config or default_config_path()
    doc = load_config(config_path)
    name = os.path.splitext(os.path.basename(config_path))[0]
    out = args.out or os.path.join("runs", "tokenizer", name)
    resume = args.resume
    if args.branch_from and not os.path.isfile(os.path.join(out, "train_state.pt")):
        from ..models.trainer import branch_run
        step = branch_run(args.branch_from, out, doc)
        print(f"branched from {args.branch_from} at step {step}")
        resume = True
    if args.init_from and resume:
        raise InvalidInput("--init-from starts a new run; it cannot be combined with "
                           "--resume or --branch-from", "init_from")
    summary = train_tokenizer(doc, out, args.data, resume, args.max_minutes,
                              args.max_steps, progress=not args.no_progress,
                              init_from=args.init_from)
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"{summary['status']} at step {summary['step']} in {summary['seconds']:.0f} s; "
              f"model directory: {out}")
    return 0


# options that a recipe sets per stage itself
_NOT_WITH_RECIPE = ("config", "data", "resume", "branch_from", "init_from", "max_steps")


def _train_recipe(args: argparse.Namespace) -> int:
    from ..models.trainer import load_recipe, plan, recipe_path, run_recipe
    given = [name for name in _NOT_WITH_RECIPE if getattr(args, name)]
    if given:
        raise InvalidInput(f"--{given[0].replace('_', '-')} cannot be combined with --recipe "
                           "(each stage names its config, corpus and start; rerunning "
                           "resumes)", "recipe")
    recipe = load_recipe(recipe_path(args.recipe))
    name = os.path.splitext(os.path.basename(recipe.path))[0]
    out = args.out or os.path.join("runs", "tokenizer", f"recipe_{name}")
    for row in plan(recipe, out):
        start = f"from {row['init_from']}" if row["init_from"] else "from scratch"
        reached = "not started" if row["reached"] is None else f"at step {row['reached']}"
        print(f"{row['name']}: {os.path.basename(row['config'])} on "
              f"{row['data'] or 'the config data'}, steps to {row['stop_at']} of "
              f"{row['steps']}, {start}; {reached}")
    if args.dry_run:
        return 0
    summary = run_recipe(recipe, out, args.corpora, args.max_minutes,
                         progress=not args.no_progress)
    for record in summary["stages"]:
        print(f"{record['stage']}: steps {record['from_step']} -> {record['to_step']} in "
              f"{record['seconds']:.0f} s")
    print(f"recipe {name} {summary['status']}; model directory: {summary['model']}")
    return 0


def _register_train(subparsers: Any) -> None:
    p = group(subparsers, "train", "train a model").add_parser(
        "tokenizer", help="train the HOI tokenizer (VQ-VAE)")
    p.add_argument("--config", help="YAML config (default config/tokenizer/default.yaml)")
    p.add_argument("--data", help="corpus directory (default: the config's data.corpus, "
                   "else synthetic sequences)")
    p.add_argument("--out", help="run directory (default runs/tokenizer/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--branch-from", metavar="RUN",
                   help="start from RUN's checkpoint (only where this config differs in the "
                   "geometric loss weights alone and RUN is not past geo_start_step)")
    p.add_argument("--init-from", metavar="MODEL",
                   help="start a new run (step 0, fresh schedule) from MODEL's weights, "
                   "codebooks and normalisation: fine-tuning; the model section must match")
    p.add_argument("--recipe", metavar="NAME|PATH",
                   help="train a recipe's stages in order, each from the previous stage's "
                   "model (config/tokenizer/recipes/NAME.yaml; `default` reproduces the "
                   "shipped tokenizer); rerun to resume")
    p.add_argument("--corpora", metavar="DIR", help="--recipe: folder of the recipe's "
                   "corpora by name, made there when missing (default <out>/corpora)")
    p.add_argument("--dry-run", action="store_true",
                   help="--recipe: print the stages and how far each got, train nothing")
    p.add_argument("--max-minutes", type=float, help="stop (resumably) after this long")
    p.add_argument("--max-steps", type=int, help="stop (resumably) after this many steps")
    p.add_argument("--quiet", "--no-progress", dest="no_progress", action="store_true",
                   help="no progress bar")
    p.set_defaults(func=_train)


# ------------------------------------------------------------ tokenize/detok
def _load_sequence(path: str, field: str) -> HOISequence:
    if not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", field)
    return HOISequence.load(path).validate()


def _tokenize(args: argparse.Namespace) -> int:
    from ..models.features import placement_of
    from ..models.runtime import TokenizerRuntime
    seq = _load_sequence(args.sequence, "sequence")
    rt = TokenizerRuntime(args.model, args.backend)
    tokens = rt.encode(seq)
    doc = dict(format=TOKENS_FORMAT, version=1, model=os.path.abspath(args.model),
               architecture=rt.config.architecture, downsample=rt.config.downsample,
               num_frames=seq.num_frames, fps=seq.fps, object_id=seq.object_id,
               placement=[float(v) for v in placement_of(seq.features())],
               tokens={k: v.tolist() for k, v in tokens.items()},
               lm_ids=rt.layout.flatten(tokens))
    _write_json(args.out, doc)
    print(f"{len(doc['lm_ids'])} LM ids ({len(next(iter(tokens.values())))} steps x "
          f"{len(tokens)} streams) -> {args.out} [{rt.backend}]")
    return 0


def _write_json(path: str, doc: Dict[str, Any]) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh)


def read_tokens(path: str) -> Dict[str, Any]:
    """Read a tokens JSON file written by ``hoigpt tokenize`` (errors name the field)."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "tokens") from exc
    if not isinstance(doc, dict) or doc.get("format") != TOKENS_FORMAT:
        raise InvalidInput(f"{path} is not a {TOKENS_FORMAT} file", "tokens")
    if not isinstance(doc.get("tokens"), dict):
        raise InvalidInput(f"{path} has no 'tokens' mapping", "tokens")
    return doc


def _detokenize(args: argparse.Namespace) -> int:
    import numpy as np
    from ..models.runtime import TokenizerRuntime
    doc = read_tokens(args.tokens)
    source = _load_sequence(args.object_from, "object_from")
    rt = TokenizerRuntime(args.model, args.backend)
    tokens = {k: np.asarray(v) for k, v in doc["tokens"].items()}
    frames, fps = doc.get("num_frames"), doc.get("fps", 30.0)
    if frames is not None and (not isinstance(frames, int) or isinstance(frames, bool)):
        raise InvalidInput(f"must be an integer, got {frames!r}", "tokens.num_frames")
    if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not fps > 0:
        raise InvalidInput(f"must be a number > 0, got {fps!r}", "tokens.fps")
    rec = rt.decode(tokens, source.object_points, source.object_normals, frames or None,
                    float(fps), str(doc.get("object_id", source.object_id)),
                    doc.get("placement"), source.hand_scale, REFINE_FLAGS[args.refine])
    rec.hand_shape = source.hand_shape.copy()
    path = rec.save(args.out)
    note = ""
    if rt.last_refine_report is not None:
        rep = rt.last_refine_report
        note = (f"; refined: {rep['frames_moved']:.0f} hand-frames moved (mean "
                f"{rep['mean_push_mm']:.1f} mm), depth {rep['depth_before_mm']:.2f} -> "
                f"{rep['depth_after_mm']:.2f} mm")
    print(f"{rec.num_frames} frames -> {path} [{rt.backend}]{note}")
    return 0


REFINE_FLAGS = dict(model=None, on=True, off=False)


def _register_codec(subparsers: Any) -> None:
    p = subparsers.add_parser("tokenize", help="HOI sequence (.npz) -> tokens (.json)")
    p.add_argument("sequence", help="HOISequence .npz (with object points)")
    p.add_argument("--model", required=True, help="tokenizer model directory")
    p.add_argument("--out", required=True, help="tokens JSON to write")
    p.add_argument("--backend", default="auto", choices=("auto", "onnx", "torch"))
    p.set_defaults(func=_tokenize)
    p = subparsers.add_parser("detokenize", help="tokens (.json) -> HOI sequence (.npz)")
    p.add_argument("tokens", help="tokens JSON from `hoigpt tokenize`")
    p.add_argument("--model", required=True, help="tokenizer model directory")
    p.add_argument("--object-from", required=True,
                   help="sequence .npz whose object point cloud (and hand scale) to use")
    p.add_argument("--out", required=True, help="sequence .npz to write")
    p.add_argument("--backend", default="auto", choices=("auto", "onnx", "torch"))
    p.add_argument("--refine", default="model", choices=tuple(REFINE_FLAGS),
                   help="contact refinement after decoding (model: as its config says)")
    p.set_defaults(func=_detokenize)


# ------------------------------------------------------------ eval / export
def _eval(args: argparse.Namespace) -> int:
    from ..models.evaluate import evaluate_runs, format_table
    from ..models.trainer import load_sequences
    sequences = load_sequences({}, args.data, args.split) if args.data else []
    if not args.data:
        from ..models.synthetic import synthetic_sequences
        sequences = synthetic_sequences(8, 128, 200000, args.split)
    if args.max_sequences:
        sequences = sequences[:args.max_sequences]
    evaluator, hashes = _table3_evaluator(args)
    rows = evaluate_runs(args.runs, sequences, args.iv_stride, refine=args.refine,
                         evaluator=evaluator, repeats=args.repeats)
    print(f"split {args.split}: {len(sequences)} sequences "
          f"({args.data or 'synthetic'})")
    print(format_table(rows))
    if evaluator is None:
        print("(no evaluator: FID / Diversity left out; train one with `hoigpt train "
              "evaluator` or pass --evaluator DIR)")
    from ..models.eval_suite import directory_hashes, sha256_file
    if args.data:
        hashes["corpus_manifest"] = sha256_file(os.path.join(args.data, "manifest.json"))
    hashes.update({f"run {r}": directory_hashes(r) for r in args.runs})
    if args.json:
        _write_json(args.json, dict(split=args.split, rows=rows, hashes=hashes))
    if args.markdown or args.plot:
        from ..models.eval_report import write_outputs
        from ..models.evaluate import tokenizer_result
        result = tokenizer_result(rows, [f"split {args.split}: {len(sequences)} sequences"])
        result["hashes"] = hashes
        write_outputs(result, markdown_path=args.markdown, plot_path=args.plot)
    return 0


def _table3_evaluator(args: argparse.Namespace):
    """Load --evaluator, else the default one if trained; returns (evaluator, its hashes)."""
    from ..models.eval_suite import EVALUATOR_FILES, directory_hashes, load_evaluator_dir
    from ..models.evaluator import default_evaluator_dir
    directory = args.evaluator or default_evaluator_dir()
    if not args.evaluator and not os.path.isfile(os.path.join(directory, "model.safetensors")):
        return None, {}
    return load_evaluator_dir(directory), dict(evaluator=directory_hashes(directory,
                                                                          EVALUATOR_FILES))


def _export(args: argparse.Namespace) -> int:
    from ..models.export import export_model_dir
    for path in export_model_dir(args.model):
        print(path)
    return 0


def _register_eval_export(subparsers: Any) -> None:
    p = group(subparsers, "eval", "evaluate models").add_parser(
        "tokenizer", help="reconstruction table of tokenizer runs (paper Table 3)")
    p.add_argument("--runs", nargs="+", required=True, help="run / model directories")
    p.add_argument("--data", help="corpus directory (default: synthetic sequences)")
    p.add_argument("--split", default="test")
    p.add_argument("--max-sequences", type=int, default=0, help="evaluate the first N only")
    p.add_argument("--iv-stride", type=int, default=10,
                   help="interpenetration volume on every N-th frame")
    p.add_argument("--json", help="also write the rows as JSON")
    p.add_argument("--markdown", help="also write the table as markdown")
    p.add_argument("--plot", help="also write a PNG bar chart")
    p.add_argument("--evaluator", help="evaluator directory for the FID / Diversity columns "
                   "(default models/default/evaluator when trained)")
    p.add_argument("--repeats", type=int, default=20, help="Diversity draws averaged")
    p.add_argument("--refine", default="model", choices=(*REFINE_FLAGS, "both"),
                   help="contact refinement after decoding (both: a row each)")
    p.set_defaults(func=_eval)
    p = group(subparsers, "export", "export models").add_parser(
        "tokenizer", help="write shape.onnx / encoder.onnx / decoder.onnx into a model directory")
    p.add_argument("--model", required=True, help="tokenizer model directory")
    p.set_defaults(func=_export)


def register(subparsers: Any) -> None:
    """Add the tokenizer subcommands to the ``hoigpt`` parser."""
    _register_train(subparsers)
    _register_codec(subparsers)
    _register_eval_export(subparsers)


# --------------------------------------------------------------------- bench
def _bench(args: argparse.Namespace) -> int:
    from ..models import bench
    from ..models.trainer import load_config
    doc = load_config(args.config or default_config_path())
    threads = args.threads or [1, 2]
    for count in threads:  # on this 2-core CPU one thread is often the faster
        result = bench.bench_inference(args.model, doc, args.frames, count, args.repeats)
        print(bench.format_inference(result))
    if args.train_step:
        step = bench.bench_train_step(doc, threads=max(threads))
        window = (doc.get("train") or {}).get("window", 64)
        print(f"training step, batch {step['batch_size']} x {window} frames, "
              f"{step['trainable_params'] / 1e6:.2f} M trainable parameters")
        print("  measured baseline (2-core CPU): width 256, no geometric losses: 1.10 s/step")
        print(f"  this config            reconstruction only:   {step['recon_only_s']:.2f} s/step")
        if step["geometry"]:
            print(f"  this config            with geometric losses: "
                  f"{step['with_geometry_s']:.2f} s/step")
    return 0


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench tokenizer``."""
    p = bench_subparsers.add_parser("tokenizer", help="tokenizer encode+decode speed")
    add_bench_arguments(p)
    p.set_defaults(func=_bench)


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    """Options shared by ``hoigpt bench tokenizer`` and ``bench/bench_tokenizer.py``."""
    p.add_argument("--model", help="model directory (default: an untrained --config model)")
    p.add_argument("--config", help="config for the untrained model (default: default.yaml)")
    p.add_argument("--frames", type=int, default=300)
    p.add_argument("--threads", type=int, action="append",
                   help="thread count for both backends (repeatable; default: 1 and 2)")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--train-step", action="store_true",
                   help="also time training steps of the config")


def main_bench(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``bench/bench_tokenizer.py``."""
    parser = argparse.ArgumentParser(description="tokenizer speed")
    add_bench_arguments(parser)
    return _bench(parser.parse_args(argv))
