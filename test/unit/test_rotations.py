"""Rotation conversions: numpy and torch, batched, round trips below 1e-6."""

import numpy as np
import pytest
import torch

from hoigpt_ros.core import rotations as rot
from conftest import random_rotmats

pytestmark = pytest.mark.unit


def test_matrix_roundtrips_numpy(rng):
    m = random_rotmats(rng, (5, 7))
    assert np.abs(rot.rotation_6d_to_matrix(rot.matrix_to_rotation_6d(m)) - m).max() < 1e-6
    assert np.abs(rot.axis_angle_to_matrix(rot.matrix_to_axis_angle(m)) - m).max() < 1e-6
    assert np.abs(rot.quaternion_to_matrix(rot.matrix_to_quaternion(m)) - m).max() < 1e-6


def test_axis_angle_roundtrip_including_small_and_near_pi(rng):
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = np.concatenate([[0.0, 1e-9, 1e-5], rng.uniform(0, np.pi - 1e-3, 44),
                             [np.pi - 1e-4, np.pi - 1e-6, 0.5]])
    aa = axes * angles[:, None]
    back = rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(aa))
    assert np.abs(rot.axis_angle_to_matrix(back) - rot.axis_angle_to_matrix(aa)).max() < 1e-6
    ok = angles < np.pi - 1e-3
    assert np.abs(back[ok] - aa[ok]).max() < 1e-6


def test_quaternion_convention_xyzw():
    q = rot.axis_angle_to_quaternion(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    m = rot.quaternion_to_matrix(q)
    np.testing.assert_allclose(m @ np.array([1.0, 0, 0]), [0, 1, 0], atol=1e-12)


def test_6d_is_first_two_columns(rng):
    m = random_rotmats(rng, (3,))
    d6 = rot.matrix_to_rotation_6d(m)
    np.testing.assert_allclose(d6[:, :3], m[:, :, 0])
    np.testing.assert_allclose(d6[:, 3:], m[:, :, 1])
    np.testing.assert_allclose(rot.identity_6d(), [1, 0, 0, 0, 1, 0])


def test_6d_gram_schmidt_orthonormalises(rng):
    noisy = rot.matrix_to_rotation_6d(random_rotmats(rng, (20,))) + rng.normal(size=(20, 6)) * .1
    m = rot.rotation_6d_to_matrix(noisy)
    eye = np.broadcast_to(np.eye(3), m.shape)
    np.testing.assert_allclose(np.swapaxes(m, -1, -2) @ m, eye, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-9)
    clean = rot.orthonormalize_6d(noisy)  # the 6D code of that matrix, directly
    np.testing.assert_allclose(clean, rot.matrix_to_rotation_6d(m), atol=1e-12)
    np.testing.assert_allclose(rot.orthonormalize_6d(torch.tensor(noisy)).numpy(), clean)


def test_torch_matches_numpy_and_is_differentiable(rng):
    m = random_rotmats(rng, (4, 3))
    mt = torch.tensor(m)
    for fn in (rot.matrix_to_rotation_6d, rot.matrix_to_axis_angle, rot.matrix_to_quaternion):
        np.testing.assert_allclose(fn(mt).numpy(), fn(m), atol=1e-9)
    aa = torch.tensor(rot.matrix_to_axis_angle(m), requires_grad=True)
    rot.matrix_to_rotation_6d(rot.axis_angle_to_matrix(aa)).sum().backward()
    assert aa.grad is not None and torch.isfinite(aa.grad).all()
    zero = torch.zeros(3, requires_grad=True)
    rot.axis_angle_to_matrix(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()


def test_torch_roundtrip_float32(rng):
    m = torch.tensor(random_rotmats(rng, (100,)), dtype=torch.float32)
    back = rot.quaternion_to_matrix(rot.matrix_to_quaternion(m))
    assert (back - m).abs().max().item() < 1e-5


def test_geodesic_angle(rng):
    a = random_rotmats(rng, (10,))
    delta = rot.axis_angle_to_matrix(np.array([0.0, 0.3, 0.0]))
    np.testing.assert_allclose(rot.geodesic_angle(a, a @ delta), 0.3, atol=1e-7)
