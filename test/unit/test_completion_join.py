"""Joining a completion to the frames it was given."""

import numpy as np
import pytest

from hoigpt_ros.core import sequence as sq
from hoigpt_ros.models.lm.completion_join import FADE_S, join_to_given

pytestmark = pytest.mark.unit

T, FPS = 40, 30.0


def _walk():
    """(T, 208) frames: identity rotations, every translation moving 1 cm a frame."""
    rest = np.repeat(np.eye(3)[None, None], 16, 1).repeat(T, 0)
    line = np.outer(np.arange(T) * 0.01, [1.0, 0.5, 0.2])
    obj = sq.object_feature(line, np.repeat(np.eye(3)[None], T, 0), np.zeros(T))
    return np.concatenate([sq.hand_feature(line, rest), sq.hand_feature(-line, rest), obj], 1)


def _shifted(frames, shift):
    out = frames.copy()
    for block in (sq.LEFT, sq.RIGHT, sq.OBJECT):
        out[:, block][:, :3] += shift  # the translations only: rotations stay exact
    return out


def test_an_interpolation_keeps_its_ends_and_blends_the_decoders_errors_away():
    given = _walk()
    known = np.zeros(T, bool)
    known[:10] = known[30:] = True
    ramp = np.linspace(0.0, 1.0, T)[:, None] * np.array([0.1, -0.2, 0.05])
    completed = _shifted(given, ramp)  # the decoder's error grows along the sequence
    out = join_to_given(given, completed, known, FPS)
    np.testing.assert_allclose(out[known], given[known], atol=1e-12)
    # a linearly growing error is taken away exactly in between
    np.testing.assert_allclose(out, given, atol=1e-9)
    # a constant decoder offset: the generated span is the model's motion, put back
    out = join_to_given(given, _shifted(given, [0.3, 0.0, 0.0]), known, FPS)
    np.testing.assert_allclose(out, given, atol=1e-9)


def test_a_prediction_starts_where_the_given_frames_end_and_then_goes_its_own_way():
    given = _walk()
    known = np.zeros(T, bool)
    known[:8] = True
    completed = _shifted(given, [0.2, 0.0, 0.0])
    out = join_to_given(given, completed, known, FPS)
    np.testing.assert_allclose(out[known], given[known], atol=1e-12)
    step = np.abs(out[8, :3] - out[7, :3]).max()
    assert step < 0.02 + 0.2 / (FADE_S * FPS) + 1e-9  # its own 1 cm step, no 20 cm jump
    fade = int(FADE_S * FPS)
    np.testing.assert_allclose(out[8 + fade:], completed[8 + fade:], atol=1e-9)


def test_nothing_given_nothing_changed_and_shapes_must_agree():
    given = _walk()
    completed = _shifted(given, [0.1, 0.1, 0.1])
    np.testing.assert_allclose(join_to_given(given, completed, np.zeros(T, bool)), completed)
    with pytest.raises(ValueError):
        join_to_given(given[:5], completed, np.zeros(T, bool))
