"""Tests of the optional real-MANO loader and skinning (hoigpt_ros.core.mano)."""

import os
import pickle
import sys
import types

import numpy as np
import pytest
import scipy.sparse as sparse
import torch

from hoigpt_ros.core import mano
from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.errors import InvalidInput

pytestmark = pytest.mark.unit

PARENTS = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]


class _FakeCh:
    """Pickles like chumpy.ch.Ch (a __dict__ with the value under 'x')."""

    def __init__(self, x):
        self.x = x


@pytest.fixture
def fake_chumpy(monkeypatch):
    """Register a module 'chumpy.ch' so pickle writes chumpy globals, as the real files do."""
    module = types.ModuleType("chumpy.ch")
    _FakeCh.__module__ = "chumpy.ch"
    _FakeCh.__qualname__ = "Ch"
    module.Ch = _FakeCh
    monkeypatch.setitem(sys.modules, "chumpy", types.ModuleType("chumpy"))
    monkeypatch.setitem(sys.modules, "chumpy.ch", module)
    return _FakeCh


def synthetic_arrays(seed=0, vertices=778):
    """Random but valid MANO-layout arrays; each vertex weighted to one or two joints."""
    rng = np.random.default_rng(seed)
    joints = rng.normal(scale=0.03, size=(16, 3))
    owner = rng.integers(0, 16, size=vertices)
    v_template = joints[owner] + rng.normal(scale=0.01, size=(vertices, 3))
    weights = np.zeros((vertices, 16))
    weights[np.arange(vertices), owner] = 0.7
    weights[np.arange(vertices), np.array(PARENTS)[owner].clip(0)] += 0.3
    regressor = np.zeros((16, vertices))
    for j in range(16):  # each joint the mean of its own vertices
        ids = np.flatnonzero(owner == j)
        regressor[j, ids] = 1.0 / max(len(ids), 1)
    kintree = np.array([[2 ** 32 - 1] + PARENTS[1:], list(range(16))], dtype=np.int64)
    return dict(v_template=v_template, J_regressor=sparse.csc_matrix(regressor),
                weights=weights, kintree_table=kintree,
                shapedirs=rng.normal(scale=1e-3, size=(vertices, 3, 10)),
                posedirs=rng.normal(scale=1e-4, size=(vertices, 3, 135)),
                f=rng.integers(0, vertices, size=(1538, 3)),
                hands_components=np.linalg.qr(rng.normal(size=(45, 45)))[0],
                hands_mean=rng.normal(scale=0.1, size=45), bs_type="lrotmin")


def write_pickle(tmp_path, data, name="MANO_RIGHT.pkl"):
    path = os.path.join(tmp_path, name)
    with open(path, "wb") as handle:
        pickle.dump(data, handle, protocol=2)
    return path


def test_chumpy_pickle_identity_pose_gives_template_plus_shape(tmp_path, fake_chumpy):
    arrays = synthetic_arrays()
    data = dict(arrays)
    for key in ("v_template", "shapedirs", "posedirs", "weights"):
        data[key] = fake_chumpy(arrays[key])
    model = mano.load_mano_model(write_pickle(tmp_path, data))
    assert model.side == "right" and model.num_betas == 10
    betas = np.linspace(-1, 1, 10)
    out = model.forward(betas, np.zeros(3), -arrays["hands_mean"], np.zeros(3))
    shaped = arrays["v_template"] + arrays["shapedirs"] @ betas
    np.testing.assert_allclose(out.vertices, shaped, atol=1e-12)
    np.testing.assert_allclose(out.joints, arrays["J_regressor"].toarray() @ shaped,
                               atol=1e-12)


def test_root_rotation_rotates_everything_about_the_root(tmp_path):
    arrays = synthetic_arrays(1)
    model = mano.load_mano_model(write_pickle(tmp_path, arrays, "MANO_LEFT.pkl"),
                                 flat_hand_mean=True)
    assert model.side == "left"
    rng = np.random.default_rng(2)
    pose = rng.normal(scale=0.3, size=45)
    betas = rng.normal(size=10)
    base = model.forward(betas, np.zeros(3), pose)
    aa = np.array([0.4, -1.0, 0.7])
    turned = model.forward(betas, aa, pose, transl=np.array([0.1, 0.2, 0.3]))
    root = base.joints[0]
    rotation = rot.axis_angle_to_matrix(aa)
    want = (base.vertices - root) @ rotation.T + root + np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(turned.vertices, want, atol=1e-10)
    want_j = (base.joints - root) @ rotation.T + root + np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(turned.joints, want_j, atol=1e-10)


def test_finger_pose_moves_only_weighted_vertices_and_torch_matches(tmp_path):
    arrays = synthetic_arrays(3)
    model = mano.load_mano_model(write_pickle(tmp_path, arrays), flat_hand_mean=True)
    pose = np.zeros((2, 45))
    pose[1, 3 * 14:3 * 15] = [0.0, 0.0, 1.0]  # thumb IP (joint 15) only
    out = model.forward(np.zeros((2, 10)), np.zeros((2, 3)), pose)
    moved = np.linalg.norm(out.vertices[1] - out.vertices[0], axis=-1) > 1e-9
    weighted = arrays["weights"][:, 15] > 0
    assert moved.any()
    # pose blend shapes move everything slightly, so compare the big motions only
    big = np.linalg.norm(out.vertices[1] - out.vertices[0], axis=-1) > 1e-3
    assert np.all(weighted[big])
    out_t = model.forward(torch.zeros(2, 10), torch.zeros(2, 3, dtype=torch.float64),
                          torch.tensor(pose, requires_grad=True))
    np.testing.assert_allclose(out_t.vertices.detach().numpy(), out.vertices, atol=1e-10)
    pose_t = torch.tensor(pose, requires_grad=True)
    model.forward(np.zeros(10), torch.zeros(2, 3, dtype=torch.float64),
                  pose_t).vertices.sum().backward()
    assert pose_t.grad is not None and pose_t.grad.abs().sum() > 0
    assert model.pca_to_hand_pose(np.ones(6)).shape == (45,)


def test_keypoints_use_fingertip_vertices(tmp_path):
    model = mano.load_mano_model(write_pickle(tmp_path, synthetic_arrays(4)))
    out = model.forward(np.zeros(10), np.zeros(3), np.zeros(45))
    kp = model.keypoints(out)
    assert kp.shape == (21, 3)
    np.testing.assert_allclose(kp[16:], out.vertices[mano.TIP_VERTEX_IDS])


def test_missing_file_and_key_are_named(tmp_path):
    with pytest.raises(InvalidInput, match="path"):
        mano.load_mano_model(os.path.join(tmp_path, "nope.pkl"))
    arrays = synthetic_arrays(5)
    del arrays["posedirs"]
    with pytest.raises(InvalidInput, match="posedirs"):
        mano.load_mano_model(write_pickle(tmp_path, arrays))
    arrays = synthetic_arrays(5)
    arrays["weights"] = arrays["weights"][:, :15]
    with pytest.raises(InvalidInput, match="weights"):
        mano.load_mano_model(write_pickle(tmp_path, arrays))


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned > /dev/null",))


def test_pickle_with_arbitrary_globals_is_refused(tmp_path):
    arrays = synthetic_arrays(6)
    arrays["extra"] = _Evil()
    path = write_pickle(tmp_path, arrays)
    with pytest.raises(InvalidInput, match="not allowed"):
        mano.load_mano_model(path)
    garbage = os.path.join(tmp_path, "garbage.pkl")
    with open(garbage, "wb") as handle:
        handle.write(b"not a pickle at all")
    with pytest.raises(InvalidInput, match="path"):
        mano.load_mano_model(garbage)


def test_bad_pose_shapes_are_named(tmp_path):
    model = mano.load_mano_model(write_pickle(tmp_path, synthetic_arrays(7)))
    with pytest.raises(InvalidInput, match="hand_pose"):
        model.forward(np.zeros(10), np.zeros(3), np.zeros(44))
    with pytest.raises(InvalidInput, match="betas"):
        model.forward(np.zeros(11), np.zeros(3), np.zeros(45))
    with pytest.raises(InvalidInput, match="global_orient"):
        model.forward(np.zeros(10), np.full(3, np.nan), np.zeros(45))
