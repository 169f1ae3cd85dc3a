"""MuJoCo verification gate: replay a retargeted plan with its object and refuse bad plans.

A plan (``dict side -> RetargetResult``) is checked three ways (config/verification.yaml):

* ``plan`` checks read the trajectory itself: joint-limit excursion, velocity ratio.
* ``scripted`` replay: the object follows the plan kinematically and hand contacts are
  detected but exert no force; at each sample the hands are put exactly at the plan's
  base pose and joints, so contact distances measure the plan (not the weld/servo lag):
  hand-object and hand-table penetration (``-min contact.dist``; for library objects also
  the exact object SDF at probe spheres inside the hand's geoms, :func:`probe_depths`),
  self-collision, and agreement of the simulated contact frames with the plan's contact
  labels (``seq.contact``).
  The same replay checks that the object is never left unsupported: whenever the plan's
  object is off the table or moving, some hand must be in simulated contact with it
  (``unsupported_object``, the longest such stretch without contact, in seconds).
* ``free`` replay: the object is dynamic and only the hand moves it, so its drift from
  the plan's object track measures the grasp: position/rotation/articulation error and
  drops (the object falls while the plan says it is held).
* ``fidelity`` checks (``fidelity.py``, the config's ``fidelity`` section) compare the plan
  with the human hand of the sequence: fingertip error against the retargeting targets,
  base offset from the human wrist, fingertip distance to the object while in contact. A
  physically plausible plan whose robot does something else is refused for that.

A time-scaled plan (slowed down for the hand's velocity limits, ``source_time``) is
replayed with the object and the contact labels on its stretched clock.

Checks named in the config's ``report_only`` list are measured and reported with their
thresholds but never refuse a plan (``Check.gating`` False): the free-replay tracking
checks are there because primitive simulated fingers do not hold objects reliably enough
for a good plan to pass them (see config/verification.yaml).

:func:`gate` is the only path by which a trajectory is released: it returns a
:class:`ReleasedPlan`, a type of its own that nothing else can construct, holding a
read-only copy of exactly the plan that passed. Publishers of joint trajectories accept
only that type. A ``cancel`` callable passed to :func:`gate` / :func:`verify_plan` is
called between the replays and every :data:`CANCEL_CHECK_STEPS` simulation steps; it
stops the replay by raising.
"""

from __future__ import annotations

from ..trajectory_file import PLAN_KEYS, JointPlan, load_plan, save_plan  # noqa: F401
from .config import (CANCEL_CHECK_STEPS, CHECKS, FIDELITY_CHECKS, SIDE_INDEX, SimulationConfig,
                     VerificationConfig, check_spec, config_from_dict, default_config_path,
                     load_config)
from .report import Check, VerificationReport
from .timeline import (HandTrack, Timeline, build_timeline, interp_columns, plan_source_time,
                       slerp_xyzw)
from .simulation import ReplayRecord, replay
from .metrics import free_metrics, plan_metrics, probe_depths, scripted_metrics, support_metrics
from .fidelity import fidelity_hand, fidelity_metrics
from .gating import ReleasedPlan, gate, verify_plan

__all__ = [
    "CANCEL_CHECK_STEPS", "CHECKS", "FIDELITY_CHECKS", "check_spec", "plan_source_time",
    "fidelity_hand", "fidelity_metrics", "SIDE_INDEX", "SimulationConfig", "VerificationConfig",
    "config_from_dict", "default_config_path", "load_config", "Check", "VerificationReport",
    "HandTrack", "Timeline", "build_timeline", "interp_columns", "slerp_xyzw", "ReplayRecord",
    "replay", "free_metrics", "plan_metrics", "probe_depths", "scripted_metrics",
    "support_metrics", "ReleasedPlan", "gate", "verify_plan",
]
