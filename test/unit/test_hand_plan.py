"""The hand plan: a reader of which hands act, and the grammar holding the other hand."""

import numpy as np
import pytest

from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.models.lm.decode import sample_next
from hoigpt_ros.models.lm.grammar import Grammar, hoi_span
from hoigpt_ros.models.lm.hand_plan import (PLAN_FILE, HandPlanReader, plan_label,
                                            resting_codes, stated_plan)
from hoigpt_ros.models.lm.vocab import build_vocab
from hoigpt_ros.models.tokens import TokenLayout

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

CAPTIONS = [("Lift the {} with left hand.", "left"), ("Lift the {} with right hand.", "right"),
            ("Lift the {} with both hands.", "both"),
            ("Rotate the {} with left hand, then put it down with left hand.", "left"),
            ("Grasp the {} with right hand, then move it with right hand.", "right"),
            ("Pass the {} with left hand, then hand it over with right hand.", "both")]
OBJECTS = ("mug", "box", "ball", "bottle", "laptop")


def test_plan_label_joins_the_clauses_hands():
    assert plan_label(["left", "left"]) == "left"
    assert plan_label(["right"]) == "right"
    assert plan_label(["left", "right"]) == plan_label(["both", "left"]) == "both"
    assert plan_label([]) == "both"
    with pytest.raises(InvalidInput) as err:
        plan_label(["third"])
    assert err.value.field == "hands"


@pytest.mark.parametrize("text, plan", [
    ("Lift the mug with left hand.", "left"),
    ("Using just the left, reach for the ball, next slide it over with your left one.", "left"),
    ("Could you right-handed, lower the can, then raise it using just the right?", "right"),
    ("Turn the bottle around using your right and afterwards grip it with the left palm.",
     "both"),
    ("Grab the mug left-handed, then pass it to your right hand.", "both"),
    ("Grip the plate using a pair of hands.", "both"),
    ("Raise it using both.", "both"),
    ("Hold the box two-handed", "both"),
    ("Slide the mug to the left with your right hand.", "right"),
    ("Turn it right using both hands.", "both"),
    ("Don't use your left hand; lift the cup with the right.", "right"),
    ("Lift the cup without the right hand, with the left one.", "left"),
    ("Pick up the mug right away.", None),
    ("Put the bottle down right next to the plate.", None),
    ("grab the cup and shake it", None),
    ("", None),
])
def test_stated_plan_reads_the_side_words_that_name_a_hand(text, plan):
    assert stated_plan(text) == plan


def test_resting_codes_are_those_of_the_hand_that_never_acts():
    codes = np.array([[1, 5, 0], [2, 6, 0]])
    seen = resting_codes([(codes, ["right"]), (codes + 1, ["both"]), (codes, ["left"])], 8)
    # right-only: left slot codes 1, 2 rest; left-only: right slot codes 5, 6 rest
    assert np.flatnonzero(seen).tolist() == [1, 2, 5, 6]


def _vocab():
    return build_vocab(["lift the mug with right hand"] * 10, TokenLayout(20, 10), 60)


def test_a_resting_hand_takes_only_resting_codes_and_the_span_decodes(rng):
    vocab = _vocab()
    resting = np.zeros(20, bool)
    resting[[3, 7, 11]] = True
    for slot in (0, 1):
        slots = [None, None]
        slots[slot] = resting
        for trial in range(30):
            grammar = Grammar(vocab, "hoi", 2, 5, resting=slots)
            out = []
            while not grammar.is_complete(out):
                out.append(sample_next(rng.normal(size=vocab.size) * 5, grammar.mask(out),
                                       rng, 1.0, 0))
            streams = vocab.layout.unflatten(hoi_span(vocab, out))
            held = streams["hand_left" if slot == 0 else "hand_right"]
            assert set(held.tolist()) <= {3, 7, 11}
            assert 2 <= len(streams["object"]) <= 5
    with pytest.raises(InvalidInput) as err:
        Grammar(vocab, "hoi", 1, 4, resting=[np.zeros(20, bool), None])
    assert err.value.field == "resting"


@pytest.fixture(scope="module")
def reader():
    texts, plans = [], []
    for template, plan in CAPTIONS:
        for obj in OBJECTS:
            texts.append(template.format(obj))
            plans.append(plan)
    resting = np.zeros(1024, bool)
    resting[:10] = True
    return HandPlanReader.fit(HandPlanReader.features(texts), plans, resting)


def test_the_reader_reads_hands_in_the_real_minilm_states(reader):
    for text, plan in [("Raise the cup with left hand.", "left"),
                       ("Turn the kettle with right hand, then lower it with right hand.",
                        "right"),
                       ("Grasp the bowl with both hands.", "both")]:
        got, p = reader.read(text)
        assert got == plan and p > 0.5, (text, got, p)
    assert reader.resting_slots("left")[0] is None
    assert reader.resting_slots("left")[1].sum() == 10
    assert reader.resting_slots("both") == [None, None] == reader.resting_slots(None)


def test_an_unsure_reader_leaves_the_plan_to_the_model(reader):
    unsure = HandPlanReader(reader.weight * 0.0, reader.bias * 0.0, reader.mean, reader.scale,
                            reader.resting)
    plan, p = unsure.read("Lift the mug with left hand.")
    assert plan is None and p == pytest.approx(1 / 3)


def test_the_reader_round_trips_and_a_bad_file_is_a_model_error(reader, tmp_path):
    reader.save(str(tmp_path))
    again = HandPlanReader.load(str(tmp_path), 1024)
    feats = HandPlanReader.features(["Lift the mug with right hand."])
    assert np.allclose(again.probabilities(feats), reader.probabilities(feats))
    assert HandPlanReader.load(str(tmp_path / "none"), 1024) is None
    with pytest.raises(HOIError) as err:
        HandPlanReader.load(str(tmp_path), 512)  # another hand codebook
    assert err.value.field == PLAN_FILE
    (tmp_path / PLAN_FILE).write_bytes(b"not an npz")
    with pytest.raises(HOIError):
        HandPlanReader.load(str(tmp_path), 1024)
