"""Retargeting: known robot poses round-trip, limits, velocity bound, I/O, CLI."""

import dataclasses

import numpy as np
import pytest

from hoigpt_ros.cli import main
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.core.hand import KEYPOINT_NAMES
from hoigpt_ros.robot.hands import load_hand
from hoigpt_ros.core.geometry import signed_distance_world
from hoigpt_ros.data.procedural import CorpusConfig, generate_sequence
from hoigpt_ros.robot.retarget import (DEFAULT_METHOD, METHODS, VELOCITY_MARGIN,
                                       RetargetResult, finger_radius, proxy_points,
                                       proxy_signed_distance, resolve_collisions,
                                       retarget_keypoints, retarget_sequence,
                                       separate_points,
                                       sequence_keypoints, sequence_object)
from hoigpt_ros.robot.trajectory_file import load_plan
from hoigpt_ros.robot.retarget_bench import pick_default, synthetic_sequence

pytestmark = pytest.mark.unit


def smooth_robot_motion(hand, frames=90, seed=0):
    """A slow joint trajectory inside the limits (held joints held)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, frames)[:, None]
    phase = rng.uniform(0, 2 * np.pi, hand.num_joints)
    unit = 0.5 + 0.3 * np.sin(2 * np.pi * 0.5 * t + phase)
    q = hand.lower + unit * (hand.upper - hand.lower)
    for joint, value in hand.hold_joints.items():
        q[:, hand.joint_names.index(joint)] = value
    return q


def keypoints_of_robot_pose(hand, q):
    """Human keypoints (T, 21, 3) whose targets are exactly the robot's mapped links."""
    kin = hand.kinematics
    links = list(hand.keypoint_links.values())
    pos = kin.link_positions(q, links)
    kp = np.zeros((q.shape[0], len(KEYPOINT_NAMES), 3))
    kp[:, hand.keypoint_indices] = (pos - hand.target_offsets[hand.keypoint_indices])
    return kp / hand.scaling


@pytest.mark.parametrize("name,side", [("allegro", "right"), ("allegro", "left"),
                                       ("leap", "right"), ("shadow", "right"),
                                       ("inspire", "left")])
def test_known_robot_pose_round_trips_within_2mm(name, side):
    hand = load_hand(name, side)
    q = smooth_robot_motion(hand)
    keypoints = keypoints_of_robot_pose(hand, q)
    result = retarget_keypoints(keypoints, hand, DEFAULT_METHOD, fps=30.0)
    tips_in = hand.fingertip_positions(q)
    tips_out = hand.fingertip_positions(result.positions)
    err = np.linalg.norm(tips_out - tips_in, axis=-1)
    assert err.max() < 2e-3, f"max fingertip error {err.max() * 1e3:.2f} mm"
    assert result.fingertip_error_m.max() < 2e-3


@pytest.mark.parametrize("method", ["dls", "dex_position", "dex_vector", "dex_dexpilot"])
def test_limits_and_velocity_bound_respected(method):
    hand = load_hand("allegro", "right")
    seq = synthetic_sequence(40, seed=3)
    keypoints, poses = sequence_keypoints(seq, "right")
    result = retarget_keypoints(keypoints * 1.6, hand, method, 30.0, poses)  # some unreachable
    assert result.positions.shape == (40, 16) and result.method == method
    assert (result.positions >= hand.lower - 1e-9).all()
    assert (result.positions <= hand.upper + 1e-9).all()
    assert (np.abs(result.velocities) <= hand.velocity_limit + 1e-6).all()
    assert np.isfinite(result.fingertip_error_m).all()


def test_velocity_bound_and_resampling():
    hand = load_hand("leap", "right")
    q = smooth_robot_motion(hand, frames=30)
    q[15:] = hand.upper * 0.9  # a jump no hand can follow in one frame
    keypoints = keypoints_of_robot_pose(hand, q)
    result = retarget_keypoints(keypoints, hand, "dls", fps=30.0, rate_hz=100.0)
    assert result.time_from_start[1] == pytest.approx(0.01)
    assert result.time_from_start[-1] == pytest.approx(29 / 30, abs=0.011)
    # bounded below the limit (VELOCITY_MARGIN), so the gate's ratio check has headroom
    assert (np.abs(result.velocities) <= VELOCITY_MARGIN * hand.velocity_limit + 1e-6).all()
    assert result.max_joint_velocity > 0.5 * hand.velocity_limit.min()


def test_sequence_both_sides_and_wrist_pose():
    seq = synthetic_sequence(30, seed=1)
    results = retarget_sequence(seq, "allegro", side="both", world_fit=False)
    assert set(results) == {"left", "right"}
    for side, result in results.items():
        assert result.side == side and result.num_frames == 30
        np.testing.assert_allclose(result.wrist_poses[:, :3], seq.hand(side)[:, :3],
                                   atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(result.wrist_poses[:, 3:], axis=1), 1.0)
        assert result.mean_fingertip_error_mm < 10.0


def test_custom_hand_retargets(tmp_path):
    from test_robot_hands import write_custom_hand

    hand = load_hand(write_custom_hand(tmp_path), "right")
    q = smooth_robot_motion(hand, frames=20)
    result = retarget_keypoints(keypoints_of_robot_pose(hand, q), hand)
    assert result.joint_names == ["a_j1", "a_j2", "b_j1", "b_j2"]
    assert result.fingertip_error_m.max() < 2e-3


def test_result_dict_round_trip():
    seq = synthetic_sequence(12)
    result = retarget_sequence(seq, "inspire", "right", rate_hz=20.0)["right"]
    back = RetargetResult.from_dict(result.to_dict())
    assert back.joint_names == result.joint_names and back.hand == "inspire"
    np.testing.assert_allclose(back.positions, result.positions)
    np.testing.assert_allclose(back.wrist_poses, result.wrist_poses)
    np.testing.assert_allclose(back.time_from_start, result.time_from_start)


def test_bad_inputs_are_named():
    hand = load_hand("allegro")
    with pytest.raises(InvalidInput, match="keypoints"):
        retarget_keypoints(np.zeros((5, 20, 3)), hand)
    with pytest.raises(InvalidInput, match="keypoints"):
        retarget_keypoints(np.full((5, 21, 3), np.nan), hand)
    with pytest.raises(InvalidInput, match="method"):
        retarget_keypoints(np.zeros((5, 21, 3)), hand, method="magic")
    with pytest.raises(InvalidInput, match="side"):
        retarget_sequence(synthetic_sequence(4), "allegro", side="middle")
    assert set(METHODS) == {"dls", "dex_position", "dex_vector", "dex_dexpilot"}


def test_cli_retarget_and_bench(tmp_path, capsys):
    seq_path = synthetic_sequence(20).save(str(tmp_path / "seq.npz"))
    out = tmp_path / "traj.npz"
    assert main(["retarget", seq_path, "--hand", "leap", "--side", "both",
                 "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "20 frames" in line and "mean fingertip error" in line
    assert sorted(load_plan(str(out))) == ["left", "right"]
    assert main(["retarget", seq_path, "--hand", "nohand", "--out", str(out)]) == 2
    assert main(["retarget", seq_path, "--out", str(tmp_path / "traj.yaml")]) == 2
    assert main(["bench", "retarget", "--frames", "10", "--hands", "allegro",
                 "--methods", "dls,dex_position,dex_vector"]) == 0
    table = capsys.readouterr().out
    assert "dex_vector" in table and "speed/pos" in table
    assert "world    allegro  dls" in table and "keypoint allegro  dls" in table
    assert "allegro  -> " in table and "YAML default_method dls" in table


def test_method_none_uses_the_hands_default():
    hand = load_hand("shadow")
    q = smooth_robot_motion(hand, frames=4)
    assert retarget_keypoints(keypoints_of_robot_pose(hand, q), hand).method == "dex_vector"
    seq = synthetic_sequence(4)
    assert retarget_sequence(seq, "shadow", world_fit=False)["right"].method == "dex_vector"
    assert retarget_sequence(seq, "leap", world_fit=False)["right"].method == "dls"
    assert retarget_sequence(seq, "shadow", method="dls",
                             world_fit=False)["right"].method == "dls"
    with pytest.raises(InvalidInput, match="method"):
        retarget_sequence(seq, "shadow", method="magic")


def test_one_config_builds_the_solver_and_sets_every_stage():
    from hoigpt_ros.robot.retarget import (DexSolver, DLSOptions, DLSSolver, RetargetConfig,
                                           TimeScaling)
    shadow, leap = load_hand("shadow"), load_hand("leap")
    assert isinstance(RetargetConfig().build_solver(leap), DLSSolver)
    dex = RetargetConfig().build_solver(shadow)  # shadow's YAML default_method
    assert isinstance(dex, DexSolver) and dex.method == "dex_vector"
    coarse = RetargetConfig(method="dls", dls=DLSOptions(iterations=1, coarse_iterations=1))
    assert coarse.build_solver(shadow).options.iterations == 1
    cfg = RetargetConfig.from_dict({"method": "dls", "world_fit": False, "rate_hz": 20.0,
                                    "dls": {"iterations": 3},
                                    "time_scaling": {"mode": "uniform"}})
    assert cfg.dls.iterations == 3 and cfg.time_scaling == TimeScaling(mode="uniform")
    seq = synthetic_sequence(12)
    by_config = retarget_sequence(seq, "shadow",
                                  config=dataclasses.replace(cfg, dls=DLSOptions()))["right"]
    by_keywords = retarget_sequence(seq, "shadow", method="dls", world_fit=False,
                                    rate_hz=20.0, time_scaling="uniform")["right"]
    assert by_config.method == "dls" and by_config.meta["frame"] == "wrist"
    assert np.array_equal(by_config.positions, by_keywords.positions)
    for bad, field in (({"methd": "dls"}, "retarget.methd"),
                       ({"dls": {"iterations": 3, "damp": 1}}, "retarget.dls.damp"),
                       ({"method": "magic"}, "method"), ({"world_fit": "yes"},
                                                         "retarget.world_fit"),
                       ({"time_scaling": {"mode": "sometimes"}}, "time_scaling"),
                       ({"rate_hz": -1}, "rate_hz")):
        with pytest.raises(InvalidInput) as err:
            RetargetConfig.from_dict(bad)
        assert err.value.field == field
    with pytest.raises(InvalidInput, match="either config") as err:
        retarget_sequence(seq, "shadow", method="dls", config=cfg)
    assert err.value.field == "config"


def _bench_rows(dls_fps, dls_err):
    rows = [{"path": "keypoint", "hand": "h", "method": m, "fps": f, "error_mm": e}
            for m, f, e in (("dls", dls_fps, dls_err), ("dex_position", 500.0, 4.0),
                            ("dex_vector", 300.0, 3.0), ("dex_dexpilot", 200.0, 1.0))]
    return rows + [dict(r, path="world", error_mm=r["error_mm"] + 5) for r in rows]


def test_pick_default_applies_the_rule():
    assert pick_default(_bench_rows(2000.0, 2.0), "h")[0] == "dls"
    method, why = pick_default(_bench_rows(2000.0, 3.5), "h")
    assert method == "dex_vector" and "3.50 >= 3.00 mm of dex_vector" in why
    assert pick_default(_bench_rows(400.0, 2.0), "h")[0] == "dex_vector"  # slower
    assert pick_default(_bench_rows(2000.0, 2.0), "h", ("keypoint", "world"))[0] == "dls"
    assert pick_default(_bench_rows(2000.0, 2.0), "other")[0] is None


def test_proxy_signed_distance_is_exact_near_the_object(grasp_sequence):
    obj, feats = sequence_object(grasp_sequence), grasp_sequence.object[:5]
    rng = np.random.default_rng(0)
    world = feats[:, None, :3] + rng.uniform(-0.25, 0.25, (5, 400, 3))
    exact = np.asarray(signed_distance_world(obj, world, feats)[0])
    sd, normal = proxy_signed_distance(obj, world, feats, reach=0.03)
    near = exact <= 0.03
    assert near.any() and (~near).any()
    np.testing.assert_allclose(sd[near], exact[near], atol=1e-6)
    assert (sd[~near] <= exact[~near] + 1e-6).all()  # a lower bound elsewhere
    assert np.allclose(np.linalg.norm(normal[near], axis=-1), 1.0, atol=1e-6)


@pytest.fixture(scope="module")
def grasp_sequence():
    """A procedural corpus sequence whose right hand grasps and moves an object."""
    for index in range(6):
        seq = generate_sequence(index, CorpusConfig(seed=7))
        if seq.contact[:, 1].mean() > 0.2:
            return seq
    pytest.skip("no right-hand grasp among the first procedural sequences")


def proxy_penetration(result, seq, hand):
    """Deepest penetration (m) of the robot's collision spheres into the object."""
    centers, radii = proxy_points(hand, result.positions)
    quat = result.wrist_poses[:, 3:]
    from scipy.spatial.transform import Rotation
    rot = Rotation.from_quat(quat).as_matrix()
    world = np.einsum("tij,tpj->tpi", rot, centers) + result.wrist_poses[:, None, :3]
    sd = np.asarray(signed_distance_world(sequence_object(seq), world, seq.object)[0])
    return float((radii - sd).max())


def test_world_fit_moves_the_base_out_of_the_object(grasp_sequence):
    seq = grasp_sequence
    hand = load_hand("allegro", "right")
    fitted = retarget_sequence(seq, hand, "right")["right"]
    naive = retarget_sequence(seq, hand, "right", world_fit=False)["right"]
    assert fitted.meta["frame"] == "world_fit" and fitted.meta["object_aware"]
    # The 1.4x robot hand sits back from the human wrist by centimetres...
    assert fitted.meta["base_offset_mean_m"] > 0.02
    shift = np.linalg.norm(fitted.wrist_poses[:, :3] - naive.wrist_poses[:, :3], axis=1)
    assert shift.mean() > 0.02
    np.testing.assert_allclose(np.abs(np.sum(fitted.wrist_poses[:, 3:] * naive.wrist_poses[:, 3:],
                                             axis=1)), 1.0, atol=1e-6)  # same rotation
    # ... so its fingers no longer reach through the object, and the tips meet the human's.
    assert proxy_penetration(naive, seq, hand) > 0.015
    assert proxy_penetration(fitted, seq, hand) < 0.012
    assert fitted.mean_fingertip_error_mm < 15.0
    assert (np.abs(fitted.velocities) <= VELOCITY_MARGIN * hand.velocity_limit + 1e-6).all()


def test_world_fit_keeps_robot_fingers_apart(grasp_sequence):
    hand = load_hand("allegro", "right")
    result = retarget_sequence(grasp_sequence, hand, "right")["right"]
    tips = hand.fingertip_positions(result.positions)
    gaps = np.linalg.norm(tips[:, :, None] - tips[:, None], axis=-1)
    gaps = gaps[:, ~np.eye(tips.shape[1], dtype=bool)]
    assert finger_radius(hand) == pytest.approx(0.012)
    assert gaps.min() > 1.5 * finger_radius(hand)


def test_separate_points_spreads_close_pairs_only():
    pts = np.array([[[0.0, 0, 0], [0.01, 0, 0], [0.2, 0, 0]]])
    out = separate_points(pts, 0.03)
    assert np.linalg.norm(out[0, 0] - out[0, 1]) == pytest.approx(0.03)
    np.testing.assert_allclose(out[0, 2], pts[0, 2])


def test_resolve_collisions_clears_object_overlap(grasp_sequence):
    """A finger pressed 2 cm into the object is moved out of it, within the limits."""
    hand = load_hand("allegro", "right")
    obj, feats = sequence_object(grasp_sequence), grasp_sequence.object[:4].copy()
    q = np.tile(hand.neutral(), (4, 1))
    tip = hand.kinematics.link_positions(q, [hand.fingertip_links[0]])
    rot, pos, d = np.tile(np.eye(3), (4, 1, 1)), np.zeros((4, 3)), np.zeros((4, 3))

    def deepest(q_now, d_now):
        centers, radii = proxy_points(hand, q_now)
        world = centers + d_now[:, None]
        return float((radii - proxy_signed_distance(obj, world, feats, 0.05)[0]).max())

    # Lower the object onto the index tip (palm faces -z) until it is ~2 cm deep.
    for drop in np.linspace(0.2, 0.0, 81):
        feats[:, :3] = tip[:, 0] - np.array([0.0, 0.0, drop])
        if deepest(q, d) > 0.02:
            break
    before = deepest(q, d)
    q_out, d_out = resolve_collisions(hand, q, d, rot, pos, obj, feats)
    assert 0.02 < before < 0.03 and deepest(q_out, d_out) < 0.005
    assert (q_out >= hand.lower - 1e-9).all() and (q_out <= hand.upper + 1e-9).all()


@pytest.mark.parametrize("name", ["allegro", "inspire"])
def test_self_excess_broad_phase_is_exact_where_pairs_can_touch(name):
    """The link-bound broad phase leaves out only pairs that cannot violate the gap."""
    from hoigpt_ros.robot.retarget.collisions import _proxy_layout_cached, _self_excess
    hand = load_hand(name, "right")
    layout = _proxy_layout_cached(hand.urdf_path, hand.yaml_path, hand.side)
    q = hand.clip(np.random.default_rng(3).uniform(hand.lower, hand.upper,
                                                   (40, hand.num_joints)))
    world, radii = proxy_points(hand, q)
    a, b = layout.pair_a, layout.pair_b
    gap = np.minimum(0.004, layout.pair_rest_gap)
    brute = radii[a] + radii[b] + gap - np.linalg.norm(world[:, a] - world[:, b], axis=-1)
    fast = _self_excess(layout, world, radii, 0.004)
    computed = np.isfinite(fast)
    assert (brute > 0).any() and (brute[~computed] <= 0).all()  # violations exist, none lost
    assert 0 < computed.mean() < 1  # the broad phase both keeps and drops pairs
    np.testing.assert_allclose(fast[computed], brute[computed], atol=1e-12)


@pytest.mark.parametrize("index, side", [(3, "right"), (15, "left")])
def test_collision_resolution_never_leaves_a_frame_worse(tmp_path, monkeypatch, index, side):
    """Each frame leaves the resolution no worse than it came (object, table, self summed).

    The inspire-like fixture hand on corpus grasps. Sequence 3: the filtered motion has a
    finger 18.8 mm deep in the object, and the linearised steps there first push another
    finger into its neighbour (an unguarded resolver could leave it so at the last pass).
    Sequence 15: the recorded wrist jumps 15 cm between frames 13 and 14, so frames taken
    from different passes put the midpoint between them 19.6 mm inside the object unless
    they are checked together.
    """
    from hoigpt_ros.robot import retarget
    from hoigpt_ros.robot.hand_fixtures import write_third_party_hand
    from hoigpt_ros.robot.hands_bench import grasp_sequences
    from hoigpt_ros.robot.retarget import collisions, pipeline

    seen = []

    def recorded(*args):
        seen.append((args, resolve_collisions(*args)))
        return seen[-1][1]

    monkeypatch.setattr(pipeline, "resolve_collisions", recorded)
    yaml_path = write_third_party_hand("inspire_like", tmp_path, with_base_frame=True)
    seq = grasp_sequences(None, index + 1, 7)[index]
    retarget.retarget_sequence(seq, str(yaml_path), side)
    (hand, q, d, rot_w, pos_w, obj, feats, options), (q_out, d_out) = seen[0]

    def merits(q_now, d_now):
        states = collisions._StateExcess(hand, rot_w, pos_w, obj, feats,
                                         options or retarget.WorldFitOptions())
        states.evaluate(q_now, d_now, np.arange(states.size))
        return states.frame_merit(np.arange(len(q_now))), states.kinds[0]

    (before, object_before), (after, object_after) = merits(q, d), merits(q_out, d_out)
    assert (after <= before + 1e-6).all()
    assert object_after.max() < 0.008  # excess over the 2 mm goal, frames and midpoints
    if index == 3:
        assert object_before.max() > 0.015
    assert (q_out >= hand.lower - 1e-9).all() and (q_out <= hand.upper + 1e-9).all()


def test_contact_gaps_left_by_the_resolution_are_closed_unless_that_goes_in(grasp_sequence):
    """Frames labelled in contact with the robot hand 1 cm off the object move onto it
    (smoothed over time); unlabelled frames far from them, and moves that would press a
    sphere in or take one under the table, stay."""
    from hoigpt_ros.robot.retarget import WorldFitOptions, close_contact_gaps
    hand = load_hand("allegro", "right")
    count = 12
    obj, feats = sequence_object(grasp_sequence), np.repeat(grasp_sequence.object[:1], count, 0)
    q = np.tile(hand.neutral(), (count, 1))
    rot = np.tile(np.eye(3), (count, 1, 1))
    pos = np.tile([0.0, 0.0, 0.5], (count, 1))  # above the table
    centers, radii = proxy_points(hand, q)
    tip = hand.kinematics.link_positions(q, [hand.fingertip_links[0]]) + pos[:, None]

    def gap(base_pos, obj_feats=feats):
        world = centers + base_pos[:, None]
        return (proxy_signed_distance(obj, world, obj_feats, 0.05)[0] - radii).min(axis=1)

    # Lower the object onto the index tip (palm faces -z) until it is 1 cm away.
    for drop in np.linspace(0.2, 0.0, 401):
        feats[:, :3] = tip[:, 0] - np.array([0.0, 0.0, drop])
        if gap(pos)[0] < 0.01:
            break
    assert 0.008 < gap(pos)[0] < 0.011
    contact = np.arange(count) < 6
    pull = close_contact_gaps(hand, q, rot, pos, obj, feats, contact)
    closed = gap(pos + pull)
    assert (closed[:4] < 0.004).all() and (closed[:4] > 0.0).all()  # on it, not in it
    assert np.linalg.norm(pull[-1]) < 0.2 * np.linalg.norm(pull[0])  # the human lets go
    strict = WorldFitOptions(tolerated_depth_m=-0.1)  # any sphere anywhere counts as deep
    assert not close_contact_gaps(hand, q, rot, pos, obj, feats, contact, strict).any()
    far = WorldFitOptions(close_band_m=0.005)  # the gap is beyond the band
    assert not close_contact_gaps(hand, q, rot, pos, obj, feats, contact, far).any()
    lowered = feats.copy()
    lowered[:, 2] -= 0.5  # the same gap with the fingers under the table
    assert not close_contact_gaps(hand, q, rot, pos - [0.0, 0.0, 0.5], obj, lowered,
                                  contact).any()
