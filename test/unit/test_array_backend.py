"""The numpy/torch dispatch layer: numpy-only processes never import torch."""

import subprocess
import sys

import numpy as np
import pytest

from hoigpt_ros.core import rotations as rot
from hoigpt_ros.core.array_backend import is_tensor


def test_simulated_hand_imports_without_torch():
    code = ("import sys\nfrom hoigpt_ros.robot.sim_hand import SimulatedHand\n"
            "SimulatedHand('allegro', 'right', 'mug', 2.0)\n"
            "from hoigpt_ros.core import geometry, hand, mano, rotations\n"
            "rotations.axis_angle_to_matrix([[0.0, 0.1, 0.0]])\n"
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False", "torch was imported by a numpy-only path"


def test_tensors_dispatch_to_torch_and_arrays_to_numpy():
    torch = pytest.importorskip("torch")
    aa = np.array([[0.3, -0.2, 0.1]])
    as_numpy = rot.axis_angle_to_matrix(aa)
    as_torch = rot.axis_angle_to_matrix(torch.tensor(aa))
    assert isinstance(as_numpy, np.ndarray) and is_tensor(as_torch)
    assert not is_tensor(as_numpy)
    np.testing.assert_allclose(as_torch.numpy(), as_numpy, atol=1e-12)
