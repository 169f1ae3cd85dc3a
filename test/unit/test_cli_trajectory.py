"""The documented pipeline: ``hoigpt retarget`` writes the TRAJ.npz that ``verify`` reads."""

import pytest

from hoigpt_ros.cli import main
from hoigpt_ros.data.procedural import generate_sequence
from hoigpt_ros.robot.trajectory_file import load_plan

pytestmark = pytest.mark.unit
SEQUENCE_INDEX = 1  # a short box sequence (the left hand moves it); its plans pass the gate


@pytest.fixture(scope="module")
def seq_path(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pipeline")
    return generate_sequence(SEQUENCE_INDEX).save(str(folder / "seq.npz"))


SIDES_PLANNED = [("both", ["left", "right"]), ("right", ["right"]), (None, ["left"])]


@pytest.mark.parametrize("side, planned", SIDES_PLANNED)
def test_retarget_then_verify_passes(seq_path, tmp_path, capsys, side, planned):
    traj = str(tmp_path / "traj.npz")
    sides = ["--side", side] if side else []  # default: the hands that touch the object
    assert main(["retarget", seq_path, "--hand", "allegro", *sides, "--out", traj]) == 0
    assert sorted(load_plan(traj)) == planned
    assert main(["verify", traj, "--hand", "allegro"]) == 0
    assert "verification PASSED" in capsys.readouterr().out
