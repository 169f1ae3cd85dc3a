"""Files named in goals only under the configured roots (hoigpt_ros.nodes.file_roots)."""

from __future__ import annotations

import os

import pytest
from integration.ros_process import copy_hand

from hoigpt_ros.core.errors import HOIError
from hoigpt_ros.nodes.file_roots import FileRoots, check_hand_file, looks_like_path
from hoigpt_ros.resources import share_path

pytestmark = pytest.mark.unit


def message(roots, name, field="robot_hand", suffixes=(".yaml",)):
    with pytest.raises(HOIError) as info:
        roots.resolve(name, field, suffixes)
    return info.value.message


@pytest.fixture
def root(tmp_path):
    allowed = tmp_path / "allowed"
    allowed.mkdir()
    (allowed / "hand.yaml").write_text("name: x\n")
    return allowed


def test_inside_resolves_outside_is_refused_alike(root, tmp_path):
    roots = FileRoots.from_dirs([str(root), str(tmp_path / "missing_dir")])
    assert roots.roots == (str(root.resolve()),)
    assert roots.resolve(str(root / "hand.yaml"), "robot_hand") == str(root / "hand.yaml")
    outside = tmp_path / "secret.yaml"
    outside.write_text("k: v\n")
    (root / "sub").mkdir()
    os.symlink(outside, root / "link.yaml")
    names = ["/etc/shadow", "/etc/passwd", "/nonexistent.yaml", str(outside),
             str(root / ".." / "secret.yaml"), str(root / "link.yaml"), str(root / "sub"),
             str(root / "nothere.yaml"), "/dev/zero", "relative.yaml", "", "a\x00b.yaml",
             "package://other/hand.yaml", "package://hoigpt_ros/../../../etc/passwd"]
    texts = {message(roots, name) for name in names}
    assert len(texts) == 1, texts  # one answer: existence and type are not revealed
    assert "/etc" not in texts.pop()


def test_suffix_size_and_text_checks(root):
    roots = FileRoots.from_dirs([str(root)], max_file_bytes=64)
    (root / "big.yaml").write_text("x" * 65)
    message(roots, str(root / "big.yaml"))
    message(roots, str(root / "hand.yaml"), suffixes=(".obj",))
    (root / "bin.yaml").write_bytes(bytes(range(256))[:60])
    path = roots.resolve(str(root / "bin.yaml"), "robot_hand")
    with pytest.raises(HOIError, match="robot_hand: is not a text file"):
        roots.read_text(path, "robot_hand")
    (root / "latin.yaml").write_bytes(b"name: \xe9\n")
    with pytest.raises(HOIError, match="robot_hand: is not UTF-8"):
        roots.read_text(roots.resolve(str(root / "latin.yaml"), "robot_hand"), "robot_hand")


def test_package_urls_resolve_under_the_roots():
    roots = FileRoots.from_dirs([str(share_path("config"))])
    path = roots.resolve("package://hoigpt_ros/hands/allegro.yaml", "robot_hand")
    assert path.endswith(os.path.join("config", "hands", "allegro.yaml"))


def test_a_hand_yaml_and_all_it_names_must_be_under_the_roots(root, tmp_path):
    hand = copy_hand(root)
    roots = FileRoots.from_dirs([str(root)])
    assert check_hand_file(roots, str(hand)) == str(hand)
    from hoigpt_ros.robot.hands import load_hand

    assert load_hand(str(hand)).num_joints == 16  # the copy is a working hand
    escape = root / "escape.yaml"
    escape.write_text("name: e\nurdf: /etc/passwd\n")
    with pytest.raises(HOIError, match="robot_hand.urdf: not an allowed file"):
        check_hand_file(roots, str(escape))
    (tmp_path / "out.stl").write_text("solid x\n")
    (root / "mesh.urdf").write_text('<robot name="r"><link name="a"><visual><geometry>'
                                    f'<mesh filename="{tmp_path / "out.stl"}"/></geometry>'
                                    "</visual></link></robot>")
    (root / "mesh.yaml").write_text("name: m\nurdf: mesh.urdf\n")
    with pytest.raises(HOIError, match="robot_hand.urdf.mesh: not an allowed file"):
        check_hand_file(roots, str(root / "mesh.yaml"))
    for text, problem in (("- 1\n", "mapping"), ("[" * 3000 + "]" * 3000, "nested"),
                          ("a: [\n", "valid YAML")):
        (root / "bad.yaml").write_text(text)
        with pytest.raises(HOIError, match=problem):
            check_hand_file(roots, str(root / "bad.yaml"))


def test_path_like_hand_names():
    assert looks_like_path("/x/y") and looks_like_path("h.yaml") and looks_like_path("~/h")
    assert not looks_like_path("allegro") and not looks_like_path("nohand")
