"""`hoigpt bench hands`: a third-party-style hand beside the built-in hand of its family."""

from __future__ import annotations

import numpy as np
import pytest

from hoigpt_ros.cli import main
from hoigpt_ros.core.errors import InvalidInput
from hoigpt_ros.data.procedural import synthesize_corpus
from hoigpt_ros.robot import hands_bench as hb
from hoigpt_ros.robot.hand_fixtures import write_third_party_hand
from hoigpt_ros.robot.hands import load_hand

pytestmark = pytest.mark.unit


@pytest.fixture(scope="module")
def mesh_hand(tmp_path_factory) -> str:
    """The Inspire-like fixture hand (STL collision meshes, mimic joints, 0.5 rad/s)."""
    out = tmp_path_factory.mktemp("hands")
    return str(write_third_party_hand("inspire_like", out, with_base_frame=True))


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("corpus")
    synthesize_corpus(str(path), 3, seed=7, progress=False)
    return str(path)


def test_the_family_is_named_or_found_in_the_hand_name(mesh_hand):
    hand = load_hand(mesh_hand, "right")
    assert hb.family_of(hand, None) == "inspire"
    assert hb.family_of(hand, "leap") == "leap"
    with pytest.raises(InvalidInput) as err:
        hb.family_of(hand, "robotiq")
    assert err.value.field == "family"
    hand.name, hand.yaml_path = "my_hand", "/nowhere/my_hand.yaml"
    with pytest.raises(InvalidInput) as err:
        hb.family_of(hand, None)
    assert "--family" in str(err.value)


def test_grasp_sequences_touch_the_object(corpus):
    seqs = hb.grasp_sequences(corpus, 2, 7)
    assert 1 <= len(seqs) <= 2 and all(np.asarray(s.contact).any() for s in seqs)
    with pytest.raises(InvalidInput):
        hb.grasp_sequences(corpus, 0, 7)


def test_a_mesh_hand_runs_beside_its_built_in_hand(mesh_hand, corpus):
    seqs = [s.slice(0, min(60, s.num_frames)) for s in hb.grasp_sequences(corpus, 1, 7)]
    pairs = hb.run_hands([mesh_hand], seqs)
    hand, ref = pairs[0]["hand"], pairs[0]["builtin"]
    assert (hand.label, hand.family, ref.label) == ("inspire_like", "inspire", "inspire")
    for run in (hand, ref):
        assert len(run.passed) == 1 and run.frames >= 60 and run.fps > 0
        assert 0 < run.error_mm < 50 and run.setup_s > 0
    assert set(hb.targets_met(pairs[0])) == {"error", "pass_rate", "speed"}
    table = hb.format_table(pairs)
    assert "inspire_like" in table and "frames/s" in table and "targets" in table
    assert "inspire_like" in hb.format_refusals(pairs)


def test_cli_bench_hands_prints_the_table(mesh_hand, corpus, capsys):
    code = main(["bench", "hands", "--hand", mesh_hand, "--sequences", "1",
                 "--corpus", corpus])
    out = capsys.readouterr().out
    assert code in (0, 1)
    assert "hands bench: 1 grasping corpus sequences" in out and "inspire_like" in out
    assert main(["bench", "hands", "--hand", mesh_hand, "--family", "robotiq",
                 "--sequences", "1", "--corpus", corpus]) == 2


def test_object_meshes_are_fixtures_or_files_and_refusals_count(mesh_hand, corpus, tmp_path):
    from hoigpt_ros.core.objects.mesh_fixtures import write_object_mesh
    spec = hb.object_spec("bottle", str(tmp_path))
    assert spec["kind"] == "mesh" and spec["object_id"] == "bottle"
    mine = write_object_mesh("mug", tmp_path / "mine")
    assert hb.object_spec(str(mine), str(tmp_path))["path"] == str(mine)
    with pytest.raises(InvalidInput) as err:
        hb.object_spec("teapot", str(tmp_path))
    assert err.value.field == "object_mesh"
    seq = hb.grasp_sequences(corpus, 1, 7)[0].slice(0, 60)
    swapped = hb.with_user_object([seq], spec)
    assert len(swapped) == 1
    if not isinstance(swapped[0], hb.Refused):
        assert swapped[0].meta["object_spec"]["object_id"] == "bottle"
    # a refused sequence counts as a refusal of every hand, for the named check
    pairs = hb.run_hands([mesh_hand], [seq, hb.Refused("object_mismatch", "no contact")])
    for run in (pairs[0]["hand"], pairs[0]["builtin"]):
        assert len(run.passed) == 2 and run.passed[1] is False
        assert run.failures["object_mismatch"] == 1
