"""The gate's fidelity checks: a plan whose robot does something else than the plan is refused."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.geometry import signed_distance_world
from hoigpt_ros.data.procedural import CorpusConfig, generate_sequence
from hoigpt_ros.robot import verification as ver
from hoigpt_ros.robot.hands import load_hand
from hoigpt_ros.robot.retarget import retarget_sequence, sequence_object

pytestmark = pytest.mark.unit
HAND = "allegro"
FIDELITY = set(ver.FIDELITY_CHECKS)


@pytest.fixture(scope="module")
def good():
    """A procedural corpus grasp (right hand) retargeted to Allegro, and its sequence."""
    for index in range(8):
        seq = generate_sequence(index, CorpusConfig(seed=7))
        if seq.contact[:, 1].mean() > 0.2 and not seq.contact[:, 0].any():
            return retarget_sequence(seq, HAND, "right"), seq
    pytest.skip("no right-hand-only grasp among the first procedural sequences")


@pytest.fixture(scope="module")
def good_report(good):
    plan, seq = good
    return ver.verify_plan(plan, seq, HAND)


def away_from_object(plan, seq) -> np.ndarray:
    """Horizontal unit vector from the object to the robot base (mean over the plan)."""
    offset = plan["right"].wrist_poses[:, :3].mean(axis=0) - seq.object[:, :3].mean(axis=0)
    offset[2] = 0.0
    return offset / max(np.linalg.norm(offset), 1e-9)


def outward_normal(res, seq, frames) -> np.ndarray:
    """(T, 3) the object's outward normal at the surface point nearest the fingertips."""
    hand = load_hand(HAND, "right")
    base = Rotation.from_quat(res.wrist_poses[:, 3:]).as_matrix()
    tips = np.einsum("tij,tkj->tki", base, hand.fingertip_positions(res.positions))
    centre = (tips + res.wrist_poses[:, None, :3]).mean(axis=1, keepdims=True)
    normal = signed_distance_world(sequence_object(seq), centre, seq.object[frames])[2]
    return np.asarray(normal)[:, 0]


def moved(plan, shift: np.ndarray):
    """The plan with its base moved by ``shift`` (T, 3) m."""
    out = copy.deepcopy(plan)
    out["right"].wrist_poses[:, :3] += shift
    return out


def failed(report) -> set:
    return {c.name for c in report.failures}


def test_a_good_corpus_plan_passes_the_fidelity_checks(good_report):
    report = good_report
    assert report.passed, report.summary()
    checks = {c.name: c for c in report.checks if c.name in FIDELITY}
    assert set(checks) == FIDELITY and all(c.gating and c.passed for c in checks.values())
    side = report.metrics["sides"]["right"]
    # the gate measures the plan itself: its figure is the retargeter's own world error
    assert side["fingertip_convention"] == "world"
    assert side["fingertip_error_mean"] < 0.015
    assert 0.02 < side["wrist_offset_mean"] < 0.08  # Allegro's base sits behind the wrist
    assert side["contact_tip_pairs"] > 0


def test_a_base_moved_24cm_beside_the_object_is_refused_for_fidelity(good):
    plan, seq = good
    beside = moved(plan, 0.24 * away_from_object(plan, seq)[None])
    report, released = ver.gate(beside, seq, HAND)
    assert not report.passed and released is None
    names = failed(report)
    assert {"fingertip_error_mean", "wrist_offset_mean"} <= names, report.summary()
    side = report.metrics["sides"]["right"]
    assert side["fingertip_error_mean"] > 0.2 and side["wrist_offset_mean"] > 0.2
    assert "fingertip_error_mean" in report.reason()


def test_a_hand_standing_off_while_it_should_hold_is_refused(good):
    """The base backs 5 cm away only while the human holds: the grasp closes on air."""
    plan, seq = good
    res = plan["right"]
    frames = np.clip(np.round(res.time_from_start * seq.fps).astype(int), 0,
                     seq.num_frames - 1)
    holding = np.convolve(seq.contact[frames, 1].astype(float), np.ones(9) / 9, "same")
    off = moved(plan, 0.05 * holding[:, None] * outward_normal(res, seq, frames))
    report = ver.verify_plan(off, seq, HAND)
    assert "contact_tip_distance_mean" in failed(report), report.summary()
    assert report.metrics["sides"]["right"]["contact_tip_distance_mean"] > 0.03


def test_a_plan_that_meets_no_fingertip_threshold_is_refused_only_for_fidelity(good):
    """Tightened fidelity thresholds refuse the good plan for fidelity alone."""
    plan, seq = good
    cfg = ver.load_config(None)
    tight = ver.VerificationConfig(cfg.simulation, cfg.actuators, cfg.hands, cfg.checks,
                                   cfg.report_only, dict(cfg.fidelity,
                                                         fingertip_error_mean=0.001))
    report = ver.verify_plan(plan, seq, HAND, tight)
    assert failed(report) == {"fingertip_error_mean"}


def test_fidelity_config_is_validated():
    with pytest.raises(InvalidInput) as err:
        ver.config_from_dict({"fidelity": {"fingertip_eror_mean": 0.02}})
    assert "fidelity.fingertip_eror_mean" in str(err.value.field)
    with pytest.raises(InvalidInput):
        ver.config_from_dict({"fidelity": {"wrist_offset_mean": "far"}})
    cfg = ver.load_config(None)
    assert set(cfg.fidelity) == FIDELITY
    assert all(cfg.fidelity[n] is not None for n in FIDELITY)  # shipped thresholds gate
    assert cfg.fidelity["fingertip_error_mean"] <= 0.02  # the ceiling
    assert not FIDELITY & set(cfg.report_only)


def test_a_bare_urdf_hand_is_replayed_without_fidelity_and_says_so(good):
    plan, seq = good
    urdf = load_hand(HAND, "right").urdf_path
    report = ver.verify_plan(plan, seq, urdf)
    assert not FIDELITY & {c.name for c in report.checks}
    assert any("fidelity" in note for note in report.metrics["skipped"])
