"""``hoigpt data synth|stats|export``: build, summarise and unpack corpora."""

from __future__ import annotations

import argparse
import collections
import os
from typing import Any, Dict, List

import numpy as np

from ..core.errors import InvalidInput

_PEN_LIMIT_M = 0.002


def _synth(args: argparse.Namespace) -> int:
    from ..data.procedural import synthesize_corpus
    if args.num < 1:
        raise InvalidInput(f"must be >= 1, got {args.num}", "num")
    manifest = synthesize_corpus(args.out, args.num, seed=args.seed, workers=args.workers,
                                 shard_size=args.shard_size, progress=not args.quiet)
    counts = manifest["splits"]
    print(f"wrote {manifest['counts']['sequences']} sequences "
          f"({manifest['counts']['frames']} frames) to {args.out} in "
          f"{manifest.get('generation_seconds', 0.0):.1f} s; splits "
          + ", ".join(f"{k}={v}" for k, v in counts.items()))
    return 0


def _table(title: str, rows: List[tuple]) -> List[str]:
    width = max([len(str(r[0])) for r in rows] + [len(title)])
    lines = [title, "-" * (width + 12)]
    lines += [f"{str(k):<{width}}  {v:>10}" for k, v in rows]
    return lines + [""]


def corpus_stats(corpus_dir: str) -> Dict[str, Any]:
    """Count verbs / objects / hand wording; durations, penetration and contact rates."""
    from ..data.corpus_io import CorpusReader
    reader = CorpusReader(corpus_dir)
    verbs: collections.Counter = collections.Counter()
    objs: collections.Counter = collections.Counter()
    wording: collections.Counter = collections.Counter()
    durations, pen_frames, frames, contact_frames = [], 0, 0, np.zeros(3)
    for seq_id in reader.ids():
        entry = reader.entry(seq_id)
        objs[entry["object_id"]] += 1
        for seg in entry.get("segments", []):
            verbs[seg["verb"]] += 1
            wording[seg.get("hands", "?")] += 1
        n = int(entry["num_frames"])
        durations.append(n / 30.0)
        meta = entry.get("meta", {})
        pen_frames += int(round(float(meta.get("frac_frames_over_2mm", 0.0)) * n))
        frames += n
    for seq in reader.iter():
        c = seq.contact
        contact_frames += [c[:, 0].sum(), c[:, 1].sum(), c.all(axis=1).sum()]
    d = np.asarray(durations) if durations else np.zeros(1)
    return dict(verbs=verbs, objects=objs, hands=wording, duration=(d.min(), d.mean(), d.max()),
                frac_pen=pen_frames / max(frames, 1), contact=contact_frames / max(frames, 1),
                frames=frames, manifest=reader.manifest)


def _stats(args: argparse.Namespace) -> int:
    s = corpus_stats(args.dir)
    m = s["manifest"]
    lines = [f"corpus {args.dir}: {m['counts']['sequences']} sequences, {s['frames']} frames, "
             f"generator {m['generator'].get('name')} {m['generator'].get('version')}, "
             f"seed {m.get('seed')}", ""]
    lines += _table("split", sorted(m["splits"].items()))
    lines += _table("verb (segments)", s["verbs"].most_common())
    lines += _table("object (sequences)", s["objects"].most_common())
    lines += _table("hand wording (segments)", s["hands"].most_common())
    dmin, dmean, dmax = s["duration"]
    c = s["contact"]
    lines += _table("quality", [
        ("duration min s", f"{dmin:.2f}"), ("duration mean s", f"{dmean:.2f}"),
        ("duration max s", f"{dmax:.2f}"),
        ("frames pen > 2 mm", f"{100 * s['frac_pen']:.2f}%"),
        ("left contact frames", f"{100 * c[0]:.1f}%"),
        ("right contact frames", f"{100 * c[1]:.1f}%"),
        ("both contact frames", f"{100 * c[2]:.1f}%"),
        ("generation s", str(m.get("generation_seconds", "n/a"))),
        ("workers", str(m.get("workers", "n/a")))])
    print("\n".join(lines))
    return 0


def _export(args: argparse.Namespace) -> int:
    from ..data.corpus_io import CorpusReader
    seq = CorpusReader(args.dir).get(args.id)
    if os.path.isdir(args.out):
        raise InvalidInput(f"{args.out} is a directory; give a file name", "out")
    path = seq.save(args.out)
    print(f"wrote {args.id} ({seq.num_frames} frames, {seq.duration:.2f} s) to {path}")
    return 0


TARGET_SECONDS_10K = 600.0  # the corpus goal: 10,000 sequences in 10 minutes on 2 cores


def _bench(args: argparse.Namespace) -> int:
    import tempfile
    from ..data.procedural import synthesize_corpus
    with tempfile.TemporaryDirectory() as tmp:
        m = synthesize_corpus(os.path.join(tmp, "c"), args.num, seed=args.seed,
                              workers=args.workers, progress=False)
    seconds = float(m["generation_seconds"])
    rate = args.num / seconds
    print(f"{'measure':<34}{'this run':>14}{'target':>14}")
    print(f"{'sequences / s':<34}{rate:>14.2f}{10000 / TARGET_SECONDS_10K:>14.2f}")
    print(f"{'projected 10,000 sequences (s)':<34}{10000 / rate:>14.0f}"
          f"{TARGET_SECONDS_10K:>14.0f}")
    print(f"({args.num} sequences, {args.workers} workers, seed {args.seed}; the projection "
          "ignores that grasp caches warm up, so it is pessimistic)")
    return 0


def register_bench(bench_subparsers: Any) -> None:
    """Add ``hoigpt bench data-synth``."""
    bench = bench_subparsers.add_parser("data-synth", help="procedural corpus speed")
    bench.add_argument("--num", type=int, default=400)
    bench.add_argument("--workers", type=int, default=2)
    bench.add_argument("--seed", type=int, default=0)
    bench.set_defaults(func=_bench)


def register(subparsers: Any) -> None:
    """Add ``hoigpt data ...``."""
    data = subparsers.add_parser("data", help="procedural corpus: synthesise, stats, export")
    sub = data.add_subparsers(dest="data_command", metavar="ACTION")
    data.set_defaults(func=lambda args: (data.print_help(), 2)[1])
    synth = sub.add_parser("synth", help="generate a procedural corpus")
    synth.add_argument("--out", required=True, help="output corpus directory")
    synth.add_argument("--num", type=int, required=True, help="number of sequences")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--workers", type=int, default=2)
    synth.add_argument("--shard-size", type=int, default=500)
    synth.add_argument("--quiet", action="store_true", help="no progress bar")
    synth.set_defaults(func=_synth)
    stats = sub.add_parser("stats", help="print corpus statistics")
    stats.add_argument("dir")
    stats.set_defaults(func=_stats)
    export = sub.add_parser("export", help="write one sequence as an .npz")
    export.add_argument("dir")
    export.add_argument("--id", required=True)
    export.add_argument("--out", required=True)
    export.set_defaults(func=_export)
