"""The clause reader: what a caption names, read from the HOI codes."""

import json
import os

import numpy as np
import pytest

from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.data.captions import TRAIN_TEMPLATES, describe
from hoigpt_ros.data.procedural.motion import VERBS
from hoigpt_ros.models.eval_baselines import clauses_named
from hoigpt_ros.models.lm.clause_reader import (MOTION_CLIP, NO_VERB, READER_FILE,
                                                ClauseReader, ReaderTrainConfig, _to_numpy,
                                                _torch_reader, clauses_from_steps,
                                                step_labels, template_of, train_clause_reader)
from hoigpt_ros.models.lm.data import TOKENS_JSON, TOKENS_NPZ
from hoigpt_ros.models.lm.step_motion import MOTION_NPZ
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


@pytest.mark.parametrize("motion_width", [0, 7])
def test_numpy_inference_matches_the_torch_network(motion_width):
    import torch
    rng = np.random.default_rng(0)
    cfg = ReaderTrainConfig(embed=4, width=8, dilations=(1, 2, 4))
    torch.manual_seed(0)
    net = _torch_reader(HAND_CODES, OBJECT_CODES, cfg, motion_width).eval()
    scale = (rng.normal(size=motion_width).astype(np.float32),
             rng.uniform(0.5, 2.0, motion_width).astype(np.float32))
    reader = _to_numpy(net, cfg, 4.0, scale)
    codes = rng.integers(0, 30, size=(17, 3))
    motion = rng.normal(size=(17, motion_width)).astype(np.float32) * 3
    motion[0, :] = 1e3  # far outside the training motion: read as MOTION_CLIP deviations
    with torch.no_grad():
        seen = torch.from_numpy(np.clip((motion - scale[0]) / scale[1], -MOTION_CLIP,
                                        MOTION_CLIP))[None]
        vl, hl = net(torch.from_numpy(codes)[None], seen if motion_width else None,
                     torch.ones((1, 17), dtype=torch.bool))
    verb_p, hand_p = reader.step_probabilities(codes, motion if motion_width else None)
    np.testing.assert_allclose(verb_p, torch.softmax(vl[0], -1).numpy(), atol=1e-5)
    np.testing.assert_allclose(hand_p, torch.softmax(hl[0], -1).numpy(), atol=1e-5)
    with pytest.raises(InvalidInput) as err:
        reader.step_probabilities(np.full((3, 3), HAND_CODES))
    assert err.value.field == "codes"
    if motion_width:
        for bad in (None, motion[:5], np.full_like(motion, np.nan)):
            with pytest.raises(InvalidInput) as err:
                reader.step_probabilities(codes, bad)
            assert err.value.field == "motion"


def _chain(rng):
    verbs = rng.choice(len(VERBS), size=int(rng.integers(1, 4)), replace=False)
    return [(VERBS[v], ("left", "right", "both")[int(rng.integers(3))]) for v in verbs]


def _write_corpus(directory, rng, count=160, verb_in="codes"):
    """A token corpus whose codes carry the hands (hand codes) and the verb.

    ``verb_in`` "codes": the hand and object codes carry the verb; "motion": only the
    token corpus' step motion (``motion.npz``: a noisy one-hot and a noise value) does.
    """
    codes, entries, motion = [], [], []
    for i in range(count):
        steps, segs, t = [], [], 0
        for verb, hands in _chain(rng):
            n = int(rng.integers(4, 9))
            v = VERBS.index(verb)
            code = 1 + v if verb_in == "codes" else 1  # an acting hand's code
            left = code if hands in ("left", "both") else 0
            right = code if hands in ("right", "both") else 0
            for _ in range(n):
                obj = v * 2 + int(rng.integers(2)) if verb_in == "codes" else \
                    int(rng.integers(OBJECT_CODES))
                steps.append([left + 20 * int(rng.integers(2)), right, obj])
                motion.append(np.concatenate([np.eye(len(VERBS))[v], [rng.normal()]])
                              + rng.normal(0, 0.1, len(VERBS) + 1))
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
    np.savez(os.path.join(directory, MOTION_NPZ), motion=np.asarray(motion, np.float16),
             ids=np.asarray([e["id"] for e in entries]))


def test_the_reader_learns_clause_chains_and_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    tokens, lm = str(tmp_path / "tokens"), str(tmp_path / "lm")
    _write_corpus(tokens, rng)
    build_vocab(["lift the mug with right hand"] * 10,
                TokenLayout(HAND_CODES, OBJECT_CODES), 60).save(lm)
    cfg = ReaderTrainConfig(embed=8, width=32, dilations=(1, 2), epochs=12, batch=16,
                            lr=1e-2, crop=0.3, motion=False)
    out = train_clause_reader(tokens, lm, cfg, progress=False)
    assert out["val"] == 32 and out["val_chain_accuracy"] >= 0.8, out
    reader = ClauseReader.load(lm, HAND_CODES, OBJECT_CODES)
    assert reader.motion_width == 0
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


def test_a_verb_that_only_the_motion_shows_is_read_with_it(tmp_path):
    tokens, lm = str(tmp_path / "tokens"), str(tmp_path / "lm")
    _write_corpus(tokens, np.random.default_rng(2), verb_in="motion")
    build_vocab(["lift the mug with right hand"] * 10,
                TokenLayout(HAND_CODES, OBJECT_CODES), 60).save(lm)
    cfg = ReaderTrainConfig(embed=8, width=32, dilations=(1, 2), epochs=12, batch=16,
                            lr=1e-2, crop=0.3)
    blind = train_clause_reader(tokens, lm, ReaderTrainConfig(**{**cfg.__dict__,
                                                                 "motion": False}),
                                progress=False)
    seeing = train_clause_reader(tokens, lm, cfg, progress=False)
    assert seeing["val_chain_accuracy"] >= 0.8 > 0.3 >= blind["val_chain_accuracy"], \
        (seeing, blind)
    reader = ClauseReader.load(lm, HAND_CODES, OBJECT_CODES)
    assert reader.motion_width == len(VERBS) + 1
    codes = np.array([[0, 1, 3]] * 6)
    motion = np.array([np.eye(len(VERBS) + 1)[VERBS.index("rotate")]] * 6)
    assert reader.read(codes, motion) == [("rotate", "right")]
    os.remove(os.path.join(tokens, MOTION_NPZ))
    with pytest.raises(InvalidInput, match=MOTION_NPZ) as err:
        train_clause_reader(tokens, lm, cfg, progress=False)
    assert err.value.field == "data"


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
