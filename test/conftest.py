"""Shared pytest fixtures."""

import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)


@pytest.fixture
def one_thread():
    """Run a test with one torch thread (tiny models on a busy 2-core machine)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def rng():
    """A seeded numpy generator."""
    return np.random.default_rng(1234)


def random_rotmats(rng, shape):
    """Uniform random rotation matrices of ``shape + (3, 3)``."""
    from hoigpt_ros.core import rotations as rot

    q = rng.normal(size=tuple(shape) + (4,))
    return rot.quaternion_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True))


def random_sequence(rng, num_frames=12, fps=30.0):
    """A valid HOISequence with random rotations and translations."""
    from hoigpt_ros.core import sequence as sq

    rots = random_rotmats(rng, (2, num_frames, 16))
    left = sq.hand_feature(rng.normal(size=(num_frames, 3)) * 0.2, rots[0])
    right = sq.hand_feature(rng.normal(size=(num_frames, 3)) * 0.2, rots[1])
    obj = sq.object_feature(rng.normal(size=(num_frames, 3)) * 0.1,
                            random_rotmats(rng, (num_frames,)), rng.uniform(0, 1, num_frames))
    contact = rng.uniform(size=(num_frames, 2)) > 0.5
    return sq.HOISequence(left=left, right=right, object=obj, fps=fps, object_id="box",
                          captions=["Lift the box with both hands."], contact=contact,
                          meta={"object_spec": {"id": "box", "size": [0.1, 0.1, 0.1]}})


@pytest.fixture
def private_cache(tmp_path_factory, monkeypatch):
    """Point the project's cache folder (derived hand URDFs, convex parts) into pytest's tmp."""
    monkeypatch.setenv("HOIGPT_CACHE_DIR", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def third_party_hands(tmp_path_factory):
    """The fixture hands (``robot.hand_fixtures``) as written, without base_frame: kind -> YAML."""
    from hoigpt_ros.robot.hand_fixtures import KINDS, write_third_party_hand

    out = tmp_path_factory.mktemp("third_party_hands")
    return {kind: write_third_party_hand(kind, out) for kind in KINDS}
