#!/usr/bin/env python3
"""Write ``config/lm/paraphrases.yaml``: prompts worded unlike any training caption.

Each prompt is labelled with the canonical caption it means (the Text2HOI form the
corpus uses), its object, hands and verbs. The verbs, hand phrases and sentence shapes
below never occur in the corpus' training captions (the test checks the words); the
(action chain, hands, object) combinations are drawn from what the procedural corpus
can make, so the label is a motion the model was trained to produce. Deterministic:
re-running writes the same file.

    python scripts/make_paraphrases.py [--out config/lm/paraphrases.yaml] [--num 120]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import yaml

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from hoigpt_ros.data.captions import canonical_caption, describe  # noqa: E402

VERB_SYNONYMS = {
    "approach": ["reach for {o}", "reach toward {o}", "go for {o}", "extend your hand toward {o}"],
    "grasp": ["grab {o}", "take hold of {o}", "grip {o}", "seize {o}", "get a firm hold on {o}"],
    "lift": ["raise {o}", "hoist {o}", "pick {o} up", "bring {o} up off the table",
             "elevate {o}"],
    "place": ["set {o} down", "put {o} back on the table", "lay {o} down", "rest {o} on the "
              "table", "lower {o} onto the table"],
    "move": ["slide {o} over", "shift {o} to a new spot", "carry {o} somewhere else",
             "relocate {o}", "drag {o} across the table"],
    "rotate": ["turn {o} around", "spin {o}", "twist {o}", "swivel {o}", "turn {o}"],
    "shake": ["jiggle {o}", "wiggle {o} back and forth", "rattle {o}", "jostle {o}"],
    "pour": ["tip {o} over", "tilt {o} to empty it", "empty {o} out", "tip out {o}"],
    "open": ["unfold {o}", "raise the lid of {o}", "crack {o} ajar",
             "swing the lid of {o} up"],
    "close": ["shut {o}", "snap {o} shut", "fold {o} flat", "swing the lid of {o} down"],
    "hand over": ["offer {o} to someone", "hold {o} out for someone", "present {o}",
                  "give {o} away"],
    "inspect": ["look {o} over", "examine {o}", "study {o} closely", "check {o} out"],
    "pass": ["switch {o} to the other hand", "transfer {o} between your hands",
             "swap {o} from one hand to the other"],
}
HAND_PHRASES = {
    "right": ["using your right", "right-handed", "with your right one", "with the right palm",
              "using just the right"],
    "left": ["using your left", "left-handed", "with your left one", "with the left palm",
             "using just the left"],
    "both": ["two-handed", "with both of your hands", "using a pair of hands",
             "with your two hands", "using both palms"],
}
OBJECT_WORDS = {"box_lid": "box", "spray_bottle": "spray bottle"}
EXTRAS = ["gently", "slowly", "carefully", "quickly", "a few times", "please"]
JOINERS = [" and afterwards ", " and after that ", ", followed by ", ", next ", " and later "]
SHAPES = [
    "{body}.", "Could you {body}?", "I'd like you to {body}.", "{Extra}, {body}.",
    "Can you {body} for me?", "{body}, {extra}.", "Go ahead and {body}.",
    "Your job: {body}.", "Now {body}.", "Hey robot, {body}.",
]


def _clause(verb: str, hands: str, first: bool, obj: str, rng: np.random.Generator) -> str:
    target = f"the {obj}" if first else "it"
    phrase = str(rng.choice(VERB_SYNONYMS[verb])).format(o=target)
    hand = str(rng.choice(HAND_PHRASES[hands]))
    return f"{phrase} {hand}" if rng.random() < 0.6 else f"{hand}, {phrase}"


def _prompt(clauses, obj: str, rng: np.random.Generator) -> str:
    parts = [_clause(v, h, i == 0, obj, rng) for i, (v, h) in enumerate(clauses)]
    body = parts[0]
    for p in parts[1:]:
        body += str(rng.choice(JOINERS)) + p
    shape = str(rng.choice(SHAPES))
    extra = str(rng.choice(EXTRAS))
    text = shape.format(body=body, extra=extra, Extra=extra.capitalize())
    return text[0].upper() + text[1:]


def _chains(captions_json: str):
    import json
    with open(captions_json, encoding="utf-8") as fh:
        entries = json.load(fh)
    out = []
    for entry in entries.values():
        segs = entry.get("segments") or []
        if entry.get("split") != "train" or not segs or len(segs) > 2:
            continue
        out.append((entry["object_id"], tuple((s["verb"], s["hands"]) for s in segs)))
    return sorted(set(out))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", required=True, help="a procedural corpus (its captions.json)")
    ap.add_argument("--out", default=os.path.join("config", "lm", "paraphrases.yaml"))
    ap.add_argument("--num", type=int, default=120)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    chains = _chains(os.path.join(args.corpus, "captions.json"))
    picks = rng.choice(len(chains), size=min(args.num, len(chains)), replace=False)
    items = []
    for k in sorted(int(p) for p in picks):
        object_id, clauses = chains[k]
        obj = OBJECT_WORDS.get(object_id, object_id)
        canonical = (canonical_caption(clauses[0][0], obj, clauses[0][1]) if len(clauses) == 1
                     else describe(list(clauses), obj)[0])
        items.append(dict(prompt=_prompt(clauses, obj, rng), canonical=canonical,
                          object=object_id, verbs=[v for v, _ in clauses],
                          hands=[h for _, h in clauses]))
    doc = dict(description="Prompts worded unlike the training captions, each labelled with "
               "the canonical caption it means (scripts/make_paraphrases.py)", items=items)
    with open(args.out, "w", encoding="utf-8") as fh:
        yaml.safe_dump(doc, fh, sort_keys=False, width=100)
    print(f"wrote {len(items)} prompts to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
