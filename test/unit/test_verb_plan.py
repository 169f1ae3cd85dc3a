"""The verb plan: the verbs a prompt asks for, read from its clauses, checked on motion."""

import numpy as np
import pytest

from hoigpt_ros.core.errors import HOIError
from hoigpt_ros.models.lm.durations import without_durations
from hoigpt_ros.models.lm.hand_plan import without_hand_phrases
from hoigpt_ros.models.lm.verb_plan import (VERB_FILE, VerbReader, prompt_clauses,
                                            training_clauses, verbs_missed)

pytestmark = [pytest.mark.unit, pytest.mark.usefixtures("one_thread")]

CAPTIONS = [("Lift the {} with left hand.", ["lift"]),
            ("Rotate the {} with right hand, then put it down with left hand.",
             ["rotate", "place"]),
            ("Grasp the {} with both hands, then move it with right hand.", ["grasp", "move"]),
            ("The person shakes the {} with the left hand.", ["shake"]),
            ("Open the {} with both hands.", ["open"])]
OBJECTS = ("mug", "box", "ball")


@pytest.mark.parametrize("text, clauses", [
    ("Pick up the mug with your right hand, then put it down using both hands.",
     ["pick up it", "put it down"]),
    ("Using just the left, reach for the mug; next slide it over with your left one.",
     ["reach for it", "slide it over"]),
    ("Lift the mug. Shake it a few times!", ["lift it", "shake it a few times"]),
    ("Turn the mug to the left and after that open it two-handed.",
     ["turn it to the left", "open it"]),  # a direction is not a hand
    ("Hold the mug in a pair of hands, followed by lifting it with both of your hands",
     ["hold it", "lifting it"]),
    ("Pick up the mug with your right hand and put it back down, for 10 seconds.",
     ["pick up it", "put it back down"]),
    ("Shake the mug up and down over half a minute", ["shake it up down"]),
    ("with the left hand", []),
])
def test_prompt_clauses_split_at_sequence_words_without_hands_or_the_object(text, clauses):
    assert prompt_clauses(text, ["mug"]) == clauses


def test_without_durations_drops_each_duration_phrase_and_its_preposition():
    assert without_durations("Lift the mug for 10 seconds, then put it down in 2 s.") \
        == "Lift the mug , then put it down ."
    assert without_durations("a 6-second lift over a minute and a half") == "a lift"
    assert without_durations("lift it twice") == "lift it twice"


def test_without_hand_phrases_keeps_everything_else():
    assert without_hand_phrases("Put it down with your LEFT hand, gently.") \
        == "put it down , gently ."
    assert without_hand_phrases("right away, turn it right") == "right away , turn it right"


@pytest.fixture(scope="module")
def reader():
    from hoigpt_ros.models.pretrained_text import shared_encoder
    rows = [(c.format(o), verbs, [o]) for c, verbs in CAPTIONS for o in OBJECTS]
    seen = training_clauses(rows)
    clauses = sorted(seen)
    return VerbReader(clauses, [max(seen[c], key=seen[c].get) for c in clauses],
                      shared_encoder().sentences(clauses))


def test_training_clauses_line_up_with_their_verbs(reader):
    assert dict(zip(reader.clauses, reader.verbs)) == {
        "lift it": "lift", "rotate it": "rotate", "put it down": "place", "grasp it": "grasp",
        "move it": "move", "the person shakes it": "shake", "open it": "open"}
    # a caption that does not split into its segments' count is left out
    assert training_clauses([("Lift the mug, rotate it.", ["lift", "rotate"], ["mug"])]) \
        == {}


def test_the_reader_reads_each_clause_in_the_real_minilm_space(reader):
    got = reader.read("Lift the kettle with your right hand, then rotate it.", ["kettle"])
    assert [v for v, _ in got] == ["lift", "rotate"] and all(s > 0.9 for _, s in got)
    assert [v for v, _ in reader.read("The person is shaking the bowl.", ["bowl"])] \
        == ["shake"]
    (verb, similarity), = reader.read("Sing a song about the weather.")
    assert verb is None and similarity < reader.min_similarity
    assert reader.read("with the left hand") == []


def test_the_reader_round_trips_and_a_bad_file_is_a_model_error(reader, tmp_path):
    reader.save(str(tmp_path))
    again = VerbReader.load(str(tmp_path))
    assert again.clauses == reader.clauses and again.verbs == reader.verbs
    text = "Grasp the cup with both hands, then move it."
    assert again.read(text, ["cup"]) == reader.read(text, ["cup"])
    assert VerbReader.load(str(tmp_path / "none")) is None
    (tmp_path / VERB_FILE).write_bytes(b"not an npz")
    with pytest.raises(HOIError) as err:
        VerbReader.load(str(tmp_path))
    assert err.value.field == VERB_FILE
    np.savez(tmp_path / VERB_FILE, clauses=np.array(["lift it"]), verbs=np.array([]),
             embeddings=np.zeros((1, 4), np.float32), nearest=np.int64(5),
             min_similarity=np.float64(0.3))
    with pytest.raises(HOIError) as err:
        VerbReader.load(str(tmp_path))
    assert "1 clauses, 0 verbs" in str(err.value)


def test_verbs_missed_counts_the_verbs_the_object_motion_does_not_show():
    from hoigpt_ros.data.procedural import generate_sequence
    for i in range(2, 40):
        seq = generate_sequence(i)
        verbs = [s["verb"] for s in seq.meta["segments"]]
        if "lift" in verbs:
            break
    else:
        pytest.fail("no lift in the first procedural sequences")
    assert verbs_missed(seq, verbs) == 0
    frozen = seq.copy()
    frozen.object[:] = seq.object[:1]
    moving = [v for v in verbs if v in ("lift", "move", "place", "hand over", "rotate")]
    assert verbs_missed(frozen, verbs) == len(moving) >= 1
    assert verbs_missed(frozen, ["approach", "grasp", None]) == 0  # no motion to check
