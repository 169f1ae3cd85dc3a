"""Headless rendering by default: set ``MUJOCO_GL`` before mujoco is first imported.

mujoco picks its GL backend when first imported, and the replay video renders offscreen
(EGL; use ``MUJOCO_GL=osmesa`` where EGL is missing).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
