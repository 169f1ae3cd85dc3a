"""Linters as tests (the ament_flake8 / ament_pep257 convention): flake8 at 99 columns, pep257."""

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.lint
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TARGETS = ["hoigpt_ros", "test", "bench", "launch", "scripts", "setup.py"]


def _existing(targets):
    return [t for t in targets if os.path.exists(os.path.join(REPO, t))]


def test_flake8():
    proc = subprocess.run([sys.executable, "-m", "flake8", *_existing(TARGETS)], cwd=REPO,
                          capture_output=True, text=True)
    assert proc.returncode == 0, "flake8 found problems:\n" + proc.stdout + proc.stderr


def test_pep257():
    proc = subprocess.run([sys.executable, "-m", "pydocstyle", *_existing(["hoigpt_ros"])],
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, "pydocstyle found problems:\n" + proc.stdout + proc.stderr
