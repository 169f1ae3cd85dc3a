"""TRAJ.npz keeps what the gate reads, the time-scaling's source time included."""

import numpy as np
import pytest

from hoigpt_ros.core.sequence import rest_sequence
from hoigpt_ros.robot.trajectory_file import JointPlan, load_plan, save_plan
from hoigpt_ros.robot.verification import plan_source_time

pytestmark = pytest.mark.unit


def _plan(frames: int, source_time=None) -> JointPlan:
    t = np.linspace(0.0, 2.0 * (frames - 1) / 30.0, frames)  # slowed down 2x
    wrist = np.tile([0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (frames, 1))
    return JointPlan(["j0", "j1"], np.zeros((frames, 2)), t, wrist, np.zeros((frames, 2)),
                     "right", "allegro", source_time)


def test_a_time_scaled_plan_keeps_its_source_time_through_the_file(tmp_path):
    seq = rest_sequence(10, object_id="box")
    source = np.linspace(0.0, 9 / 30.0, 10)
    path = save_plan(str(tmp_path / "traj.npz"), {"right": _plan(10, source)}, seq)
    back = load_plan(path)["right"]
    np.testing.assert_allclose(back.source_time, source)
    np.testing.assert_allclose(plan_source_time(back), source)  # what the gate compares by


def test_a_plan_on_the_sequence_clock_reads_its_own_time(tmp_path):
    seq = rest_sequence(10, object_id="box")
    back = load_plan(save_plan(str(tmp_path / "traj.npz"), {"right": _plan(10)}, seq))["right"]
    assert back.source_time is None
    np.testing.assert_allclose(plan_source_time(back), back.time_from_start)
