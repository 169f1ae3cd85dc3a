"""``hoigpt`` subcommands of the language model.

* ``hoigpt generate "TEXT" --object mug [--duration 8] [--samples 4] --out seq.npz
  [--render out.gif]`` — text to HOI (several samples: ``seq_0.npz``, ``seq_1.npz`` …)
* ``hoigpt caption SEQ.npz`` — HOI to text
* ``hoigpt complete SEQ.npz --mode predict|interpolate|hands --out done.npz``
* ``hoigpt train lm --config config/lm/default.yaml --data CORPUS --out RUN`` — the
  stages of the config in one command (a corpus directory is tokenized first, into
  ``RUN/tokens``); ``--resume`` continues, also under ``torchrun``; ``--init-from MODEL``
  fine-tunes MODEL on the config's schedule
* ``hoigpt export lm --model DIR`` — the ONNX graphs (encoder + decoder with KV cache)
* ``hoigpt bench lm`` — text-to-HOI time (onnxruntime beside torch ``generate``)
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any, List, Optional

from ..core.errors import InvalidInput
from ..core.sequence import HOISequence
from .tokenizer import group
from .verify import add_object_mesh_options, object_mesh_spec


def _runtime(args: argparse.Namespace):
    from ..runtime.facade import Runtime
    return Runtime(args.model or None, language_backend=args.backend)


def _object_spec(args: argparse.Namespace):
    """Return the object spec of ``--object-mesh`` (a user mesh), else None."""
    spec = object_mesh_spec(args)
    if spec is not None and args.object:
        raise InvalidInput("give --object or --object-mesh, not both", "--object-mesh")
    return spec


def _out_paths(out: str, count: int) -> List[str]:
    if count == 1:
        return [out]
    stem, ext = os.path.splitext(out)
    return [f"{stem}_{k}{ext or '.npz'}" for k in range(count)]


def _generate(args: argparse.Namespace) -> int:
    from ..core.progress import progress_bar
    rt = _runtime(args)
    steps = {"n": 0}
    bar = progress_bar(desc="tokens", unit="tok", enabled=not args.quiet)

    def on_token(sample: int, token: int) -> None:
        steps["n"] += 1
        bar.update(1)

    t0 = time.time()
    seqs = rt.generate(args.text, object_id=args.object, object_spec=_object_spec(args),
                       duration=args.duration, num_samples=args.samples, seed=args.seed,
                       temperature=args.temperature, top_k=args.top_k, top_p=args.top_p,
                       callback=on_token, candidates=args.candidates, hands=args.hands,
                       guidance=args.guidance)
    bar.close()
    seconds = time.time() - t0
    for seq, path in zip(seqs, _out_paths(args.out, len(seqs))):
        seq.save(path)
        plan = seq.meta.get("hand_plan")
        shown = f", hands {plan} ({seq.meta.get('hand_plan_source')})" if plan else ""
        timed = " from the text" if seq.meta.get("duration_source") == "text" else ""
        print(f"{path}: {seq.num_frames} frames ({seq.duration:.1f} s{timed}), object "
              f"{seq.object_id}{shown}")
    print(f"{len(seqs)} sample(s), {steps['n']} tokens in {seconds:.2f} s "
          f"[{rt.language().backend}]")
    if args.render:
        from ..viz.render import render_to_file
        other = seqs[1] if len(seqs) > 1 else None
        render_to_file(seqs[0], args.render, other=other, progress=not args.quiet)
        print(f"render -> {args.render}")
    return 0


def _load(path: str) -> HOISequence:
    if not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", "sequence")
    return HOISequence.load(path).validate()


def _caption(args: argparse.Namespace) -> int:
    rt = _runtime(args)
    for path in args.sequences:
        print(f"{path}: {rt.caption(_load(path))}")
    return 0


def _complete(args: argparse.Namespace) -> int:
    rt = _runtime(args)
    seq = rt.complete(_load(args.sequence), args.mode, seed=args.seed,
                      temperature=args.temperature, text=args.text or "")
    seq.save(args.out)
    print(f"{args.out}: {seq.num_frames} frames ({args.mode})")
    return 0


def _common(p: argparse.ArgumentParser, sampling: bool = True) -> None:
    p.add_argument("--model", help="model directory (default: the embedded models/default "
                   "or $HOIGPT_MODEL_DIR); its language_model/ and tokenizer/ are used")
    p.add_argument("--backend", choices=("auto", "onnx", "torch"), default="auto",
                   help="language-model backend (auto: onnxruntime when exported)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    if sampling:
        p.add_argument("--seed", type=int, default=0, help="sampling seed")
        p.add_argument("--temperature", type=float, default=1.0,
                       help="sampling temperature (0: greedy)")


def _register_use(subparsers: Any) -> None:
    p = subparsers.add_parser("generate", help="text -> HOI sequence(s) (.npz)")
    p.add_argument("text", help="what the hands should do, in words")
    p.add_argument("--object", default=None, help="library object id (hoigpt data objects)")
    add_object_mesh_options(p, refit=False)  # its point cloud conditions the tokenizer
    p.add_argument("--duration", type=float, default=None,
                   help="seconds (default: the model decides; up to 60 by sliding windows)")
    p.add_argument("--samples", type=int, default=1, help="samples to draw (1..16)")
    p.add_argument("--candidates", type=int, default=4,
                   help="draw this many per sample and keep the one the robot gate is "
                   "likeliest to pass: its object held while it moves, then within a hand's "
                   "reach (1..16; default 4; 1: plain samples)")
    p.add_argument("--hands", choices=("left", "right", "both"), default=None,
                   help="which hands act (default: read from the text by the model's "
                   "hand-plan reader)")
    p.add_argument("--guidance", type=float, default=None,
                   help="classifier-free guidance scale, 0..10 (1: off; default: the "
                   "model's decoding.guidance_scale)")
    p.add_argument("--top-k", type=int, default=0, help="sample from the k likeliest (0: all)")
    p.add_argument("--top-p", type=float, default=1.0, help="nucleus sampling mass")
    p.add_argument("--out", required=True, help="output .npz (several: _0, _1 … suffixes)")
    p.add_argument("--render", default=None, help="also render the first sample (.gif/.png;"
                   " with two or more samples the first two side by side)")
    _common(p)
    p.set_defaults(func=_generate)
    p = subparsers.add_parser("caption", help="HOI sequence(s) -> text")
    p.add_argument("sequences", nargs="+", help="HOI sequences (.npz)")
    _common(p, sampling=False)
    p.set_defaults(func=_caption)
    p = subparsers.add_parser("complete", help="complete a partial HOI sequence")
    p.add_argument("sequence", help="HOI sequence (.npz)")
    p.add_argument("--mode", choices=("predict", "interpolate", "hands"), required=True,
                   help="predict: first 20%% given; interpolate: middle 50%% masked; "
                   "hands: hands from the object's motion")
    p.add_argument("--text", default="", help="optional description of the motion")
    p.add_argument("--out", required=True, help="output .npz")
    _common(p)
    p.set_defaults(func=_complete)


# ------------------------------------------------------------------ training
def _train(args: argparse.Namespace) -> int:
    from ..models.lm.train import load_lm_config, train_lm
    from ..resources import share_path
    config = args.config or str(share_path("config", "lm", "default.yaml"))
    doc = load_lm_config(config)
    out = args.out or os.path.join("runs", "lm", os.path.splitext(os.path.basename(config))[0])
    if not args.data or not os.path.isdir(args.data):
        raise InvalidInput(f"no such corpus or token corpus: {args.data}", "data")
    tokens = _token_corpus_of(args.data, args.tokenizer, not args.no_progress,
                              os.path.join(out, "tokens"))
    if args.init_from and args.resume:
        raise InvalidInput("--init-from starts a new run; it cannot be combined with "
                           "--resume", "init_from")
    if args.init_from and not os.path.isdir(args.init_from):
        raise InvalidInput(f"no such language-model directory: {args.init_from}", "init_from")
    summary = train_lm(doc, out, tokens, args.resume, args.max_minutes, not args.no_progress,
                       args.stop_at, args.init_from)
    print(f"{summary['status']} at step {summary['step']} after {summary['seconds']:.0f} s "
          f"-> {out}")
    if summary["status"] == "complete" and not args.no_export:
        from ..models.lm.checkpoint import load_lm_dir
        from ..models.lm.export import export_lm
        print("exported:", ", ".join(export_lm(load_lm_dir(out)[0], out)))
    if summary["status"] == "complete" and not args.no_hand_plan:
        _print_hand_plan(tokens, out, not args.no_progress)
        _print_verb_plan(tokens, out, not args.no_progress)
    if summary["status"] == "complete" and not args.no_clause_reader:
        _print_clause_reader(tokens, out, not args.no_progress)
    return 0


def _print_hand_plan(tokens: str, model: str, progress: bool,
                     captions_per_sequence: int = 0) -> None:
    from ..models.lm.hand_plan import train_hand_plan
    r = train_hand_plan(tokens, model, progress, captions_per_sequence=captions_per_sequence)
    val = "n/a" if r["val_accuracy"] is None else f"{r['val_accuracy']:.3f}"
    print(f"hand plan: reader accuracy train {r['train_accuracy']:.3f} ({r['train_captions']} "
          f"captions), val {val} ({r['val_captions']}); {r['resting_codes']} of "
          f"{r['hand_codes']} hand codes rest -> {r['path']}")


def _print_verb_plan(tokens: str, model: str, progress: bool) -> None:
    from ..models.lm.verb_plan import train_verb_plan
    r = train_verb_plan(tokens, model, progress)
    print(f"verb plan: {r['clauses']} training clauses ({r['ambiguous']} with more than one "
          f"verb); validation captions read as their verbs {r['val_accuracy']:.3f} "
          f"({r['val_captions']}) -> {r['path']}")


def _print_clause_reader(tokens: Any, model: str, progress: bool, epochs: int = 0,
                         seed: int = 0, motion: bool = True) -> None:
    from ..models.lm.clause_reader import ReaderTrainConfig, train_clause_reader
    from ..models.lm.step_motion import MOTION_NPZ
    dirs = [tokens] if isinstance(tokens, str) else list(tokens)
    lacking = [d for d in dirs if not os.path.isfile(os.path.join(d, MOTION_NPZ))]
    if motion and lacking:
        print(f"clause reader: reading the codes alone: {', '.join(lacking)} has no "
              f"{MOTION_NPZ} (give the corpus it was made from to add it)")
    cfg = ReaderTrainConfig(seed=seed, motion=motion and not lacking)
    if epochs:
        cfg.epochs = epochs
    r = train_clause_reader(dirs, model, cfg, progress)
    val = "n/a" if r["val_chain_accuracy"] is None else f"{r['val_chain_accuracy']:.3f}"
    print(f"clause reader: val clause chains read exactly {val} ({r['val']} sequences; "
          f"epoch {r['epoch']}, switch cost {r['switch_cost']:g}, "
          f"{'codes and step motion' if cfg.motion else 'codes alone'}) -> {r['path']}")


def _check_reader_args(args: argparse.Namespace) -> None:
    from ..models.lm.data import TOKENS_JSON
    if not os.path.isfile(os.path.join(args.data, TOKENS_JSON)):
        raise InvalidInput(f"{args.data} is not a token corpus (no {TOKENS_JSON})", "data")
    if not os.path.isdir(args.model):
        raise InvalidInput(f"no such language-model directory: {args.model}", "model")


def _train_hand_plan(args: argparse.Namespace) -> int:
    _check_reader_args(args)
    _print_hand_plan(args.data, args.model, not args.no_progress, args.captions_per_sequence)
    return 0


def _train_verb_plan(args: argparse.Namespace) -> int:
    _check_reader_args(args)
    _print_verb_plan(args.data, args.model, not args.no_progress)
    return 0


def _token_corpus_of(data: str, tokenizer: Optional[str], progress: bool,
                     out: Optional[str] = None) -> str:
    """Return ``data`` if it is a token corpus; tokenize a corpus once into ``out``.

    ``out`` defaults to ``<data>_tokens``; ``tokenizer`` to the default tokenizer. The
    token corpus of a corpus also gets its step motion (for the clause reader), once.
    """
    from ..models.lm.data import TOKENS_JSON, build_token_corpus
    from ..models.lm.step_motion import MOTION_NPZ, write_corpus_motion
    from ..resources import share_path
    if os.path.isfile(os.path.join(data, TOKENS_JSON)):
        return data
    if not os.path.isfile(os.path.join(data, "manifest.json")):
        raise InvalidInput(f"{data} is neither a corpus nor a token corpus", "data")
    out = out or os.path.normpath(data) + "_tokens"
    tokenizer = tokenizer or str(share_path("models", "default", "tokenizer"))
    if not os.path.isfile(os.path.join(out, TOKENS_JSON)):
        print(f"tokenizing {data} with {tokenizer} -> {out}")
        build_token_corpus(data, tokenizer, out, progress=progress)
    if not os.path.isfile(os.path.join(out, MOTION_NPZ)):
        print(f"step motion of {data} -> {write_corpus_motion(data, out, progress)}")
    return out


def _train_clause_reader(args: argparse.Namespace) -> int:
    if not os.path.isdir(args.model):
        raise InvalidInput(f"no such language-model directory: {args.model}", "model")
    if args.epochs < 1:
        raise InvalidInput(f"must be at least 1, got {args.epochs}", "epochs")
    tokens = [_token_corpus_of(d, args.tokenizer, not args.no_progress) for d in args.data]
    _print_clause_reader(tokens, args.model, not args.no_progress, args.epochs, args.seed,
                         not args.codes_only)
    return 0


def _export(args: argparse.Namespace) -> int:
    from ..models.lm.checkpoint import load_lm_dir
    from ..models.lm.export import export_lm
    print("exported:", ", ".join(export_lm(load_lm_dir(args.model)[0], args.model)))
    return 0


# ---------------------------------------------------------------- evaluation
def load_paraphrases(path: str) -> List[dict]:
    """Return the paraphrase items of ``path`` (default ``config/lm/paraphrases.yaml``)."""
    import yaml
    from ..resources import share_path
    path = path or str(share_path("config", "lm", "paraphrases.yaml"))
    if not os.path.isfile(path):
        raise InvalidInput(f"no such file: {path}", "paraphrases")
    with open(path, encoding="utf-8") as fh:
        items = (yaml.safe_load(fh) or {}).get("items")
    if not isinstance(items, list) or not items:
        raise InvalidInput(f"{path} holds no items", "paraphrases")
    return items


def _eval_prompts(args: argparse.Namespace) -> int:
    from ..models.lm.checkpoint import load_lm_dir
    from ..models.lm.data import load_token_corpus
    from ..models.lm.model import LMConfig
    from ..models.lm.probe import caption_reading, prompt_likelihood
    items = load_paraphrases(args.paraphrases)
    print(f"teacher-forced t2hoi target NLL per id (accuracy) on {args.split}; "
          f"paraphrases matched to {args.match_split} sequences")
    columns = ("training template", "held-out template", "another sequence's caption",
               "its canonical caption", "paraphrase")
    print(f"{'model':<28}" + "".join(f"{n:>28}" for n in columns))
    for model_dir in args.models:
        model, vocab, doc = load_lm_dir(model_dir)
        cfg = LMConfig.from_dict(doc["model"])
        seqs = load_token_corpus(args.tokens, args.split)[0]
        match = load_token_corpus(args.tokens, args.match_split)[0]
        res = prompt_likelihood(model, vocab, cfg, seqs, [], limit=args.limit)
        res.update(prompt_likelihood(model, vocab, cfg, match, items, limit=0))
        cells = "".join(f"{res[n]['nll']:>20.3f} ({res[n]['acc']:.3f})" if n in res
                        else f"{'-':>28}" for n in columns)
        step = (doc.get("meta") or {}).get("step", "?")
        print(f"{os.path.basename(os.path.normpath(model_dir)) + f' @{step}':<28}{cells}")
        reading = caption_reading(model, vocab, cfg, seqs, limit=args.limit)
        print(f"{'':<28}hoi2t caption NLL per id (accuracy): " + ", ".join(
            f"{name} {r['nll']:.3f} ({r['acc']:.3f})" for name, r in reading.items()))
    return 0


def _eval_paraphrases(args: argparse.Namespace) -> int:
    import json
    from ..models.lm.probe import paraphrase_content
    rt = _runtime(args)
    res = paraphrase_content(rt.language(), load_paraphrases(args.paraphrases), args.seed,
                             args.limit, not args.quiet, args.candidates)
    shown = f" ({args.candidates} candidates per prompt)" if args.candidates > 1 else ""
    print(f"paraphrase prompts whose generated motion does what they say{shown}: "
          f"{res['passed']} / "
          f"{res['count']} ({100 * res['rate']:.1f}%); right hands touching: "
          f"{100 * res['hands_rate']:.1f}%")
    print(f"captions of the generated motion naming the prompt's clauses: "
          f"{100 * res['captions_rate']:.1f}% (of the motion judged right: "
          f"{100 * res['captions_of_passed']:.1f}%)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=1)
    return 0


def _register_eval(subparsers: Any) -> None:
    ev = group(subparsers, "eval", "evaluate models")
    p = ev.add_parser("lm-prompts", help="teacher-forced likelihood of the motion under "
                      "training / held-out / paraphrased wording, per model")
    p.add_argument("--models", nargs="+", required=True, help="language-model directories")
    p.add_argument("--tokens", required=True, help="token corpus (hoigpt train lm makes one)")
    p.add_argument("--split", default="test")
    p.add_argument("--match-split", default="train",
                   help="split whose sequences the paraphrases' labels are matched to")
    p.add_argument("--paraphrases", default="", help="paraphrase YAML "
                   "(default config/lm/paraphrases.yaml)")
    p.add_argument("--limit", type=int, default=128, help="sequences of --split")
    p.set_defaults(func=_eval_prompts)
    p = ev.add_parser("paraphrases", help="generate every paraphrase prompt and judge the "
                      "motion without the language model (hands touching, verb checks)")
    p.add_argument("--paraphrases", default="", help="paraphrase YAML")
    p.add_argument("--limit", type=int, default=None, help="first N prompts only")
    p.add_argument("--json", default=None, help="write every prompt's verdict here")
    p.add_argument("--candidates", type=int, default=1,
                   help="judge the best of this many per prompt, as generate --candidates")
    _common(p)
    p.set_defaults(func=_eval_paraphrases)


def _register_train(subparsers: Any) -> None:
    p = group(subparsers, "train", "train a model").add_parser(
        "lm", help="train the language model (its config's stages in order)")
    p.add_argument("--config", help="YAML config (default config/lm/default.yaml)")
    p.add_argument("--data", required=True, help="a corpus directory (tokenized first) or a "
                   "token corpus (tokens.json + tokens.npz)")
    p.add_argument("--tokenizer", help="tokenizer model directory for a corpus "
                   "(default models/default/tokenizer)")
    p.add_argument("--out", help="run directory (default runs/lm/<config name>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--init-from", metavar="MODEL",
                   help="start a new run (step 0, this config's schedule) from MODEL's "
                   "weights and vocabulary: fine-tuning; MODEL's model section is used")
    p.add_argument("--max-minutes", type=float, help="stop (resumably) after this long")
    p.add_argument("--stop-at", type=int, help="stop (resumably) at this global step")
    p.add_argument("--no-export", action="store_true", help="skip the ONNX export at the end")
    p.add_argument("--no-hand-plan", action="store_true",
                   help="skip fitting the hand-plan and verb readers at the end (train "
                   "hand-plan, train verb-plan)")
    p.add_argument("--no-clause-reader", action="store_true",
                   help="skip fitting the clause reader at the end (train clause-reader)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train)
    p = group(subparsers, "train", "train a model").add_parser(
        "hand-plan", help="fit a language model's hand-plan reader (which hands act) and "
        "its resting hand codes on a token corpus (models/lm/hand_plan.py)")
    p.add_argument("--data", required=True, help="token corpus (tokens.json + tokens.npz) "
                   "of the model's tokenizer")
    p.add_argument("--model", required=True, help="language-model directory to write "
                   "hand_plan.npz into")
    p.add_argument("--captions-per-sequence", type=int, default=0,
                   help="training captions read per sequence (default 0: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train_hand_plan)
    p = group(subparsers, "train", "train a model").add_parser(
        "verb-plan", help="fit a language model's verb reader (the verbs a prompt asks for, "
        "which the candidate ranking checks on the motion) on a token corpus' captions "
        "(models/lm/verb_plan.py)")
    p.add_argument("--data", required=True, help="token corpus (tokens.json + tokens.npz)")
    p.add_argument("--model", required=True, help="language-model directory to write "
                   "verb_plan.npz into")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train_verb_plan)
    p = group(subparsers, "train", "train a model").add_parser(
        "clause-reader", help="fit a language model's clause reader (the verbs and hands a "
        "caption names, read from the HOI codes) on a token corpus "
        "(models/lm/clause_reader.py)")
    p.add_argument("--data", required=True, nargs="+", help="corpora (tokenized once into "
                   "<corpus>_tokens) or token corpora of the model's tokenizer: their "
                   "training splits are joined, the first one's validation split measures")
    p.add_argument("--tokenizer", help="tokenizer model directory for a corpus "
                   "(default models/default/tokenizer)")
    p.add_argument("--model", required=True, help="language-model directory to write "
                   "clause_reader.npz into")
    p.add_argument("--epochs", type=int, default=24, help="training epochs (default 24)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--codes-only", action="store_true", help="read the HOI codes alone, "
                   "not the step motion beside them (models/lm/step_motion.py)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_train_clause_reader)
    p = group(subparsers, "export", "export models").add_parser(
        "lm", help="ONNX graphs of a language model (encoder + decoder with KV cache)")
    p.add_argument("--model", required=True, help="language-model directory")
    p.set_defaults(func=_export)


def register(subparsers: Any) -> None:
    """Add the language-model subcommands."""
    _register_use(subparsers)
    _register_train(subparsers)
    _register_eval(subparsers)


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench lm``."""
    from ..models.lm import bench
    p = bench_subparsers.add_parser("lm", help="text-to-HOI time: onnxruntime vs torch "
                                    "generate, end to end")
    bench.add_arguments(p)
    p.set_defaults(func=bench.run)
