"""The clause reader: what a caption names, read from the HOI codes."""

import json
import os

import numpy as np
import pytest

from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.data.captions import TRAIN_TEMPLATES, describe
from hoigpt_ros.data.procedural.motion import VERBS
from hoigpt_ros.models.eval_baselines import clauses_named
from hoigpt_ros.models.lm.clause_reader import (NO_VERB, READER_FILE, ClauseReader,
                                                ReaderTrainConfig, _to_numpy, _torch_reader,
                                                clauses_from_steps, step_labels,
                                                template_of, train_clause_reader)
from hoigpt_ros.models.lm.data import TOKENS_JSON, TOKENS_NPZ
from hoigpt_ros.models.lm.vocab import build_vocab
from hoigpt_ros.models.tokens import TokenLayout

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

HAND_CODES, OBJECT_CODES = 40, 30


def _probs(labels, hands):
    """One-hot-ish per-step probabilities of verb labels and hands indices."""
    verb_p = np.full((len(labels), len(VERBS) + 1), 0.01)
    verb_p[np.arange(len(labels)), labels] = 1.0
    hand_p = np.full((len(hands), 3), 0.1)
    hand_p[np.arange(len(hands)), hands] = 1.0
    return verb_p, hand_p


def test_steps_collapse_into_clauses_and_short_runs_join_a_neighbour():
    lift, place = VERBS.index("lift"), VERBS.index("place")
    labels = [NO_VERB] * 2 + [lift] * 4 + [place] + [lift] * 3 + [place] * 5 + [NO_VERB]
    hands = [1] * 10 + [2] * 6
    # a one-step "place" inside the lift run explains 4.6 nats, less than two switches
    # at 4 nats cost; "none" runs name nothing
    assert clauses_from_steps(*_probs(labels, hands), switch_cost=4.0) == [
        ("lift", "right"), ("place", "both")]
    assert clauses_from_steps(*_probs(labels, hands), switch_cost=1.0) == [
        ("lift", "right"), ("place", "right"), ("lift", "right"), ("place", "both")]
    assert clauses_from_steps(*_probs([NO_VERB] * 5, [0] * 5)) == []


def test_step_labels_follow_the_segments():
    verbs, hands = step_labels(6, [dict(verb="grasp", hands="left", start=1, end=3),
                                   dict(verb="lift", hands="both", start=3, end=9)])
    assert verbs.tolist() == [NO_VERB, VERBS.index("grasp"), VERBS.index("grasp")] \
        + [VERBS.index("lift")] * 3
    assert hands.tolist() == [-100, 0, 0, 2, 2, 2]


def test_template_of_recognises_every_training_template():
    clauses = [("pick up", "left"), ("rotate", "both")] if "pick up" in VERBS else \
        [("lift", "left"), ("rotate", "both")]
    for template, caption in zip(TRAIN_TEMPLATES, describe(clauses, "mug")):
        assert template_of(caption) is template, caption
    assert template_of("").__name__ == "_third_person"
    assert template_of("Something else entirely.").__name__ == "_third_person"


def test_numpy_inference_matches_the_torch_network():
    import torch
    cfg = ReaderTrainConfig(embed=4, width=8, dilations=(1, 2, 4))
    torch.manual_seed(0)
    net = _torch_reader(HAND_CODES, OBJECT_CODES, cfg).eval()
    reader = _to_numpy(net, cfg, 4.0)
    codes = np.random.default_rng(0).integers(0, 30, size=(17, 3))
    with torch.no_grad():
        vl, hl = net(torch.from_numpy(codes)[None], torch.ones((1, 17), dtype=torch.bool))
    verb_p, hand_p = reader.step_probabilities(codes)
    np.testing.assert_allclose(verb_p, torch.softmax(vl[0], -1).numpy(), atol=1e-5)
    np.testing.assert_allclose(hand_p, torch.softmax(hl[0], -1).numpy(), atol=1e-5)
    with pytest.raises(InvalidInput) as err:
        reader.step_probabilities(np.full((3, 3), HAND_CODES))
    assert err.value.field == "codes"


def _chain(rng):
    verbs = rng.choice(len(VERBS), size=int(rng.integers(1, 4)), replace=False)
    return [(VERBS[v], ("left", "right", "both")[int(rng.integers(3))]) for v in verbs]


def _write_corpus(directory, rng, count=160):
    """A token corpus whose codes carry the verb (object code) and hands (hand codes)."""
    codes, entries = [], []
    for i in range(count):
        steps, segs, t = [], [], 0
        for verb, hands in _chain(rng):
            n = int(rng.integers(4, 9))
            v = VERBS.index(verb)
            left = 1 + v if hands in ("left", "both") else 0
            right = 1 + v if hands in ("right", "both") else 0
            for _ in range(n):
                steps.append([left + 20 * int(rng.integers(2)), right,
                              v * 2 + int(rng.integers(2))])
            segs.append(dict(verb=verb, hands=hands, start=t, end=t + n))
            t += n
        codes.append(np.asarray(steps, np.int16))
        entries.append(dict(id=f"s{i}", split="val" if i % 5 == 0 else "train", captions=[],
                            heldout=[], segments=segs, object_id="mug",
                            num_frames=4 * t, fps=30.0))
    os.makedirs(directory, exist_ok=True)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in codes])])
    np.savez_compressed(os.path.join(directory, TOKENS_NPZ), codes=np.concatenate(codes),
                        offsets=offsets)
    with open(os.path.join(directory, TOKENS_JSON), "w") as fh:
        json.dump(dict(format="hoigpt-token-corpus", hand_codes=HAND_CODES,
                       object_codes=OBJECT_CODES, sequences=entries), fh)


def test_the_reader_learns_clause_chains_and_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    tokens, lm = str(tmp_path / "tokens"), str(tmp_path / "lm")
    _write_corpus(tokens, rng)
    build_vocab(["lift the mug with right hand"] * 10,
                TokenLayout(HAND_CODES, OBJECT_CODES), 60).save(lm)
    cfg = ReaderTrainConfig(embed=8, width=32, dilations=(1, 2), epochs=12, batch=16,
                            lr=1e-2, crop=0.3)
    out = train_clause_reader(tokens, lm, cfg, progress=False)
    assert out["val"] == 32 and out["val_chain_accuracy"] >= 0.8, out
    reader = ClauseReader.load(lm, HAND_CODES, OBJECT_CODES)
    codes = np.array([[1 + VERBS.index("lift"), 0, 2 * VERBS.index("lift")]] * 6)
    assert reader.read(codes) == [("lift", "left")]
    with pytest.raises(HOIError):
        ClauseReader.load(lm, HAND_CODES + 1, OBJECT_CODES)
    reader.convs[1] = (reader.convs[1][0][:3], reader.convs[1][1][:3])  # a layer cut short
    reader.save(lm)
    with pytest.raises(HOIError, match="do not chain"):
        ClauseReader.load(lm, HAND_CODES, OBJECT_CODES)
    with open(os.path.join(lm, READER_FILE), "wb") as fh:
        fh.write(b"not an npz")
    with pytest.raises(HOIError):
        ClauseReader.load(lm, HAND_CODES, OBJECT_CODES)
    assert ClauseReader.load(str(tmp_path), HAND_CODES, OBJECT_CODES) is None


def test_a_token_corpus_of_other_codebooks_is_refused(tmp_path):
    tokens, lm = str(tmp_path / "tokens"), str(tmp_path / "lm")
    _write_corpus(tokens, np.random.default_rng(1), count=10)
    build_vocab(["lift the mug"] * 10, TokenLayout(64, OBJECT_CODES), 60).save(lm)
    with pytest.raises(InvalidInput) as err:
        train_clause_reader(tokens, lm, ReaderTrainConfig(epochs=1), progress=False)
    assert err.value.field == "data"


def test_rendered_captions_name_the_clauses():
    clauses = [("grasp", "left"), ("lift", "both")]
    for caption in describe(clauses, "mug"):
        assert clauses_named(caption, clauses, "mug")
        assert not clauses_named(caption, [("grasp", "right")], "mug")
