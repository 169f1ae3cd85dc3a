"""Regenerate the pictures under docs/ from fixed seeds (run from the sourced environment).

    python scripts/docs_media.py [--corpus DIR]

docs/sequence.gif     a two-action, two-handed procedural sequence (hands + object)
docs/replay_pass.gif  a corpus plan retargeted to Allegro that the MuJoCo gate passes
docs/replay_fail.gif  the same plan with the hand driven 4 cm into the object: refused
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from hoigpt_ros.data.corpus_io import CorpusReader  # noqa: E402
from hoigpt_ros.data.procedural import synthesize_corpus  # noqa: E402
from hoigpt_ros.robot import verification as ver  # noqa: E402
from hoigpt_ros.robot.gate_bench import through_object, touching_sides  # noqa: E402
from hoigpt_ros.viz.replay import render_replay  # noqa: E402
from hoigpt_ros.robot.retarget import retarget_sequence  # noqa: E402
from hoigpt_ros.viz.render import render_to_file  # noqa: E402

HAND = "allegro"


def two_handed_two_actions(reader: CorpusReader):
    """The first test sequence with two segments, one of them two-handed."""
    for seq_id in reader.ids("test"):
        entry = reader.entry(seq_id)
        segs = entry["segments"]
        if len(segs) == 2 and any(s["hands"] == "both" for s in segs) \
                and entry["num_frames"] <= 180:
            return reader.get(seq_id)
    raise SystemExit("no two-action two-handed sequence in the corpus")


def passing_plan(reader: CorpusReader):
    """The first lifting corpus plan that the gate passes."""
    for seq_id in reader.ids("train"):
        entry = reader.entry(seq_id)
        if not any(s["verb"] == "lift" for s in entry["segments"]) or entry["num_frames"] > 200:
            continue
        seq = reader.get(seq_id)
        plan = retarget_sequence(seq, HAND, touching_sides(seq))
        report = ver.verify_plan(plan, seq, HAND)
        if report.passed:
            return seq, plan, report
    raise SystemExit("no passing plan found")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--corpus", help="corpus directory (default: a fresh 200-sequence one)")
    args = parser.parse_args()
    corpus = args.corpus
    if corpus is None:
        corpus = tempfile.mkdtemp(prefix="docs_corpus_")
        synthesize_corpus(corpus, 200, seed=0, progress=False)
    reader = CorpusReader(corpus)
    docs = os.path.join(ROOT, "docs")
    seq = two_handed_two_actions(reader)
    render_to_file(seq, os.path.join(docs, "sequence.gif"), fps=15, width=480, height=360,
                   progress=False)
    print(f"docs/sequence.gif: {seq.captions[0]}")
    seq, plan, report = passing_plan(reader)
    render_replay(plan, seq, HAND, os.path.join(docs, "replay_pass.gif"), mode="scripted",
                  fps=15, progress=False)
    print(f"docs/replay_pass.gif: {seq.captions[0]} -> {'PASSED' if report.passed else 'FAILED'}")
    bad_plan, bad_seq = through_object(plan, seq)
    bad = ver.verify_plan(bad_plan, bad_seq, HAND)
    render_replay(bad_plan, bad_seq, HAND, os.path.join(docs, "replay_fail.gif"),
                  mode="scripted", fps=15, progress=False)
    print(f"docs/replay_fail.gif: hand driven 4 cm into the object -> "
          f"{'PASSED' if bad.passed else 'FAILED: ' + bad.reason()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
