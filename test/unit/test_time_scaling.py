"""Time scaling: a plan a hand's velocity limits cannot follow is slowed down, not lagged."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.data.procedural import CorpusConfig, generate_sequence
from hoigpt_ros.resources import share_path
from hoigpt_ros.robot import verification as ver
from hoigpt_ros.robot.hands import load_hand
from hoigpt_ros.robot.retarget import (VELOCITY_MARGIN, RetargetResult, TimeScaling,
                                       bound_velocity, reach_fixes, retarget_sequence,
                                       stretch_factors)

pytestmark = pytest.mark.unit
SLOW = 0.5  # rad/s on every joint: a real Inspire's limit


@pytest.fixture(scope="module")
def slow_hand(tmp_path_factory) -> str:
    """Allegro with every joint limited to SLOW rad/s (a hand YAML of the user's)."""
    data = yaml.safe_load(share_path("config", "hands", "allegro.yaml").read_text())
    data["urdf"] = {side: str(share_path("sim", "hands", f"allegro_{side}.urdf"))
                    for side in ("right", "left")}
    data.update(name="slow_allegro", max_velocity=SLOW)
    path = tmp_path_factory.mktemp("slow") / "slow_allegro.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@pytest.fixture(scope="module")
def grasp():
    for index in range(8):
        seq = generate_sequence(index, CorpusConfig(seed=7))
        if seq.contact[:, 1].mean() > 0.2 and not seq.contact[:, 0].any():
            return seq
    pytest.skip("no right-hand-only grasp among the first procedural sequences")


@pytest.fixture(scope="module")
def plans(slow_hand, grasp):
    return {mode: retarget_sequence(grasp, slow_hand, "right", time_scaling=mode)["right"]
            for mode in ("off", "segment", "uniform")}


def test_stretch_factors_cover_the_need_and_change_smoothly():
    dt, limit = 0.1, np.array([1.0, 2.0])
    q = np.zeros((41, 2))
    q[20:, 0] = 0.5  # one interval needs 0.5 / (1.0 * 0.1) = 5x
    q[:, 1] = np.linspace(0.0, 4.0, 41)  # 1 rad/s against 2: never needs stretching
    seg = stretch_factors([(q, limit)], dt, "segment", 5, 20.0)
    assert seg.shape == (40,) and seg[19] >= 5.0 - 1e-9
    assert (seg >= 1.0).all() and seg[0] == 1.0 and seg[-1] == 1.0
    assert np.abs(np.diff(seg)).max() <= 5.0 / 5 + 1e-9  # a ramp, not a step
    assert (stretch_factors([(q, limit)], dt, "uniform", 5, 20.0) == seg.max()).all()
    assert stretch_factors([(q, limit)], dt, "segment", 5, 3.0).max() == 3.0  # capped
    bounded = bound_velocity(q, limit, dt * seg)
    np.testing.assert_allclose(bounded, q)  # on the stretched clock nothing lags


def test_fixes_are_reached_within_the_velocity_bound():
    """One-frame collision fixes are reached in time, even where the motion uses the bound."""
    dt, limit = 0.1, np.array([1.0, 1.0])
    t = np.arange(21)
    motion = np.zeros((21, 2))
    delta = np.zeros_like(motion)
    delta[10] = [0.5, -0.3]  # one frame needs the fingers opened by 0.5 / 0.3 rad
    delta[12, 0] = 0.2  # a smaller fix nearby, inside the first one's ramp
    reached = reach_fixes(motion, delta, limit, dt)
    np.testing.assert_allclose(reached[:, 0], np.maximum(0.5 - 0.1 * np.abs(t - 10), 0.0),
                               atol=1e-12)
    np.testing.assert_allclose(reached[:, 1], -np.maximum(0.3 - 0.1 * np.abs(t - 10), 0.0),
                               atol=1e-12)
    np.testing.assert_allclose(bound_velocity(reached, limit, dt), reached)
    lagged = bound_velocity(motion + delta, limit, dt)  # without the ramp: one step of 0.1
    assert lagged[10, 0] == pytest.approx(0.1) and reached[10, 0] == pytest.approx(0.5)
    np.testing.assert_allclose(reach_fixes(motion[:1], delta[:1], limit, dt), delta[:1])
    # the motion itself rises at 0.9 of the bound: a relative ramp would be cut short
    rising = np.tile(0.09 * t[:, None], (1, 2)).astype(float)
    reached = reach_fixes(rising, delta, limit, dt)
    np.testing.assert_allclose(reached[10], rising[10] + delta[10], atol=1e-12)
    np.testing.assert_allclose(bound_velocity(reached, limit, dt), reached, atol=1e-12)
    assert (reached[:, 0] >= rising[:, 0]).all() and (reached[:, 1] <= rising[:, 1]).all()


def test_a_slow_hand_is_time_scaled_not_lagged(plans, grasp, slow_hand):
    hand = load_hand(slow_hand, "right")
    lagged, scaled = plans["off"], plans["segment"]
    seconds = (grasp.num_frames - 1) / grasp.fps
    assert lagged.source_time is None and lagged.time_scale == 1.0
    assert lagged.time_from_start[-1] == pytest.approx(seconds)
    info = scaled.meta["time_scaling"]
    assert info["mode"] == "segment" and info["factor"] > 1.5 and not info["capped"]
    assert scaled.time_from_start[-1] == pytest.approx(info["duration_s"], abs=1 / grasp.fps)
    assert scaled.time_scale == pytest.approx(info["factor"], rel=0.02)
    assert scaled.source_time[0] == 0.0
    assert scaled.source_time[-1] == pytest.approx(seconds, abs=1 / grasp.fps)
    assert (np.diff(scaled.source_time) >= 0).all()
    assert (np.abs(scaled.velocities) <= VELOCITY_MARGIN * hand.velocity_limit + 1e-6).all()
    # the slowed plan follows the human; the lagged one trails it
    assert scaled.mean_fingertip_error_mm < 0.7 * lagged.mean_fingertip_error_mm
    assert "time-scaled x" in scaled.summary()
    uniform = plans["uniform"]
    assert uniform.meta["time_scaling"]["factor"] == pytest.approx(
        uniform.meta["time_scaling"]["max_factor"], rel=1e-6)
    assert uniform.time_from_start[-1] > scaled.time_from_start[-1]  # stretches everywhere


def test_the_gate_replays_a_time_scaled_plan_on_its_clock_and_says_so(plans, grasp,
                                                                      slow_hand):
    scaled = plans["segment"]
    report = ver.verify_plan({"right": scaled}, grasp, slow_hand)
    timing = report.metrics["time_scaling"]["right"]
    assert timing["factor"] == pytest.approx(scaled.time_scale, rel=1e-6)
    assert timing["source_duration_s"] == pytest.approx(scaled.source_time[-1])
    assert "time-scaled [right]" in report.summary()
    assert report.passed, report.summary()
    # The same plan without its map to the sequence runs past the sequence's end: the
    # object track cannot be replayed against it, and the gate says why.
    unmapped = copy.deepcopy(scaled)
    unmapped.source_time = None
    with pytest.raises(InvalidInput) as err:
        ver.verify_plan({"right": unmapped}, grasp, slow_hand)
    assert "source_time" in str(err.value)


def test_sides_on_different_clocks_are_refused(plans, grasp, slow_hand):
    left = copy.deepcopy(plans["off"])
    left.side = "left"
    with pytest.raises(InvalidInput) as err:
        ver.verify_plan({"right": plans["segment"], "left": left}, grasp, slow_hand)
    assert "source_time" in err.value.field


def test_source_time_round_trips_and_bad_modes_are_named(plans, grasp):
    scaled = plans["segment"]
    back = RetargetResult.from_dict(scaled.to_dict())
    np.testing.assert_allclose(back.source_time, scaled.source_time)
    assert RetargetResult.from_dict(plans["off"].to_dict()).source_time is None
    with pytest.raises(InvalidInput) as err:
        retarget_sequence(grasp, "allegro", "right", time_scaling="sometimes")
    assert err.value.field == "time_scaling"
    with pytest.raises(InvalidInput):
        retarget_sequence(grasp, "allegro", "right", time_scaling=TimeScaling(max_factor=0.5))


def test_a_fast_enough_hand_keeps_the_sequence_clock(grasp):
    result = retarget_sequence(grasp, "allegro", "right")["right"]
    assert result.meta["time_scaling"]["factor"] == 1.0 and result.source_time is None
    assert result.num_frames == grasp.num_frames
