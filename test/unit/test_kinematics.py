"""Batched URDF kinematics: FK against pinocchio and Jacobians against finite differences."""

import types

import numpy as np
import pinocchio as pin
import pytest

from hoigpt_ros.robot.retarget.jacobians import (jacobian_columns, jacobian_rows, joint_axes,
                                                 link_ancestry, link_jacobians)
from hoigpt_ros.robot.retarget_kinematics import Kinematics, parse_urdf

pytestmark = pytest.mark.unit

# revolute, prismatic, a mimic of the revolute, a fixed tip, axes off the coordinate axes
CHAIN_URDF = """<?xml version="1.0"?>
<robot name="chain">
  <link name="base"/><link name="a"/><link name="b"/><link name="c"/><link name="tip"/>
  <joint name="j_rev" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.01 0.02 0.03" rpy="0.1 -0.2 0.3"/><axis xyz="0.3 0.4 0.866"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j_pri" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.05 0 0" rpy="0 0.4 0"/><axis xyz="0 1 1"/>
    <limit lower="-0.1" upper="0.1" effort="1" velocity="1"/></joint>
  <joint name="j_mim" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0.04 0.01 0" rpy="0.5 0 -0.1"/><axis xyz="1 0 0"/>
    <mimic joint="j_rev" multiplier="0.7" offset="0.1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j_fix" type="fixed"><parent link="c"/><child link="tip"/>
    <origin xyz="0.03 -0.02 0.01" rpy="0 0 0.2"/></joint>
</robot>
"""


@pytest.fixture()
def chain(tmp_path):
    path = tmp_path / "chain.urdf"
    path.write_text(CHAIN_URDF)
    return str(path), Kinematics(parse_urdf(str(path)))


def test_forward_matches_pinocchio_with_prismatic_mimic_and_fixed_joints(chain):
    path, kin = chain
    assert kin.actuated_joint_names == ["j_rev", "j_pri"]
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    q = np.random.default_rng(0).uniform([-2, -0.1], [2, 0.1], (6, 2))
    frames = kin.forward(q)
    for k, q_all in enumerate(kin.all_positions(q)):
        qp = np.zeros(model.nq)
        for name, value in zip(kin.all_joint_names, q_all):
            qp[model.joints[model.getJointId(name)].idx_q] = value
        pin.framesForwardKinematics(model, data, qp)
        for link in ("a", "b", "c", "tip"):
            ref = data.oMf[model.getFrameId(link)]
            np.testing.assert_allclose(frames[link][k, :3, :3], ref.rotation, atol=1e-12)
            np.testing.assert_allclose(frames[link][k, :3, 3], ref.translation, atol=1e-12)


def test_link_jacobians_match_finite_differences(chain):
    _, kin = chain
    hand = types.SimpleNamespace(kinematics=kin)
    links = ["tip", "c", "b", "a"]
    q = np.random.default_rng(1).uniform([-2, -0.1], [2, 0.1], (5, 2))
    pos, jac = link_jacobians(hand, q, links)
    assert pos.shape == (5, 4, 3) and jac.shape == (5, 4, 3, 2)
    np.testing.assert_allclose(pos, kin.link_positions(q, links), atol=1e-12)
    eps = 1e-6
    for j in range(2):
        step = np.zeros(2)
        step[j] = eps
        numeric = (kin.link_positions(q + step, links)
                   - kin.link_positions(q - step, links)) / (2 * eps)
        np.testing.assert_allclose(jac[..., j], numeric, atol=1e-8)


def test_projected_rows_equal_columns_along_the_direction(chain):
    _, kin = chain
    hand = types.SimpleNamespace(kinematics=kin)
    rng = np.random.default_rng(2)
    q = rng.uniform([-2, -0.1], [2, 0.1], (7, 2))
    _, axes, origins = joint_axes(hand, q)
    links = ["tip", "c", "b", "a", "b", "tip", "a"]
    ancestry = link_ancestry(hand, links)
    points = rng.normal(size=(7, 3)) * 0.05
    direction = rng.normal(size=(7, 3))
    cols = jacobian_columns(hand, axes, origins, points, ancestry)
    rows = jacobian_rows(hand, axes, origins, points, ancestry, direction)
    assert rows.shape == (7, 2) and np.abs(rows).max() > 1e-3
    np.testing.assert_allclose(rows, np.einsum("ki,kij->kj", direction, cols), atol=1e-12)
