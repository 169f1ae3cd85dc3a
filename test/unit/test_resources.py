"""Shipped data folders: one lookup of the default model directory."""

import os

import pytest

from hoigpt_ros import resources
from hoigpt_ros.runtime import facade

pytestmark = pytest.mark.unit


def test_default_model_dir_is_the_embedded_one(monkeypatch):
    monkeypatch.delenv(resources.MODEL_DIR_ENV, raising=False)
    found = resources.default_model_dir()
    assert os.path.isdir(os.path.join(found, "tokenizer"))
    assert facade.default_model_dir is resources.default_model_dir  # one lookup


def test_environment_overrides_the_model_dir(monkeypatch, tmp_path):
    monkeypatch.setenv(resources.MODEL_DIR_ENV, str(tmp_path))
    assert resources.default_model_dir() == str(tmp_path) == facade.default_model_dir()
