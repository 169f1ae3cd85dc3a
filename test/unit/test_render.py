"""Tests of headless MuJoCo rendering (hoigpt_ros.viz.render and ``hoigpt render``)."""

import os

import imageio.v2 as imageio
import numpy as np
import pytest

from hoigpt_ros.cli import main
from hoigpt_ros.core import hand as H
from hoigpt_ros.core.errors import HOIError, InvalidInput
from hoigpt_ros.core.sequence import rest_sequence

pytestmark = pytest.mark.unit

render = pytest.importorskip("hoigpt_ros.viz.render")


def _gl_available():
    try:
        _, context = render.create_gl_context(32, 32)
    except HOIError as exc:
        return str(exc)
    context.free()
    return ""


_GL_PROBLEM = _gl_available()
needs_gl = pytest.mark.skipif(bool(_GL_PROBLEM), reason=f"no headless GL: {_GL_PROBLEM}")


def tiny_sequence(frames=3, object_id="mug", points=False):
    """Two hands closing next to an object (or its point cloud)."""
    seq = rest_sequence(frames, object_id="" if points else object_id)
    curl = np.linspace(0.0, 0.7, frames)[:, None] * np.ones(5)
    for side, y in (("right", -0.12), ("left", 0.12)):
        rotmats = H.full_pose(np.eye(3), H.rotmats_from_angles(H.curl_angles(curl), side))
        trans = np.tile([-0.12, y, 0.08], (frames, 1))
        setattr(seq, side, H.pose_to_feature(trans, rotmats).astype(np.float32))
    seq.contact[-1] = True
    if points:
        rng = np.random.default_rng(0)
        direction = rng.normal(size=(300, 3))
        seq.object_points = (0.04 * direction / np.linalg.norm(direction, axis=1,
                                                               keepdims=True)
                             + [0, 0, 0.05]).astype(np.float32)
    return seq


def pixel_variance(image):
    return float(np.asarray(image, dtype=np.float64).var())


@needs_gl
def test_render_images_size_and_content():
    seq = tiny_sequence()
    images = render.render_images(seq, width=96, height=64)
    assert images.shape == (3, 64, 96, 3) and images.dtype == np.uint8
    assert all(pixel_variance(im) > 50 for im in images)  # not blank
    assert np.abs(images[0].astype(int) - images[-1].astype(int)).sum() > 0  # hands moved
    # hands are drawn in their colours: right orange (R > B), left blue (B > R)
    r, b = images[-1][..., 0].astype(int), images[-1][..., 2].astype(int)
    assert (r - b > 80).sum() > 20 and (b - r > 80).sum() > 20


@needs_gl
def test_hands_absent_are_hidden():
    seq = tiny_sequence(2)
    seq.meta["hand_absent"] = [[True, True], [True, True]]
    hidden = render.render_images(seq, [0], 96, 64)[0].astype(int)
    shown = render.render_images(tiny_sequence(2), [0], 96, 64)[0].astype(int)
    assert ((hidden[..., 2] - hidden[..., 0]) > 80).sum() == 0  # no blue hand
    assert ((shown[..., 2] - shown[..., 0]) > 80).sum() > 20


@needs_gl
def test_gif_png_and_side_by_side_files(tmp_path):
    seq = tiny_sequence(3)
    gif = os.path.join(tmp_path, "x.gif")
    result = render.render_to_file(seq, gif, width=80, height=60, progress=False)
    frames = imageio.mimread(gif)
    assert result.frames == len(frames) == 3
    assert frames[0].shape[:2] == (60, 80) and pixel_variance(frames[1]) > 50
    png = os.path.join(tmp_path, "x.png")
    render.render_to_file(seq, png, other=tiny_sequence(3, points=True), width=100,
                          height=50, progress=False)
    image = imageio.imread(png)
    assert image.shape[:2] == (50, 100)
    assert pixel_variance(image[:, :50]) > 50 and pixel_variance(image[:, 50:]) > 50
    strip = os.path.join(tmp_path, "strip.png")
    render.render_to_file(seq, strip, width=40, height=30, strip=3, progress=False)
    assert imageio.imread(strip).shape[:2] == (30, 120)


@needs_gl
def test_cli_render_writes_a_gif(tmp_path, capsys):
    path = tiny_sequence(6, object_id="laptop").save(os.path.join(tmp_path, "s.npz"))
    out = os.path.join(tmp_path, "s.gif")
    code = main(["render", path, "--out", out, "--width", "64", "--height", "48",
                 "--fps", "15", "--no-progress"])
    assert code == 0
    frames = imageio.mimread(out)
    assert len(frames) == 3  # 6 frames at 30 fps resampled to 15 fps
    assert frames[0].shape[:2] == (48, 64)
    printed = capsys.readouterr().out
    assert "backend egl" in printed or "backend osmesa" in printed


def test_output_frame_resampling():
    seq = tiny_sequence(30)
    np.testing.assert_array_equal(render.output_frame_indices(seq), np.arange(30))
    half = render.output_frame_indices(seq, 15.0)
    assert len(half) == 15 and half[0] == 0 and half[1] == 2
    with pytest.raises(InvalidInput, match="fps"):
        render.output_frame_indices(seq, 0.0)


def test_bad_requests_raise_invalid_input(tmp_path):
    seq = tiny_sequence(2)
    with pytest.raises(InvalidInput, match="out"):
        render.render_to_file(seq, os.path.join(tmp_path, "x.avi"))
    with pytest.raises(InvalidInput, match="width"):
        render.render_to_file(seq, os.path.join(tmp_path, "x.gif"), width=5)
    with pytest.raises(InvalidInput, match="strip"):
        render.render_to_file(seq, os.path.join(tmp_path, "x.png"), strip=0)
    with pytest.raises(InvalidInput, match="frames"):
        render.render_images(seq, [5])
    code = main(["render", os.path.join(tmp_path, "missing.npz"), "--out",
                 os.path.join(tmp_path, "y.gif")])
    assert code == 2
