"""How well a language model takes prompts: wording it never saw, and what the motion does.

* :func:`prompt_likelihood` — teacher-forced: the mean negative log-likelihood per
  target id (and next-id accuracy) of a sequence's HOI tokens given (a) its training-
  template caption, (b) its held-out-template caption, (c) another sequence's caption
  and (d) a paraphrase that means the same chain of actions (beside its canonical
  caption). (c) minus (a) is how much the model reads the caption at all; (b) or (d)
  minus (a) is what unfamiliar wording costs. Cheap enough to compare prompt readers
  at equal training budgets.
* :func:`motion_content` — generated motion judged without the language model: which
  hands touch the object (a keypoint within ``TOUCH_M`` of its surface), and for each
  named verb whether the motion shows it (the object rises for lift; tilts for pour /
  rotate; its lid angle changes for open / close; it travels for move / hand over /
  place; it shakes for shake; the touching hand changes for pass). A prompt passes when
  the hands that touch are the labelled ones and every verb's check holds.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from ...core.sequence import HAND_SIDES, HOISequence
from .data import ExampleMaker, TokenizedSequence
from .prompts import instruction
from .verb_plan import VERB_CHECKS

# a hand touches when one of its 21 keypoints is this close to the surface on at least
# this share of the frames (both agree with the corpus' contact labels on 80 of 80 test
# sequences)
TOUCH_M, TOUCH_SHARE = 0.02, 0.05


def _nll(model: Any, batcher: Any, examples: List[Any]) -> Dict[str, float]:
    import torch
    batch = batcher.batch(examples)
    with torch.no_grad():
        out = model(**batch)
    labels = batch["labels"]
    valid = labels >= 0
    acc = (out.logits.argmax(-1) == labels)[valid].float().mean()
    return dict(nll=float(out.loss.item()), acc=float(acc.item()))


def prompt_likelihood(model: Any, vocab: Any, cfg: Any, seqs: Sequence[TokenizedSequence],
                      paraphrases: Sequence[Mapping[str, Any]], max_steps: int = 32,
                      limit: int = 64) -> Dict[str, Dict[str, float]]:
    """Teacher-forced t2hoi NLL/accuracy under the three wordings (see the module doc)."""
    from .train import Batcher
    reader = None
    if cfg.prompt_reader == "minilm":
        from ..pretrained_text import shared_encoder
        reader = shared_encoder()
    batcher = Batcher(vocab, cfg, reader)
    maker = ExampleMaker(vocab)
    model.eval()
    rows: Dict[str, List[Any]] = {"training template": [], "held-out template": [],
                                  "another sequence's caption": []}
    chosen = [s for s in seqs[:limit] if s.captions]
    for k, seq in enumerate(chosen):
        codes = seq.codes[:max_steps]
        target = maker.hoi_ids(codes) + [vocab.eos]
        rows["training template"].append(_example(seq.captions[0], target))
        # the caption of the next sequence: how much the model reads the caption at all
        other = chosen[(k + 1) % len(chosen)].captions[0]
        rows["another sequence's caption"].append(_example(other, target))
        if seq.heldout:
            rows["held-out template"].append(_example(seq.heldout[0], target))
    rows["paraphrase"] = []
    by_label = {(s.object_id, tuple((g["verb"], g["hands"]) for g in s.segments)): s
                for s in seqs}
    for item in paraphrases:
        key = (item["object"], tuple(zip(item["verbs"], item["hands"])))
        seq = by_label.get(key)
        if seq is not None:
            target = maker.hoi_ids(seq.codes[:max_steps]) + [vocab.eos]
            rows["paraphrase"].append(_example(item["prompt"], target))
            rows.setdefault("its canonical caption", []).append(
                _example(item["canonical"], target))
    return {name: dict(_nll(model, batcher, ex), count=len(ex))
            for name, ex in rows.items() if ex}


def caption_reading(model: Any, vocab: Any, cfg: Any, seqs: Sequence[TokenizedSequence],
                    max_steps: int = 32, limit: int = 64) -> Dict[str, Dict[str, float]]:
    """Teacher-forced hoi2t NLL of each sequence's own caption and of another's.

    Equal figures mean the captioner does not read its HOI input: it writes the
    corpus' most likely caption whatever the motion.
    """
    from .data import Example
    from .train import Batcher
    reader = None
    if cfg.prompt_reader == "minilm":
        from ..pretrained_text import shared_encoder
        reader = shared_encoder()
    batcher, maker = Batcher(vocab, cfg, reader), ExampleMaker(vocab)
    model.eval()
    chosen = [s for s in seqs[:limit] if s.captions]
    rows: Dict[str, List[Any]] = {"own caption": [], "another sequence's caption": []}
    for k, seq in enumerate(chosen):
        ids = maker.hoi_ids(seq.codes[:max_steps])
        other = chosen[(k + 7) % len(chosen)].captions[0]
        for name, text in (("own caption", seq.captions[0]),
                           ("another sequence's caption", other)):
            rows[name].append(Example("hoi2t", instruction("hoi2t"), ids,
                                      vocab.encode_text(text) + [vocab.eos]))
    return {name: dict(_nll(model, batcher, ex), count=len(ex))
            for name, ex in rows.items() if ex}


def _example(text: str, target: List[int]):
    from .data import Example
    return Example("t2hoi", instruction("t2hoi", text), [], target)


# ------------------------------------------------------------- motion checks
def touching_hands(seq: HOISequence, obj: Any) -> List[str]:
    """Return the sides with a keypoint within TOUCH_M of the object on TOUCH_SHARE frames."""
    from ...core import geometry, hand
    out = []
    for s, side in enumerate(HAND_SIDES):
        fk = hand.hand_fk_from_feature(seq.hand(side).astype(np.float64), side,
                                       float(seq.hand_scale[s]))
        sd = geometry.signed_distance_world(obj, fk.keypoints,
                                            seq.object.astype(np.float64))[0]
        if np.mean(sd.min(axis=1) < TOUCH_M) >= TOUCH_SHARE:
            out.append(side)
    return out


def motion_content(seq: HOISequence, obj: Any, verbs: Sequence[str], hands: Sequence[str]
                   ) -> Dict[str, Any]:
    """Judge what the motion shows against the labels (see the module docstring)."""
    touching = touching_hands(seq, obj)
    wanted = sorted({"left", "right"} if "both" in hands else set(hands))
    verb_ok = {v: bool(VERB_CHECKS[v](seq)) for v in verbs if v in VERB_CHECKS}
    hands_ok = sorted(touching) == wanted
    return dict(touching=touching, wanted=wanted, hands_ok=bool(hands_ok), verbs=verb_ok,
                passed=bool(hands_ok) and all(verb_ok.values()))


def paraphrase_content(runtime: Any, items: Sequence[Mapping[str, Any]], seed: int = 0,
                       limit: Optional[int] = None, progress: bool = True,
                       candidates: int = 1) -> Dict[str, Any]:
    """Generate each paraphrase prompt once and judge the motion (:func:`motion_content`).

    ``candidates`` > 1 judges the sample the runtime keeps of that many
    (``LanguageRuntime.generate``: the one the robot gate is likeliest to pass). Each
    sample is captioned too (``LanguageRuntime.caption``), and ``caption_named`` says
    whether its caption names the prompt's object and every (verb, hands) clause
    (``captions_rate``; ``captions_of_passed``: among the samples the judge passes).
    """
    from ...core import objects
    from ...core.progress import progress_bar
    from ..eval_baselines import clauses_named, without_text
    from .runtime import Sampling
    rows = []
    for k, item in enumerate(progress_bar(list(items)[:limit], desc="paraphrases",
                                          unit="prompt", enabled=progress)):
        obj = objects.get_object(item["object"])
        seq = runtime.generate(item["prompt"], obj, None, 1, Sampling(1.0, 0, 1.0, seed + k),
                               candidates=candidates)[0]
        caption = runtime.caption(without_text(seq.copy()))
        rows.append(dict(prompt=item["prompt"], hand_plan=seq.meta.get("hand_plan"),
                         caption=caption,
                         caption_named=clauses_named(caption, list(zip(item["verbs"],
                                                                       item["hands"])),
                                                     item["object"]),
                         **motion_content(seq, obj, item["verbs"], item["hands"])))
    passed = sum(r["passed"] for r in rows)
    judged = [r for r in rows if r["passed"]]
    return dict(count=len(rows), passed=passed, rate=passed / max(1, len(rows)),
                hands_rate=sum(r["hands_ok"] for r in rows) / max(1, len(rows)),
                captions_rate=sum(r["caption_named"] for r in rows) / max(1, len(rows)),
                captions_of_passed=sum(r["caption_named"] for r in judged) / max(1, len(judged)),
                rows=rows)
