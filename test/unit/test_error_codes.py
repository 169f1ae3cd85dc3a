"""core.errors against the hoigpt_msgs interfaces: one set of error codes, names and values."""

import glob
import importlib
import os
import re

import pytest

from hoigpt_ros.core import errors

pytestmark = pytest.mark.unit

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MSGS = os.path.join(REPO, "hoigpt_msgs")
# "int32 SUCCESS=0", "uint8 MODE_PREDICT = 0  # comment"
CONSTANT = re.compile(r"^(\w+)\s+([A-Z][A-Z0-9_]*)\s*=\s*(-?\d+)$")
FIELD = re.compile(r"^(\S+)\s+([a-z]\w*)$")


def _sections(path):
    """Return the file's sections (split at ``---``) as lists of (type, name, value)."""
    sections = [[]]
    with open(path, encoding="utf-8") as fh:
        for raw in fh:
            line = raw.split("#", 1)[0].strip()
            if line == "---":
                sections.append([])
            elif CONSTANT.match(line):
                kind, name, value = CONSTANT.match(line).groups()
                sections[-1].append((kind, name, int(value)))
            elif FIELD.match(line):
                sections[-1].append((*FIELD.match(line).groups(), None))
    return sections


def _interfaces():
    paths = sorted(glob.glob(os.path.join(MSGS, "action", "*.action"))
                   + glob.glob(os.path.join(MSGS, "srv", "*.srv")))
    assert len(paths) >= 6, "hoigpt_msgs interfaces not found"
    return paths


def _declared_codes(path):
    """The result (action) or response (srv) section's constants: ``{name: (type, value)}``."""
    answer = _sections(path)[1]
    return {name: (kind, value) for kind, name, value in answer if value is not None}


def test_every_interface_constant_is_the_core_code_of_that_name():
    for path in _interfaces():
        declared = _declared_codes(path)
        if not declared:
            continue
        fields = {name: kind for kind, name, value in _sections(path)[1] if value is None}
        assert "error_code" in fields, f"{path} declares codes but has no error_code field"
        assert "SUCCESS" in declared, path
        for name, (kind, value) in declared.items():
            assert kind == fields["error_code"], f"{path}: {name} is {kind}"
            assert errors.RESULT_CODES.get(name) == value, (
                f"{os.path.basename(path)} has {name}={value}, core.errors "
                f"{errors.RESULT_CODES.get(name)!r}")


def test_every_result_code_is_declared_by_an_interface_and_no_rejection_code_is():
    declared = set()
    for path in _interfaces():
        declared |= set(_declared_codes(path))
    assert declared == set(errors.RESULT_CODES)
    assert not declared & set(errors.REJECTION_CODES)
    # constants elsewhere (goal modes, message enums) never reuse an error code's name
    others = glob.glob(os.path.join(MSGS, "msg", "*.msg")) + _interfaces()
    for path in others:
        sections = _sections(path)
        if not path.endswith(".msg"):
            sections = sections[:1] + sections[2:]
        for section in sections:
            for _, name, value in section:
                if value is not None:
                    assert name not in errors.ERROR_NAMES.values(), f"{path}: {name}"


def test_error_names_are_the_module_constants_one_to_one():
    codes = {**errors.RESULT_CODES, **errors.REJECTION_CODES}
    assert len(set(codes.values())) == len(codes)
    assert errors.ERROR_NAMES == {code: name for name, code in codes.items()}
    for name, code in codes.items():
        assert getattr(errors, name) == code
    assert not hasattr(errors, "TIMEOUT")  # a client-side status, not a code


def test_the_generated_interfaces_carry_the_same_codes():
    pytest.importorskip("hoigpt_msgs", reason="hoigpt_msgs not built: run `make setup`")
    for path in _interfaces():
        declared = _declared_codes(path)
        kind = "action" if path.endswith(".action") else "srv"
        name = os.path.splitext(os.path.basename(path))[0]
        module = getattr(importlib.import_module(f"hoigpt_msgs.{kind}"), name)
        answer = module.Result if kind == "action" else module.Response
        for code, (_, value) in declared.items():
            assert getattr(answer, code) == value == errors.RESULT_CODES[code]
