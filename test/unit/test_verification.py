"""MuJoCo verification gate: a passing plan, planted failures, config validation."""

from __future__ import annotations

import json
import math

import numpy as np
import yaml
import pytest

from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.sequence import HOISequence, rest_sequence
from hoigpt_ros.robot import mujoco_scene as ms
from hoigpt_ros.robot import verification as ver

pytestmark = pytest.mark.unit

FPS = 30.0
# A tiny two-finger hand in the wrist frame (x wrist -> tips, z back of hand): a palm box
# 8 x 7 x 2 cm and two fingers whose distal joint mimics the proximal one (0.8x).
URDF_HEAD = """<?xml version="1.0"?>
<robot name="twofinger">
  <link name="palm">
    <inertial><origin xyz="0.04 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.04 0 0"/><geometry><box size="0.08 0.07 0.02"/></geometry>
    </collision>
  </link>
"""
URDF_FINGER = """
  <link name="{f}_prox">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.02"/>
      <inertia ixx="2e-6" iyy="4e-6" izz="4e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.022 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.008" length="0.036"/></geometry></collision>
  </link>
  <link name="{f}_dist">
    <inertial><origin xyz="0.015 0 0"/><mass value="0.01"/>
      <inertia ixx="1e-6" iyy="2e-6" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.017 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.007" length="0.026"/></geometry></collision>
  </link>
  <link name="{f}_tip"/>
  <joint name="{f}_j1" type="revolute"><parent link="palm"/><child link="{f}_prox"/>
    <origin xyz="0.08 {y} 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.6" effort="2" velocity="6"/></joint>
  <joint name="{f}_j2" type="revolute"><parent link="{f}_prox"/><child link="{f}_dist"/>
    <origin xyz="0.04 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="1.6" effort="2" velocity="6"/>
    <mimic joint="{f}_j1" multiplier="0.8" offset="0.0"/></joint>
  <joint name="{f}_tip_joint" type="fixed"><parent link="{f}_dist"/><child link="{f}_tip"/>
    <origin xyz="0.03 0 0"/></joint>
"""
JOINTS = ["index_j1", "middle_j1"]
# A 6 x 6 x 10 cm box standing on the table at the world origin (top face at z = 0.1).
BOX = ms.ObjectGeometry([dict(type="box", size=[0.03, 0.03, 0.05], pos=[0, 0, 0.05],
                              quat=[1, 0, 0, 0], part="base")], mass=0.2, name="test_box")
PALM_HALF_HEIGHT = 0.01
LIBRARY_BOX_SPEC = {"format_version": 1, "kind": "procedural", "object_id": "box",
                    "params": {"size_x": 0.06, "size_y": 0.06, "size_z": 0.1}}


@pytest.fixture(scope="module")
def hand(tmp_path_factory) -> ms.HandDescription:
    path = tmp_path_factory.mktemp("hand") / "twofinger.urdf"
    pairs = (("index", 0.02), ("middle", -0.02))
    fingers = "".join(URDF_FINGER.format(f=f, y=y) for f, y in pairs)
    path.write_text(URDF_HEAD + fingers + "</robot>\n")
    return ms.hand_from_urdf(str(path), "right")


def make_plan(wrist_z, fingers, object_z=None, contact=None, duration=1.5):
    """A right-hand plan over the box; arguments are functions of time (s)."""
    n = int(round(duration * FPS)) + 1
    t = np.arange(n) / FPS
    seq = rest_sequence(n, FPS, object_id="test_box")
    obj = seq.object.copy()
    if object_z is not None:
        obj[:, 2] = object_z(t)
    seq.object = obj
    labels = np.zeros((n, 2), dtype=bool)
    if contact is not None:
        labels[:, 1] = contact(t)
    seq.contact = labels
    wrist = np.zeros((n, 7))
    wrist[:, 0], wrist[:, 2], wrist[:, 6] = -0.06, wrist_z(t), 1.0
    q = np.stack([fingers(t), fingers(t)], axis=1)
    plan = ver.JointPlan(joint_names=list(JOINTS), positions=q, time_from_start=t,
                         wrist_poses=wrist, hand="twofinger")
    return {"right": plan}, seq


def touch_plan():
    """The palm comes down onto the box top and rests on it (1 mm above) - plausible."""
    rest = 0.1 + PALM_HALF_HEIGHT + 0.001
    return make_plan(lambda t: np.interp(t, [0, 0.7, 1.5], [0.16, rest, rest]),
                     lambda t: 0.2 * np.sin(t) ** 2, contact=lambda t: t > 0.75)


def failed_names(report: ver.VerificationReport) -> set:
    return {c.name for c in report.failures}


@pytest.fixture(scope="module")
def touch_report(hand):
    results, seq = touch_plan()
    return ver.verify_plan(results, seq, hand, obj=BOX)


def test_plausible_plan_passes_and_is_released(hand, touch_report):
    report = touch_report
    assert report.passed, report.summary()
    assert report.failures == [] and report.reason() == ""
    side = report.metrics["sides"]["right"]
    assert side["sim_contact_fraction"] > 0.3  # the palm really touches the box
    assert side["object_penetration_max"] < 0.005
    assert report.timestep == pytest.approx(0.002)
    assert report.sim_time_s > 2 * 1.5  # both replays ran the whole plan
    names = {c.name for c in report.checks}
    assert names == set(ver.CHECKS)
    results, seq = touch_plan()
    gated_report, released = ver.gate(results, seq, hand, obj=BOX)
    assert gated_report.passed
    assert type(released) is ver.ReleasedPlan and set(released) == set(results)


def test_report_to_dict_is_json(touch_report):
    data = json.loads(json.dumps(touch_report.to_dict()))
    assert data["passed"] is True and data["failed"] == []
    assert {c["name"] for c in data["checks"]} == set(ver.CHECKS)
    assert all(c["unit"] in ("m", "deg", "rad", "ratio", "s") for c in data["checks"])


def test_fingers_through_object_fail_penetration(hand):
    results, seq = make_plan(lambda t: np.interp(t, [0, 0.7, 1.5], [0.16, 0.08, 0.08]),
                             lambda t: 0 * t, contact=lambda t: t > 0.6)
    report, released = ver.gate(results, seq, hand, obj=BOX)
    assert not report.passed and released is None
    assert "object_penetration_max" in failed_names(report)
    check = next(c for c in report.failures if c.name == "object_penetration_max")
    assert check.side == "right" and check.unit == "m"
    # The palm bottom goes 3 cm into the box top (wrist 0.08, palm half height 0.01).
    assert check.value == pytest.approx(0.1 - (0.08 - PALM_HALF_HEIGHT), abs=0.004)
    assert "object_penetration_max" in report.reason()
    assert "joint_limit_violation" not in failed_names(report)


def shipped_config_gating_everything() -> ver.VerificationConfig:
    with open(ver.default_config_path()) as fh:
        raw = yaml.safe_load(fh)
    return ver.config_from_dict(dict(raw, report_only=[]))


def test_object_released_mid_air_fails_drop_when_gated(hand):
    # The plan lifts the box 20 cm and says it stays held, but the hand only rests its palm
    # on top and opens its fingers mid-air: in the free replay the box stays on the table.
    # (The palm touches the box all along, so only the free replay can tell.)
    lift = [0.0, 0.2]
    results, seq = make_plan(
        lambda t: np.interp(t, [0, 1.5], [0.111 + lift[0], 0.111 + lift[1]]),
        lambda t: np.interp(t, [0, 0.7, 1.0, 1.5], [0.0, 0.0, -0.2, -0.2]),
        object_z=lambda t: np.interp(t, [0, 1.5], lift), contact=lambda t: t >= 0)
    report, released = ver.gate(results, seq, hand, shipped_config_gating_everything(), BOX)
    assert released is None
    assert "object_drop" in failed_names(report)
    drop = next(c for c in report.checks if c.name == "object_drop")
    assert drop.value == pytest.approx(0.2, abs=0.02) and drop.side == "" and drop.gating
    assert "object_penetration_max" not in failed_names(report)
    # The shipped config measures the drop too, but only reports it.
    shipped = ver.verify_plan(results, seq, hand, obj=BOX)
    drop = next(c for c in shipped.checks if c.name == "object_drop")
    assert not drop.gating and not drop.passed and "object_drop" not in failed_names(shipped)
    assert drop.describe().startswith("over")


def test_object_left_hanging_fails_unsupported(hand):
    # The hand lifts the box 10 cm, then rises away from it while the plan keeps the box
    # up there: from t = 0.9 s the object is in the air with no hand touching it.
    top = 0.1 + PALM_HALF_HEIGHT + 0.001
    results, seq = make_plan(
        lambda t: np.interp(t, [0, 0.7, 0.9, 1.1, 2.0],
                            [top, top + 0.1, top + 0.1, top + 0.25, top + 0.25]),
        lambda t: 0 * t, object_z=lambda t: np.interp(t, [0, 0.7, 2.0], [0, 0.1, 0.1]),
        contact=lambda t: t >= 0, duration=2.0)
    report = ver.verify_plan(results, seq, hand, obj=BOX)
    assert "unsupported_object" in failed_names(report)
    check = next(c for c in report.failures if c.name == "unsupported_object")
    assert check.unit == "s" and check.side == ""
    assert check.value == pytest.approx(2.0 - 0.9, abs=0.1)
    assert report.metrics["support"]["needs_support_fraction"] > 0.5


def test_resting_touched_object_needs_no_support(touch_report):
    assert touch_report.metrics["support"]["unsupported_object"] == 0.0


def test_joints_outside_limits_fail_limit_check(hand):
    results, seq = make_plan(lambda t: 0.25 + 0 * t,
                             lambda t: np.interp(t, [0, 1.5], [0.0, 2.0]))
    report = ver.verify_plan(results, seq, hand, obj=BOX)
    assert failed_names(report) == {"joint_limit_violation"}
    check = report.failures[0]
    assert check.value == pytest.approx(2.0 - 1.6, abs=1e-6) and check.unit == "rad"
    assert report.metrics["sides"]["right"]["joint_limit_worst_joint"] in JOINTS


def test_too_fast_plan_fails_velocity_check(hand):
    results, seq = make_plan(lambda t: 0.25 + 0 * t,
                             lambda t: 0.7 + 0.7 * np.sin(2 * np.pi * 3 * t))
    report = ver.verify_plan(results, seq, hand, obj=BOX)
    assert "joint_velocity_ratio" in failed_names(report)
    # peak speed 0.7 * 2 pi * 3 = 13.2 rad/s against the URDF limit of 6 rad/s
    check = next(c for c in report.failures if c.name == "joint_velocity_ratio")
    assert 1.5 < check.value < 2.3


def test_disabled_check_is_not_run(hand):
    results, seq = make_plan(lambda t: 0.25 + 0 * t,
                             lambda t: np.interp(t, [0, 1.5], [0.0, 2.0]))
    cfg = {"checks": {"joint_limit_violation": None, "object_drop": 0.05}}
    report = ver.verify_plan(results, seq, hand, config=cfg, obj=BOX)
    assert report.passed
    assert {c.name for c in report.checks} == {"object_drop"}  # only what is enabled


def test_no_object_skips_free_checks(hand):
    results, seq = touch_plan()
    seq.object_id = ""
    report = ver.verify_plan(results, seq, hand)
    assert not any(c.mode == "free" for c in report.checks)
    assert report.metrics["skipped"]


def test_report_only_replays_can_be_skipped_with_the_same_verdict(hand):
    results, seq = touch_plan()
    full = ver.verify_plan(results, seq, hand, obj=BOX)
    fast = ver.verify_plan(results, seq, hand, obj=BOX, report_only=False)
    assert any(c.mode == "free" for c in full.checks) and "free_wall_time_s" in full.metrics
    assert not any(c.mode == "free" for c in fast.checks)
    assert "free_wall_time_s" not in fast.metrics
    assert any("report-only" in s for s in fast.metrics["skipped"])
    assert fast.passed == full.passed
    assert [c.name for c in fast.checks] == [c.name for c in full.checks if c.mode != "free"]
    # a free check that gates still runs its replay
    gating = {"checks": {"object_drop": 0.05}, "report_only": []}
    assert any(c.mode == "free" for c in ver.verify_plan(
        results, seq, hand, config=gating, obj=BOX, report_only=False).checks)


def test_scene_handles_mimic_and_articulated_object(hand):
    lid = ms.ObjectGeometry(
        [dict(type="box", size=[0.05, 0.05, 0.02], pos=[0, 0, 0.02], part="base"),
         dict(type="box", size=[0.05, 0.05, 0.005], pos=[0, 0, 0.045], part="moving")],
        hinge=dict(axis=[-1, 0, 0], origin=[0, 0.05, 0.04], range=(0.0, 1.5)), mass=0.3)
    scene = ms.build_scene([hand], lid, ms.SceneOptions(object_mode="free"))
    hb = scene.hands["right"]
    assert len(hb.actuator_ids) == 2 and len(hb.mimic) == 2  # followers get no actuator
    assert scene.obj.hinge_qpos >= 0 and scene.obj.free_qpos >= 0
    data = scene.make_data()
    ms.set_hand_pose(scene, data, "right", np.array([0, 0, 0.3]), np.array([1., 0, 0, 0]),
                     np.array([1.0, 0.5]))
    follower, leader, _, gain = hb.mimic[0]
    assert data.qpos[follower] == pytest.approx(gain * data.qpos[leader])
    assert scene.model.body_mass[scene.obj.base_body] > 0


def test_library_object_from_sequence_builds(hand):
    objects = pytest.importorskip("hoigpt_ros.core.objects")
    seq = rest_sequence(5, object_id="box")
    geometry = ms.object_for_sequence(seq)
    assert geometry.name == "box" and geometry.primitives
    model = objects.get_object("box")
    scene = ms.build_scene([hand], geometry, ms.SceneOptions(object_mode="free"))
    total = scene.model.body_subtreemass[scene.obj.base_body]
    assert total == pytest.approx(model.mass, rel=1e-6)


def test_plan_round_trips_through_npz(tmp_path, hand):
    results, seq = touch_plan()
    path = ver.save_plan(str(tmp_path / "traj.npz"), results, seq)
    loaded = ver.load_plan(path)
    assert list(loaded) == ["right"]
    np.testing.assert_allclose(loaded["right"].positions, results["right"].positions)
    assert loaded["right"].joint_names == JOINTS
    assert HOISequence.load(path).num_frames == seq.num_frames
    assert ver.load_plan(seq.save(str(tmp_path / "seq.npz"))) == {}


# --------------------------------------------------------------------------- bad input
def test_nan_in_plan_is_rejected(hand):
    results, seq = touch_plan()
    results["right"].positions[3, 1] = math.nan
    with pytest.raises(InvalidInput) as err:
        ver.verify_plan(results, seq, hand, obj=BOX)
    assert "positions" in err.value.field


def test_unknown_joint_is_rejected(hand):
    results, seq = touch_plan()
    results["right"].joint_names[0] = "thumb_j9"
    with pytest.raises(InvalidInput, match="thumb_j9"):
        ver.verify_plan(results, seq, hand, obj=BOX)


def test_bad_side_is_rejected(hand):
    results, seq = touch_plan()
    with pytest.raises(InvalidInput) as err:
        ver.verify_plan({"middle": results["right"]}, seq, hand, obj=BOX)
    assert err.value.field == "results"


@pytest.mark.parametrize("raw, field", [
    ({"simulation": {"timestep": 0.001}}, "simulation.timestep"),
    ({"simulation": {"timestep_s": "fast"}}, "simulation.timestep_s"),
    ({"simulation": {"timestep_s": 0}}, "simulation.timestep_s"),
    ({"checks": {"object_penetration_max": True}}, "checks.object_penetration_max"),
    ({"checks": {"penetration": 0.01}}, "checks.penetration"),
    ({"checks": {"object_drop": -1.0}}, "checks.object_drop"),
    ({"actuators": {"kp": [1, 2]}}, "actuators.kp"),
    ({"hands": {"allegro": {"stiffness": 3}}}, "hands.allegro.stiffness"),
    ({"gates": {}}, "gates"),
    ({"simulation": [1, 2]}, "simulation"),
    ({"report_only": ["object_wobble"]}, "report_only"),
    ({"report_only": "object_drop"}, "report_only"),
])
def test_config_errors_name_the_key(raw, field):
    with pytest.raises(InvalidInput) as err:
        ver.config_from_dict(raw)
    assert err.value.field == field


def test_shipped_config_loads_with_every_check():
    cfg = ver.load_config()
    assert set(cfg.checks) == set(ver.CHECKS)
    assert all(v is not None for v in cfg.checks.values())
    assert set(cfg.report_only) <= {n for n, (_, _, mode) in ver.CHECKS.items()
                                    if mode == "free"}  # gate on the scripted replay
    assert cfg.simulation.timestep_s > 0
    assert cfg.actuators_for("allegro").kp != cfg.actuators_for("unknown_hand").kp or \
        cfg.hands == {}
    assert ver.load_config() is cfg  # parsed and validated once


def test_config_file_errors(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("checks:\n  object_drop: lots\n")
    with pytest.raises(InvalidInput) as err:
        ver.load_config(str(bad))
    assert err.value.field == "checks.object_drop"
    with pytest.raises(InvalidInput) as err:
        ver.load_config(str(tmp_path / "missing.yaml"))
    assert err.value.field == "config"


# --------------------------------------------------------------------------- CLI, video
def test_cli_exit_codes(tmp_path, hand, capsys):
    from hoigpt_ros.cli import main
    results, seq = make_plan(lambda t: 0.25 + 0 * t,
                             lambda t: np.interp(t, [0, 1.5], [0.0, 2.0]))
    seq.object_id = ""  # no object: only the plan/scripted checks run
    bad = ver.save_plan(str(tmp_path / "bad.npz"), results, seq)
    pytest.importorskip("hoigpt_ros.core.objects")
    good_results, good_seq = touch_plan()
    # the library's box at the fixture's size: the CLI reads the object from the file
    good_seq.object_id = "box"
    good_seq.meta["object_spec"] = LIBRARY_BOX_SPEC
    good = ver.save_plan(str(tmp_path / "good.npz"), good_results, good_seq)
    assert main(["verify", good, "--hand", hand.urdf_path]) == 0
    assert "PASSED" in capsys.readouterr().out
    assert main(["verify", bad, "--hand", hand.urdf_path, "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["failed"] == ["joint_limit_violation"]
    assert main(["verify", str(tmp_path / "missing.npz"), "--hand", hand.urdf_path]) == 2
    assert main(["verify", bad, "--hand", hand.urdf_path, "--side", "left"]) == 2


def test_render_gif(tmp_path, hand):
    imageio = pytest.importorskip("imageio.v2")
    from hoigpt_ros.viz.replay import render_replay
    results, seq = touch_plan()
    out = render_replay(results, seq, hand, str(tmp_path / "replay.gif"), obj=BOX, fps=10,
                        width=64, height=48, progress=False)
    frames = imageio.mimread(out)
    assert len(frames) >= 10 and frames[0].shape[:2] == (48, 64)
    assert np.ptp(np.asarray(frames[-1], dtype=float)) > 10  # an image, not a blank frame
    with pytest.raises(InvalidInput) as err:
        render_replay(results, seq, hand, str(tmp_path / "replay.avi"), obj=BOX)
    assert err.value.field == "render"


# --------------------------------------------------------------------------- per hand, exact depth
@pytest.fixture(scope="module")
def left_hand(hand) -> ms.HandDescription:
    return ms.hand_from_urdf(hand.urdf_path, "left")


def test_per_side_metrics_are_measured_per_hand(hand, left_hand):
    # The right palm goes 3 cm into the box; the left hand hovers 40 cm away from it.
    results, seq = make_plan(lambda t: np.interp(t, [0, 0.7, 1.5], [0.16, 0.08, 0.08]),
                             lambda t: 0 * t, contact=lambda t: t > 0.6)
    left = results["right"]
    far = left.wrist_poses.copy()
    far[:, 0] -= 0.4
    results["left"] = ver.JointPlan(list(JOINTS), left.positions.copy(),
                                    left.time_from_start.copy(), far, side="left")
    cfg = {"checks": {"object_penetration_max": 0.015}}
    report = _verify_two(results, seq, hand, left_hand, cfg)
    sides = report.metrics["sides"]
    assert sides["right"]["object_penetration_max"] > 0.02
    assert sides["left"]["object_penetration_max"] == 0.0
    assert sides["left"]["sim_contact_fraction"] == 0.0
    assert [c.side for c in report.failures] == ["right"]


def _verify_two(results, seq, hand, left_hand, cfg):
    """verify_plan with a per-side hand description (the fixture URDF for both sides)."""
    original = ms.describe_hand

    def describe(h, side="right"):
        return left_hand if side == "left" else original(h, side)
    ms.describe_hand = describe
    try:
        return ver.verify_plan(results, seq, hand, cfg, BOX)
    finally:
        ms.describe_hand = original


def test_exact_object_depth_reads_deep_penetration(hand):
    objects = pytest.importorskip("hoigpt_ros.core.objects")
    model = objects.object_from_spec(LIBRARY_BOX_SPEC)
    results, seq = make_plan(lambda t: np.interp(t, [0, 0.7, 1.5], [0.16, 0.05, 0.05]),
                             lambda t: 0 * t, contact=lambda t: t > 0.6)
    report = ver.verify_plan(results, seq, hand, {"checks": {"object_penetration_max": 0.015}},
                             model)
    side = report.metrics["sides"]["right"]
    # The palm bottom is 6 cm below the box top; its deepest probe sphere (radius 1 cm,
    # centre 5 cm down, 2.5 cm from the nearest side face) is 3.5 cm deep - a lower bound
    # of the palm's depth that grows with it, and never above the true 6 cm.
    assert side["object_penetration_sdf_max"] == pytest.approx(0.035, abs=0.003)
    assert side["object_penetration_max"] >= side["object_penetration_sdf_max"]
    assert "object_penetration_max" in failed_names(report)


def test_scripted_replay_measures_the_planned_pose(hand):
    # The wrist sweeps at 1 m/s: the welded base lags its target by ~1 cm, but the
    # contact distances must be measured at the plan's pose.
    results, seq = make_plan(lambda t: 0.3 + 0 * t, lambda t: 0.5 + 0 * t, duration=0.5)
    results["right"].wrist_poses[:, 1] = results["right"].time_from_start  # 1 m/s
    cfg = ver.load_config()
    scene = ms.build_scene([hand], BOX, cfg.scene_options(hand.name, "scripted"))
    tl = ver.build_timeline(results, seq, scene, 0.1)
    base = scene.hands["right"].base_body
    offsets = []
    ver.replay(scene, tl, 10, lambda data, i: offsets.append(
        np.linalg.norm(data.xpos[base] - tl.hands["right"].wrist_pos[i])))
    assert len(offsets) > 20 and max(offsets) < 1e-9


def _lifted_then_let_go(frames: int = 90) -> HOISequence:
    """The box rises 10 cm in the first second (held), then stays up with no hand labelled."""
    seq = rest_sequence(frames, FPS, "box")
    t = np.arange(frames) / FPS
    seq.object[:, 2] = np.interp(t, [0.0, 1.0, t[-1]], [0.0, 0.1, 0.1])
    seq.contact = np.zeros((frames, 2), dtype=bool)
    seq.contact[t < 1.0, 1] = True
    return seq


def test_screen_measures_the_unheld_stretch_of_a_generated_sequence():
    from hoigpt_ros.robot.verification.screen import screen_sequence, unsupported_seconds
    sim = ver.SimulationConfig()
    seq = _lifted_then_let_go()
    assert unsupported_seconds(seq, sim) == pytest.approx(2.0, abs=1.5 / FPS)
    refused = screen_sequence(seq, sim, 1.0, "allegro")
    assert not refused.passed and refused.sim_time_s == 0.0
    assert refused.reason().startswith("unsupported_object = 2") and "<= 1" in refused.reason()
    assert screen_sequence(seq, sim, 2.5).passed
    seq.contact[:, 0] = True  # the other hand holds it throughout
    assert unsupported_seconds(seq, sim) == 0.0
    # ... which a plan for the right hand alone does not have
    assert unsupported_seconds(seq, sim, ("right",)) == pytest.approx(2.0, abs=1.5 / FPS)
    assert not screen_sequence(seq, sim, 1.0, "allegro", ("right",)).passed
    assert unsupported_seconds(seq, sim, ("left",)) == 0.0
    spun = rest_sequence(60, FPS, "box")  # turning on the table at 1 rad/s, untouched
    angle = np.arange(60) / FPS
    spun.object[:, 3:9] = np.stack([np.cos(angle), np.sin(angle), 0 * angle,
                                    -np.sin(angle), np.cos(angle), 0 * angle], axis=1)
    assert unsupported_seconds(spun, sim) == pytest.approx(59 / FPS, abs=1.5 / FPS)


def test_a_screened_sample_is_refused_without_retargeting():
    from hoigpt_ros.core.errors import VERIFICATION_FAILED
    from hoigpt_ros.runtime.facade import Runtime
    outcome = Runtime(None).plan(_lifted_then_let_go(), "allegro", "right", screen_s=1.0)
    assert outcome.error_code == VERIFICATION_FAILED and not outcome.released
    assert "screened before retargeting" in outcome.error_message
    assert outcome.candidate == {} and outcome.report.checks[0].mode == "screen"
