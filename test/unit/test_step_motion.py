"""Step motion: what the clause reader sees of a sequence beside its codes."""

import numpy as np
import pytest

from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core import sequence as sq
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.models.lm.step_motion import (FRAME_FEATURES, frame_motion, load_corpus_motion,
                                              step_motion, still_run_seconds,
                                              write_corpus_motion)

pytestmark = pytest.mark.unit

FPS = 30.0


def _frames(n=20):
    """A still scene: object on the table at the origin, hands at rest 0.3 m beside it."""
    rest = np.repeat(np.eye(3)[None, None], 16, 1).repeat(n, 0)
    left = sq.hand_feature(np.tile([-0.3, 0.0, 0.1], (n, 1)), rest)
    right = sq.hand_feature(np.tile([0.3, 0.0, 0.1], (n, 1)), rest)
    obj = sq.object_feature(np.zeros((n, 3)), np.repeat(np.eye(3)[None], n, 0), np.zeros(n))
    return np.concatenate([left, right, obj], 1)


def test_a_still_scene_reads_its_distances_and_nothing_moving():
    f = frame_motion(_frames(), FPS)
    assert f.shape == (20, FRAME_FEATURES)
    np.testing.assert_allclose(f[:, :8], 0.0, atol=1e-9)  # object: no speed, rise, tilt
    for hand in (8, 14):  # speeds, distance, height, finger angle, still for all 20 frames
        np.testing.assert_allclose(f[:, hand:hand + 6],
                                   [[0, 0, np.hypot(0.3, 0.1), 0.1, 0, 20 / FPS]] * 20, atol=1e-6)


def test_a_lifted_and_turned_object_reads_its_rates_and_the_holding_hand_moves_with_it():
    frames = _frames()
    t = np.arange(20) / FPS
    frames[:, sq.OBJECT][:, 2] = 0.5 * t  # rises at 0.5 m/s
    turn = rot.axis_angle_to_matrix(np.outer(2.0 * t, [0.0, 0.0, 1.0]))  # 2 rad/s yaw
    frames[:, sq.OBJECT][:, 3:9] = rot.matrix_to_rotation_6d(turn)
    frames[:, sq.RIGHT][:, 2] = 0.1 + 0.5 * t  # the right wrist rides along
    f = frame_motion(frames, FPS)
    np.testing.assert_allclose(f[:, 1], 0.5, atol=1e-6)  # vertical speed
    np.testing.assert_allclose(f[:, 2:5], [[0, 0, 2.0]] * 20, atol=1e-6)  # world omega
    np.testing.assert_allclose(f[:, 6], 0.5 * t, atol=1e-6)  # height above the start
    np.testing.assert_allclose(f[:, 15], 0.0, atol=1e-6)  # right wrist: still on the object
    np.testing.assert_allclose(f[:, 19], 0.0)  # ... but moving
    np.testing.assert_allclose(f[:, 9], 0.5, atol=1e-6)  # left wrist: 0.5 m/s against it


def test_a_hold_reads_as_long_as_the_wrist_stays_still():
    speed = np.array([0.3, 0.2, 0.01, 0.0, 0.02, 0.04, 0.5, 0.0, 0.0])
    np.testing.assert_allclose(still_run_seconds(speed, FPS),
                               np.array([0, 0, 4, 4, 4, 4, 0, 2, 2]) / FPS)


def test_steps_take_their_frames_in_order_and_repeat_the_last_one():
    frames = _frames(10)
    frames[:, sq.LEFT][:, 2] = np.arange(10) * 0.01  # the left wrist height counts frames
    m = step_motion(frames, FPS, 3, frames_per_step=4)
    assert m.shape == (3, 4 * FRAME_FEATURES) and m.dtype == np.float32
    heights = m.reshape(3, 4, FRAME_FEATURES)[:, :, 11].ravel()
    np.testing.assert_allclose(heights, np.minimum(np.arange(12), 9) * 0.01, atol=1e-6)
    assert step_motion(frames[:1], FPS, 1).shape == (1, 4 * FRAME_FEATURES)  # one frame


@pytest.mark.parametrize("frames, fps, field", [
    (np.zeros((0, sq.FRAME_DIM)), FPS, "features"),
    (np.zeros((5, 7)), FPS, "features"),
    (_frames(5), 0.0, "fps"),
    (_frames(5), float("nan"), "fps"),
])
def test_bad_input_names_its_field(frames, fps, field):
    with pytest.raises(InvalidInput) as err:
        frame_motion(frames, fps)
    assert err.value.field == field


def test_a_token_corpus_gets_and_gives_back_its_sequences_motion(tmp_path):
    from hoigpt_ros.data.corpus_io import CorpusReader, write_corpus
    from hoigpt_ros.data.procedural import generate_sequence
    from hoigpt_ros.models.lm.data import build_token_corpus, load_token_corpus
    from hoigpt_ros.resources import share_path
    corpus, tokens = str(tmp_path / "corpus"), str(tmp_path / "tokens")
    write_corpus([generate_sequence(i) for i in range(2)], corpus)
    build_token_corpus(corpus, str(share_path("models", "default", "tokenizer")), tokens,
                       progress=False)
    write_corpus_motion(corpus, tokens, progress=False)
    seqs, _ = load_token_corpus(tokens)
    motions = load_corpus_motion(tokens, seqs)
    raw = CorpusReader(corpus)
    for s, m in zip(seqs, motions):
        seq = raw.get(s.seq_id)
        np.testing.assert_allclose(m, step_motion(seq.features(), seq.fps, len(s.codes)),
                                   atol=2e-3, rtol=2e-3)  # stored as float16
    with pytest.raises(InvalidInput) as err:
        load_corpus_motion(tokens, seqs[:1])
    assert err.value.field == "data"
    with pytest.raises(InvalidInput) as err:
        write_corpus_motion(str(tmp_path), tokens, progress=False)  # not its corpus
    assert err.value.field
