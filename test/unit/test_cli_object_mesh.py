"""``--object-mesh`` / ``--object-scale`` on retarget, verify, demo, render and generate."""

import imageio.v2 as imageio
import numpy as np
import pytest
import trimesh

from hoigpt_ros.cli import main
from hoigpt_ros.core.objects.mesh_fixtures import write_object_mesh
from hoigpt_ros.core.sequence import HOISequence
from hoigpt_ros.data import procedural
from hoigpt_ros.robot.trajectory_file import load_plan
from test_object_mesh import shared_cache  # noqa: F401 - the session's decomposition cache

pytestmark = pytest.mark.unit
COMMANDS = ("retarget", "verify", "demo", "render", "generate")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli_mesh")
    seq = procedural.generate_sequence(5)  # the right hand rotates a procedural can
    return dict(seq=seq.save(str(out / "can.npz")), mug=str(write_object_mesh("mug", out)),
                dir=out)


def _argv(command, files, *extra):
    out = str(files["dir"] / "out")
    head = {"retarget": ["retarget", files["seq"], "--out", out + ".npz"],
            "verify": ["verify", files["seq"]],
            "demo": ["demo", "--seq", files["seq"], "--out", out, "--no-render"],
            "render": ["render", files["seq"], "--out", out + ".png"],
            "generate": ["generate", "lift it", "--out", out + ".npz"]}[command]
    return head + list(extra)


@pytest.mark.parametrize("command", COMMANDS)
def test_bad_meshes_and_scales_name_the_flag(command, files, capsys):
    garbage = files["dir"] / "garbage.ply"
    garbage.write_bytes(b"ply\nformat nonsense\n")
    flat = files["dir"] / "flat.obj"
    flat.write_text("v 0 0 0\nv 0.1 0 0\nv 0.2 0 0\nf 1 2 3\n")
    cases = [(["--object-mesh", str(files["dir"] / "missing.obj")], "--object-mesh",
              "no such file"),
             (["--object-mesh", str(garbage)], "--object-mesh", ""),
             (["--object-mesh", str(flat)], "--object-mesh", "degenerate"),
             (["--object-mesh", files["mug"], "--object-scale", "0"], "--object-scale",
              "positive"),
             (["--object-mesh", files["mug"], "--object-scale", "-2"], "--object-scale",
              "positive"),
             (["--object-mesh", files["mug"], "--object-scale", "1000"], "--object-scale",
              "outside"),
             (["--object-scale", "2"], "--object-scale", "--object-mesh")]
    for extra, flag, words in cases:
        assert main(_argv(command, files, *extra)) == 2, extra
        err = capsys.readouterr().err
        assert f"{flag}: " in err and words in err, (extra, err)


def test_generate_takes_a_library_object_or_a_mesh_not_both(files, capsys):
    argv = _argv("generate", files, "--object", "mug", "--object-mesh", files["mug"])
    assert main(argv) == 2
    assert "give --object or --object-mesh, not both" in capsys.readouterr().err


def test_retarget_then_verify_on_the_mug_mesh(files, capsys):
    traj = str(files["dir"] / "traj.npz")
    argv = ["retarget", files["seq"], "--hand", "allegro", "--object-mesh", files["mug"],
            "--out", traj]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "grasp refit onto mug" in printed and "wrist moved" in printed
    saved = HOISequence.load(traj)
    assert saved.meta["object_spec"]["kind"] == "mesh" and saved.object_id == "mug"
    assert "right" in load_plan(traj)
    code = main(["verify", traj, "--hand", "allegro"])  # the mesh travels with the plan
    report = capsys.readouterr().out
    assert code in (0, 1) and "verification" in report
    assert "object_penetration_max" in report


def test_verify_refuses_a_grasp_that_fits_nothing_with_exit_1(files, capsys):
    coaster = files["dir"] / "coaster.stl"
    trimesh.creation.box(extents=[0.06, 0.06, 0.008]).export(coaster)
    assert main(["verify", files["seq"], "--object-mesh", str(coaster)]) == 1
    assert "REFUSED: object: object mismatch: the right hand's grasp" in \
        capsys.readouterr().out


def test_render_draws_the_mesh(files, capsys):
    pytest.importorskip("mujoco")
    out = str(files["dir"] / "frame.png")
    plain = str(files["dir"] / "plain.png")
    args = ["--width", "96", "--height", "72", "--no-progress"]
    try:
        assert main(["render", files["seq"], "--out", plain, *args]) == 0
    except Exception as exc:  # noqa: BLE001 - no headless GL on this machine
        pytest.skip(f"no headless GL: {exc}")
    assert main(["render", files["seq"], "--out", out, "--object-mesh", files["mug"],
                 *args]) == 0
    assert "grasp refit onto mug" in capsys.readouterr().out
    assert not np.array_equal(imageio.imread(out), imageio.imread(plain))
