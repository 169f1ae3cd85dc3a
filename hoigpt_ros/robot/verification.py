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

import copy
import functools
import math
import os
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..core import rotations as rot
from ..resources import share_path
from ..core.errors import InvalidInput
from . import mujoco_scene as ms

import mujoco  # noqa: E402

# name -> (unit, direction, replay mode); direction "max": value <= threshold passes.
CHECKS: Dict[str, Tuple[str, str, str]] = {
    "object_penetration_max": ("m", "max", "scripted"),
    "object_penetration_mean": ("m", "max", "scripted"),
    "penetration_frame_fraction": ("ratio", "max", "scripted"),
    "table_penetration_max": ("m", "max", "scripted"),
    "self_penetration_max": ("m", "max", "scripted"),
    "contact_agreement": ("ratio", "min", "scripted"),
    "unsupported_object": ("s", "max", "scripted"),
    "object_position_error_max": ("m", "max", "free"),
    "object_rotation_error_max": ("deg", "max", "free"),
    "articulation_error_max": ("rad", "max", "free"),
    "object_drop": ("m", "max", "free"),
    "joint_limit_violation": ("rad", "max", "plan"),
    "joint_velocity_ratio": ("ratio", "max", "plan"),
}
SIDE_INDEX = {"left": 0, "right": 1}
CANCEL_CHECK_STEPS = 250  # simulation steps between two calls of a replay's ``cancel``


# --------------------------------------------------------------------------- config
@dataclass
class SimulationConfig:
    """The ``simulation`` section (units in the field names)."""

    timestep_s: float = 0.002
    sample_rate_hz: float = 100.0
    settle_time_s: float = 0.3
    detection_margin_m: float = 0.01
    contact_distance_m: float = 0.004
    penetration_depth_m: float = 0.005
    friction: float = 1.0
    weld_timeconst_s: float = 0.01
    object_mass_kg: float = 0.0
    support_lift_m: float = 0.005
    support_speed_mps: float = 0.03
    support_angular_speed_rps: float = 0.5


@dataclass
class VerificationConfig:
    """Validated gate settings; build with :func:`load_config` or :func:`config_from_dict`."""

    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    actuators: ms.ActuatorSettings = field(default_factory=ms.ActuatorSettings)
    hands: Dict[str, ms.ActuatorSettings] = field(default_factory=dict)
    checks: Dict[str, Optional[float]] = field(default_factory=dict)
    report_only: Tuple[str, ...] = ()

    def actuators_for(self, hand_name: str) -> ms.ActuatorSettings:
        """Servo settings of ``hand_name`` (per-hand override or the common ones)."""
        return self.hands.get(hand_name, self.actuators)

    def scene_options(self, hand_name: str, object_mode: str) -> ms.SceneOptions:
        """Scene options for one replay mode."""
        sim = self.simulation
        return ms.SceneOptions(timestep=sim.timestep_s, object_mode=object_mode,
                               detection_margin=sim.detection_margin_m, friction=sim.friction,
                               weld_timeconst=sim.weld_timeconst_s,
                               actuators=self.actuators_for(hand_name))


def _number(value: Any, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInput(f"must be a number, got {type(value).__name__} {value!r}", key)
    value = float(value)
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InvalidInput(f"must be {'> 0' if positive else '>= 0'} and finite, got {value}",
                           key)
    return value


def _section(cls: type, raw: Any, key: str, base: Any = None) -> Any:
    if not isinstance(raw, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(raw).__name__}", key)
    names = {f.name for f in fields(cls)}
    values = {f.name: getattr(base, f.name) for f in fields(cls)} if base else {}
    for name, value in raw.items():
        if name not in names:
            raise InvalidInput(f"unknown key (known: {sorted(names)})", f"{key}.{name}")
        positive = name in ("timestep_s", "sample_rate_hz", "weld_timeconst_s", "kp")
        values[name] = _number(value, f"{key}.{name}", positive)
    return cls(**values)


def config_from_dict(raw: Mapping[str, Any]) -> VerificationConfig:
    """Validate a parsed config mapping; unknown keys or wrong types raise InvalidInput."""
    if not isinstance(raw, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(raw).__name__}", "config")
    known = ("simulation", "actuators", "hands", "checks", "report_only")
    for key in raw:
        if key not in known:
            raise InvalidInput(f"unknown key (known: {list(known)})", str(key))
    sim = _section(SimulationConfig, raw.get("simulation") or {}, "simulation")
    act = _section(ms.ActuatorSettings, raw.get("actuators") or {}, "actuators")
    hands_raw = raw.get("hands") or {}
    if not isinstance(hands_raw, Mapping):
        raise InvalidInput("must be a mapping of hand name -> actuator keys", "hands")
    hands = {str(n): _section(ms.ActuatorSettings, v or {}, f"hands.{n}", act)
             for n, v in hands_raw.items()}
    return VerificationConfig(sim, act, hands, _checks(raw.get("checks") or {}),
                              _report_only(raw.get("report_only") or []))


def _report_only(raw: Any) -> Tuple[str, ...]:
    if isinstance(raw, str) or not isinstance(raw, (list, tuple)):
        raise InvalidInput(f"must be a list of check names, got {type(raw).__name__}",
                           "report_only")
    for name in raw:
        if name not in CHECKS:
            raise InvalidInput(f"unknown check {name!r} (known: {sorted(CHECKS)})",
                               "report_only")
    return tuple(str(n) for n in raw)


def _checks(raw: Any) -> Dict[str, Optional[float]]:
    if not isinstance(raw, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(raw).__name__}", "checks")
    out: Dict[str, Optional[float]] = {name: None for name in CHECKS}
    for name, value in raw.items():
        if name not in CHECKS:
            raise InvalidInput(f"unknown check (known: {sorted(CHECKS)})", f"checks.{name}")
        out[name] = None if value is None else _number(value, f"checks.{name}")
    return out


def default_config_path() -> Path:
    """Return the shipped ``config/verification.yaml`` (source checkout or installed share)."""
    return share_path("config", "verification.yaml", must_exist=False)


@functools.lru_cache(maxsize=16)
def _load_cached(path: str, mtime: float) -> VerificationConfig:
    import yaml  # only needed when reading a file
    try:
        with open(path) as fh:
            raw = yaml.safe_load(fh) or {}
    except OSError as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "config") from exc
    except yaml.YAMLError as exc:
        raise InvalidInput(f"{path} is not valid YAML: {exc}", "config") from exc
    return config_from_dict(raw)


def load_config(config: Any = None) -> VerificationConfig:
    """Return a validated config from a path, a mapping, a config object, or None (the default).

    Files are parsed and validated once per path and modification time.
    """
    if isinstance(config, VerificationConfig):
        return config
    if isinstance(config, Mapping):
        return config_from_dict(config)
    path = str(config) if config is not None else str(default_config_path())
    if not os.path.exists(path):
        raise InvalidInput(f"no such file: {path}", "config")
    return _load_cached(os.path.abspath(path), os.path.getmtime(path))


# --------------------------------------------------------------------------- report
@dataclass
class Check:
    """One gate check: ``passed`` when ``value`` is on the right side of ``threshold``."""

    name: str
    value: float
    threshold: float
    unit: str
    passed: bool
    side: str = ""  # "left"/"right", or "" for per-sequence checks
    mode: str = ""  # plan | scripted | free
    gating: bool = True  # False: reported only (config ``report_only``), never refuses

    def describe(self) -> str:
        """Return a one-line human-readable summary."""
        op = ">=" if CHECKS.get(self.name, ("", "max"))[1] == "min" else "<="
        where = f"[{self.side}] " if self.side else ""
        verdict = ("ok  " if self.passed else "FAIL") if self.gating else \
            ("info" if self.passed else "over")
        return (f"{verdict} {where}{self.name} = {self.value:.4g} {self.unit} "
                f"(needs {op} {self.threshold:.4g})")


@dataclass
class VerificationReport:
    """Outcome of :func:`verify_plan`; ``passed`` only when every enabled check passed."""

    passed: bool
    checks: List[Check]
    metrics: Dict[str, Any]
    timestep: float
    sim_time_s: float
    wall_time_s: float
    hand: str = ""

    @property
    def failures(self) -> List[Check]:
        """The gating checks that failed (the reasons the plan was refused)."""
        return [c for c in self.checks if c.gating and not c.passed]

    def reason(self) -> str:
        """Why the plan was refused ("" when it passed): every failed check with its numbers."""
        return "; ".join(c.describe()[5:] for c in self.failures)

    def summary(self) -> str:
        """Return a multi-line text report."""
        head = (f"verification {'PASSED' if self.passed else 'FAILED'} ({self.hand}, "
                f"dt {self.timestep * 1e3:.2f} ms, {self.sim_time_s:.2f} s simulated in "
                f"{self.wall_time_s:.2f} s wall)")
        return "\n".join([head] + ["  " + c.describe() for c in self.checks])

    def to_dict(self) -> Dict[str, Any]:
        """Return a JSON-serialisable dictionary."""
        return dict(passed=self.passed, hand=self.hand, timestep=self.timestep,
                    sim_time_s=self.sim_time_s, wall_time_s=self.wall_time_s,
                    checks=[dict(c.__dict__) for c in self.checks],
                    failed=[c.name for c in self.failures], metrics=_jsonable(self.metrics))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


# --------------------------------------------------------------------------- plans on disk
@dataclass
class JointPlan:
    """The fields of a ``retarget.RetargetResult`` that verification reads.

    ``positions``/``velocities`` are (T, J) rad and rad/s, ``time_from_start`` (T,) s,
    ``wrist_poses`` (T, 7) ``[x, y, z, qx, qy, qz, qw]`` in the world frame.
    TRAJ.npz files load into this type; a RetargetResult can be passed anywhere it is.
    """

    joint_names: List[str]
    positions: np.ndarray
    time_from_start: np.ndarray
    wrist_poses: np.ndarray
    velocities: Optional[np.ndarray] = None
    side: str = "right"
    hand: str = ""


PLAN_KEYS = ("positions", "velocities", "time_from_start", "wrist_poses")


def save_plan(path: str, results: Mapping[str, Any], seq: Any) -> str:
    """Write a TRAJ.npz: the sequence's arrays (so ``HOISequence.load`` reads it) + the plan."""
    written = seq.save(path)
    with np.load(written, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for side, res in results.items():
        arrays[f"plan_{side}_joint_names"] = np.array([str(n) for n in res.joint_names])
        arrays[f"plan_{side}_hand"] = np.array(str(getattr(res, "hand", "")))
        for key in PLAN_KEYS:
            value = getattr(res, key, None)
            if value is not None:
                arrays[f"plan_{side}_{key}"] = np.asarray(value, dtype=np.float64)
    np.savez_compressed(written, **arrays)
    return written


def load_plan(path: str) -> Dict[str, JointPlan]:
    """Return the plan stored in a TRAJ.npz by :func:`save_plan` ({} for a plain sequence file)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k.startswith("plan_")}
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"cannot read {path}: {exc}", "path") from exc
    plans = {}
    for side in ms.SIDES:
        if f"plan_{side}_joint_names" not in arrays:
            continue
        missing = [k for k in PLAN_KEYS[:1] + PLAN_KEYS[2:] if f"plan_{side}_{k}" not in arrays]
        if missing:
            raise InvalidInput(f"{path} lacks plan_{side}_{missing[0]}", f"plan_{side}")
        get = arrays.get
        plans[side] = JointPlan(
            joint_names=[str(n) for n in arrays[f"plan_{side}_joint_names"]],
            positions=arrays[f"plan_{side}_positions"],
            time_from_start=arrays[f"plan_{side}_time_from_start"],
            wrist_poses=arrays[f"plan_{side}_wrist_poses"],
            velocities=get(f"plan_{side}_velocities"), side=side,
            hand=str(get(f"plan_{side}_hand", "")))
    return plans


# --------------------------------------------------------------------------- timeline
@dataclass
class HandTrack:
    """One hand's plan on the simulation step grid."""

    side: str
    joint_names: List[str]
    positions: np.ndarray  # (T, J) plan samples
    velocities: np.ndarray  # (T, J)
    plan_time: np.ndarray  # (T,)
    ctrl: np.ndarray  # (N, A) servo targets per step
    joints: np.ndarray  # (N, J) planned joint positions per step
    wrist_pos: np.ndarray  # (N, 3)
    wrist_quat: np.ndarray  # (N, 4) w, x, y, z
    labels: np.ndarray  # (N,) plan contact label per step


@dataclass
class Timeline:
    """Everything the replay needs, per simulation step."""

    timestep: float
    step_time: np.ndarray  # (N,) simulation time at each step
    plan_time: np.ndarray  # (N,) plan clock (held at 0 while settling)
    in_plan: np.ndarray  # (N,) bool
    hands: Dict[str, HandTrack]
    obj_pos: np.ndarray  # (N, 3)
    obj_quat: np.ndarray  # (N, 4) w, x, y, z
    obj_art: np.ndarray  # (N,)
    held: np.ndarray  # (N,) bool: any hand's label says contact


def _plan_arrays(side: str, result: Any) -> Tuple[List[str], np.ndarray, np.ndarray,
                                                  np.ndarray, np.ndarray]:
    names = [str(n) for n in getattr(result, "joint_names", [])]
    q = np.asarray(getattr(result, "positions", None), dtype=np.float64)
    t = np.asarray(getattr(result, "time_from_start", None), dtype=np.float64).reshape(-1)
    wrist = np.asarray(getattr(result, "wrist_poses", None), dtype=np.float64)
    where = f"results[{side!r}]"
    if q.ndim != 2 or q.shape[1] != len(names) or q.shape[0] < 1:
        raise InvalidInput(f"positions must be (T, {len(names)}), got {q.shape}",
                           f"{where}.positions")
    if t.shape != (q.shape[0],) or wrist.shape != (q.shape[0], 7):
        raise InvalidInput(f"need time_from_start ({q.shape[0]},) and wrist_poses "
                           f"({q.shape[0]}, 7), got {t.shape} and {wrist.shape}", where)
    for key, arr in (("positions", q), ("time_from_start", t), ("wrist_poses", wrist)):
        if not np.all(np.isfinite(arr)):
            raise InvalidInput("contains NaN or inf", f"{where}.{key}")
    if np.any(np.diff(t) <= 0):
        raise InvalidInput("must increase strictly", f"{where}.time_from_start")
    if np.any(np.linalg.norm(wrist[:, 3:], axis=1) < 1e-9):
        raise InvalidInput("zero quaternion", f"{where}.wrist_poses")
    vel = getattr(result, "velocities", None)
    vel = np.asarray(vel, dtype=np.float64) if vel is not None else None
    if vel is None or vel.shape != q.shape or not np.all(np.isfinite(vel)):
        vel = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    return names, q, vel, t, wrist


def interp_columns(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of every column of (T, K) ``values`` at ``t_new`` (held at ends)."""
    values = np.asarray(values, dtype=np.float64).reshape(len(t), -1)
    return np.stack([np.interp(t_new, t, values[:, k]) for k in range(values.shape[1])],
                    axis=1)


def slerp_xyzw(t_new: np.ndarray, t: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (T, 4) x,y,z,w quaternions at ``t_new``; returns w,x,y,z."""
    rots = Rotation.from_quat(quat_xyzw)
    if len(t) == 1:
        out = np.repeat(rots.as_quat()[None, 0], len(t_new), axis=0)
    else:
        out = Slerp(t, rots)(np.clip(t_new, t[0], t[-1])).as_quat()
    return out[:, [3, 0, 1, 2]]


def _hand_track(side: str, result: Any, hb: ms.HandBinding, plan_time: np.ndarray,
                seq: Any) -> HandTrack:
    names, q, vel, t, wrist = _plan_arrays(side, result)
    desc = hb.description
    unknown = [n for n in names if n not in desc.joint_names]
    if unknown:
        raise InvalidInput(f"joints {unknown} are not joints of hand {desc.name!r}",
                           f"results[{side!r}].joint_names")
    joints = interp_columns(plan_time, t, q)
    full = np.tile(np.clip(0.0, desc.lower, desc.upper), (len(plan_time), 1))
    full[:, [desc.joint_names.index(n) for n in names]] = joints
    return HandTrack(side=side, joint_names=names, positions=q, velocities=vel, plan_time=t,
                     ctrl=full[:, hb.actuated], joints=full,
                     wrist_pos=interp_columns(plan_time, t, wrist[:, :3]),
                     wrist_quat=slerp_xyzw(plan_time, t, wrist[:, 3:]),
                     labels=_labels(seq, side, plan_time))


def _seq_time(seq: Any) -> np.ndarray:
    t = np.asarray(seq.time, dtype=np.float64)
    return t - t[0]


def _labels(seq: Any, side: str, plan_time: np.ndarray) -> np.ndarray:
    contact = np.asarray(seq.contact, dtype=bool)
    t = _seq_time(seq)
    idx = np.clip(np.searchsorted(t, plan_time, side="right") - 1, 0, len(t) - 1)
    return contact[idx, SIDE_INDEX[side]]


def _object_track(seq: Any, plan_time: np.ndarray) -> Tuple[np.ndarray, ...]:
    t = _seq_time(seq)
    obj = np.asarray(seq.object, dtype=np.float64)
    mats = rot.rotation_6d_to_matrix(obj[:, 3:9])
    quat = slerp_xyzw(plan_time, t, Rotation.from_matrix(mats).as_quat())
    return (interp_columns(plan_time, t, obj[:, :3]), quat,
            np.interp(plan_time, t, obj[:, 9]))


def build_timeline(results: Mapping[str, Any], seq: Any, scene: ms.HandScene,
                   settle_time: float) -> Timeline:
    """Sample the plan and the sequence's object track on the simulation step grid."""
    dt = float(scene.model.opt.timestep)
    duration = max(float(np.asarray(r.time_from_start)[-1]) for r in results.values())
    n = int(math.ceil((settle_time + duration) / dt)) + 1
    step_time = np.arange(n) * dt
    plan_time = np.clip(step_time - settle_time, 0.0, duration)
    hands = {side: _hand_track(side, results[side], scene.hands[side], plan_time, seq)
             for side in results}
    pos, quat, art = _object_track(seq, plan_time)
    held = np.zeros(n, dtype=bool)
    for track in hands.values():
        held |= track.labels
    return Timeline(dt, step_time, plan_time, step_time >= settle_time - 1e-12, hands,
                    pos, quat, art, held)


# --------------------------------------------------------------------------- replay
@dataclass
class ReplayRecord:
    """Samples recorded during one replay."""

    mode: str
    steps: np.ndarray  # (S,) step index of each sample
    in_plan: np.ndarray  # (S,) bool
    object_dist: Dict[str, np.ndarray]  # side -> (S,) min hand-object contact distance
    table_dist: Dict[str, np.ndarray]
    self_dist: Dict[str, np.ndarray]
    joint_error: Dict[str, np.ndarray]  # side -> (S,) max |q_sim - q_plan| (rad)
    obj_pos: np.ndarray  # (S, 3) simulated
    obj_quat: np.ndarray  # (S, 4)
    obj_art: np.ndarray  # (S,)
    obj_low: np.ndarray  # (S,) lowest world z of the object's geoms
    wall_time_s: float = 0.0
    # side -> (S, P, 3) world centres of the hand's probe spheres (scripted replay only)
    probe_world: Dict[str, np.ndarray] = field(default_factory=dict)
    probes: Dict[str, ms.ProbeSpheres] = field(default_factory=dict)


def _min_distances(scene: ms.HandScene, data: Any) -> Dict[str, Tuple[float, float, float]]:
    """Per hand: min contact distance to the object, the table and its own other links."""
    n = data.ncon
    out = {}
    if n == 0:
        return {side: (np.inf, np.inf, np.inf) for side in scene.hands}
    cat = scene.geom_category[data.contact.geom[:n]]
    dist = data.contact.dist[:n]
    for side in scene.hands:
        code = ms.CAT_HAND[side]
        first, second = cat[:, 0] == code, cat[:, 1] == code
        other = np.where(first, cat[:, 1], cat[:, 0])
        involved = first | second
        vals = []
        for mask in (involved & (other == ms.CAT_OBJECT), involved & (other == ms.CAT_TABLE),
                     first & second):
            vals.append(float(dist[mask].min()) if mask.any() else np.inf)
        out[side] = tuple(vals)
    return out


def _initial_state(scene: ms.HandScene, data: Any, tl: Timeline) -> None:
    for side, track in tl.hands.items():
        ms.set_hand_pose(scene, data, side, track.wrist_pos[0], track.wrist_quat[0],
                         track.joints[0])
    ms.set_object_pose(scene, data, tl.obj_pos[0], tl.obj_quat[0], tl.obj_art[0])
    mujoco.mj_forward(scene.model, data)


def _apply_step(scene: ms.HandScene, data: Any, tl: Timeline, i: int) -> None:
    for side, track in tl.hands.items():
        hb = scene.hands[side]
        data.ctrl[hb.actuator_ids] = track.ctrl[i]
        data.mocap_pos[hb.mocap_id] = track.wrist_pos[i]
        data.mocap_quat[hb.mocap_id] = track.wrist_quat[i]
    ob = scene.obj
    if ob is not None and ob.mode == "scripted":
        data.mocap_pos[ob.mocap_id] = tl.obj_pos[i]
        data.mocap_quat[ob.mocap_id] = tl.obj_quat[i]
        if ob.hinge_qpos >= 0:
            data.qpos[ob.hinge_qpos] = tl.obj_art[i]
            data.qvel[ob.hinge_dof] = 0.0


def replay(scene: ms.HandScene, tl: Timeline, sample_every: int,
           on_sample: Optional[Callable[[Any, int], None]] = None,
           cancel: Optional[Callable[[], None]] = None) -> ReplayRecord:
    """Step the scene along the timeline, recording every ``sample_every`` steps.

    In a scripted scene contacts are switched off while stepping (the hand is a ghost that
    follows its servos) and switched on only to measure distances at each sample.
    ``cancel`` (if given) is called every :data:`CANCEL_CHECK_STEPS` steps and stops the
    replay by raising.
    """
    model, data = scene.model, scene.make_data()
    scripted = scene.obj is None or scene.obj.mode == "scripted"
    sample_steps = np.unique(np.r_[np.arange(0, len(tl.step_time), sample_every),
                                   len(tl.step_time) - 1])
    rec = _empty_record(scene, "scripted" if scripted else "free", sample_steps, tl)
    if scripted and scene.obj is not None and scene.obj.geometry.sdf_model is not None:
        rec.probes = {side: ms.probe_spheres(scene, side) for side in scene.hands}
        rec.probe_world = {side: np.zeros((len(sample_steps), len(p.geoms), 3))
                           for side, p in rec.probes.items()}
    _initial_state(scene, data, tl)
    contact_flag = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    flags_on = model.opt.disableflags
    start, k = time.perf_counter(), 0
    for i in range(len(tl.step_time)):
        if cancel is not None and i % CANCEL_CHECK_STEPS == 0:
            cancel()
        _apply_step(scene, data, tl, i)
        if k < len(sample_steps) and sample_steps[k] == i:
            _record_tracking(scene, data, tl, rec, k, i)
            saved = data.qpos.copy() if scripted else None
            if scripted:  # distances only: kinematics + collision, no dynamics
                model.opt.disableflags = flags_on
                _pose_at_plan(scene, data, tl, i)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_collision(model, data)
            _record(scene, data, rec, k)
            if on_sample is not None:
                on_sample(data, i)
            if saved is not None:
                data.qpos[:] = saved
            k += 1
        if scripted:
            model.opt.disableflags = flags_on | contact_flag
        mujoco.mj_step(model, data)
    model.opt.disableflags = flags_on
    rec.wall_time_s = time.perf_counter() - start
    return rec


def _empty_record(scene: ms.HandScene, mode: str, steps: np.ndarray,
                  tl: Timeline) -> ReplayRecord:
    s = len(steps)

    def per_side(fill: float) -> Dict[str, np.ndarray]:
        return {side: np.full(s, fill) for side in scene.hands}

    return ReplayRecord(mode, steps, tl.in_plan[steps], per_side(np.inf), per_side(np.inf),
                        per_side(np.inf), per_side(0.0), np.zeros((s, 3)), np.zeros((s, 4)),
                        np.zeros(s), np.full(s, np.inf))


def _pose_at_plan(scene: ms.HandScene, data: Any, tl: Timeline, step: int) -> None:
    """Put every hand exactly at the plan's base pose and joints (positions only).

    The scripted replay measures the plan, not the servo/weld lag behind it: with the
    object scripted along its track, a base lagging its mocap target by the weld's time
    constant reads as a gap (or a penetration) of speed x lag - 4 mm at 0.4 m/s.
    """
    for side, track in tl.hands.items():
        hb = scene.hands[side]
        data.qpos[hb.root_qpos:hb.root_qpos + 3] = track.wrist_pos[step]
        data.qpos[hb.root_qpos + 3:hb.root_qpos + 7] = track.wrist_quat[step]
        data.qpos[hb.qpos_adr] = track.joints[step]
        for follower, leader, c0, c1 in hb.mimic:
            data.qpos[follower] = c0 + c1 * data.qpos[leader]


def _record_tracking(scene: ms.HandScene, data: Any, tl: Timeline, rec: ReplayRecord,
                     k: int, step: int) -> None:
    """Servo tracking error of the simulated fingers against the plan (rad)."""
    for side, hb in scene.hands.items():
        rec.joint_error[side][k] = float(np.max(np.abs(
            data.qpos[hb.qpos_adr] - tl.hands[side].joints[step]), initial=0.0))


def _record(scene: ms.HandScene, data: Any, rec: ReplayRecord, k: int) -> None:
    for side, (d_obj, d_table, d_self) in _min_distances(scene, data).items():
        rec.object_dist[side][k] = d_obj
        rec.table_dist[side][k] = d_table
        rec.self_dist[side][k] = d_self
        if side in rec.probes:
            rec.probe_world[side][k] = rec.probes[side].world(data)
    pos, quat, art = ms.object_state(scene, data)
    rec.obj_pos[k], rec.obj_quat[k], rec.obj_art[k] = pos, quat, art
    rec.obj_low[k] = ms.object_lowest_z(scene, data)


# --------------------------------------------------------------------------- metrics
def plan_metrics(track: HandTrack, desc: ms.HandDescription) -> Dict[str, float]:
    """Joint-limit excursion (rad) and velocity ratio of one hand's plan."""
    idx = [desc.joint_names.index(n) for n in track.joint_names]
    lo, hi, vmax = desc.lower[idx], desc.upper[idx], desc.velocity[idx]
    q = track.positions
    excursion = np.maximum(lo - q, q - hi).clip(min=0.0)
    ratio = np.abs(track.velocities) / vmax
    worst_limit = int(np.argmax(excursion.max(axis=0))) if q.size else 0
    worst_vel = int(np.argmax(ratio.max(axis=0))) if q.size else 0
    return dict(joint_limit_violation=float(excursion.max(initial=0.0)),
                joint_limit_worst_joint=track.joint_names[worst_limit],
                joint_limit_violation_frames=int(np.any(excursion > 0, axis=1).sum()),
                joint_velocity_ratio=float(ratio.max(initial=0.0)),
                joint_velocity_worst_joint=track.joint_names[worst_vel])


def probe_depths(rec: ReplayRecord, tl: Timeline, sdf_model: Any, side: str) -> np.ndarray:
    """(S,) deepest penetration (m, >= 0) of ``side``'s probe spheres into the exact object.

    The sphere centres are taken into the object frame of the plan's object pose at each
    sample and measured with the object's analytic signed distance (negative inside), so a
    hand driven deep into an object reads its real depth; zeros when there are no probes.
    """
    centres = rec.probe_world.get(side)
    if centres is None or centres.shape[1] == 0:
        return np.zeros(len(rec.steps))
    steps = rec.steps
    mats = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])  # (S, 3, 3)
    local = np.einsum("sji,spj->spi", mats, centres - tl.obj_pos[steps][:, None])
    art = np.broadcast_to(tl.obj_art[steps][:, None], local.shape[:2])
    sd = np.asarray(sdf_model.signed_distance(local, art)[0])
    return (rec.probes[side].radius[None] - sd).max(axis=1).clip(min=0.0)


def scripted_metrics(rec: ReplayRecord, tl: Timeline, side: str, sim: SimulationConfig,
                     sdf_depth: Optional[np.ndarray] = None) -> Dict[str, float]:
    """Penetration, contact agreement and self-collision of one hand (scripted replay).

    Hand-object depth per sample is the larger of MuJoCo's contact depth and ``sdf_depth``
    (:func:`probe_depths`, the exact object's signed distance at the hand's probe spheres).
    """
    m = rec.in_plan
    contact_depth = (-rec.object_dist[side][m]).clip(min=0.0)
    exact = np.zeros_like(contact_depth) if sdf_depth is None else sdf_depth[m]
    depth = np.maximum(contact_depth, exact)
    penetrating = depth[depth > 0]
    sim_contact = rec.object_dist[side][m] < sim.contact_distance_m
    labels = tl.hands[side].labels[rec.steps[m]]
    agreement = float(np.mean(sim_contact == labels)) if m.any() else 1.0
    return dict(
        object_penetration_max=float(depth.max(initial=0.0)),
        object_penetration_contact_max=float(contact_depth.max(initial=0.0)),
        object_penetration_sdf_max=float(exact.max(initial=0.0)),
        object_penetration_mean=float(penetrating.mean()) if penetrating.size else 0.0,
        penetration_frame_fraction=float(np.mean(depth > sim.penetration_depth_m))
        if m.any() else 0.0,
        table_penetration_max=float((-rec.table_dist[side][m]).clip(min=0.0).max(initial=0)),
        self_penetration_max=float((-rec.self_dist[side][m]).clip(min=0.0).max(initial=0)),
        contact_agreement=agreement,
        sim_contact_fraction=float(sim_contact.mean()) if m.any() else 0.0,
        plan_contact_fraction=float(labels.mean()) if m.any() else 0.0,
        joint_tracking_error_max=float(rec.joint_error[side][m].max(initial=0.0)))


def _longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a 1-D bool array."""
    best = run = 0
    for value in mask:
        run = run + 1 if value else 0
        best = max(best, run)
    return best


def support_metrics(rec: ReplayRecord, tl: Timeline, sim: SimulationConfig,
                    table_z: float = 0.0) -> Dict[str, float]:
    """Whether the object is ever off the table or moving with no hand touching it.

    Scripted replay: the object follows the plan, so a sample "needs support" when the
    object's lowest point is more than ``support_lift_m`` above the table or the plan moves
    it faster than ``support_speed_mps`` / ``support_angular_speed_rps`` (or turns its
    hinge that fast); it is "supported" when some hand is within ``contact_distance_m``.
    ``unsupported_object`` is the longest stretch (s) that needs support and has none.
    """
    m = rec.in_plan
    steps = rec.steps[m]
    if steps.size < 2 or not np.isfinite(rec.obj_low).any():
        return dict(unsupported_object=0.0, unsupported_fraction=0.0, needs_support_fraction=0.0)
    dt = np.diff(tl.step_time[steps]).clip(min=1e-9)
    speed = np.r_[0.0, np.linalg.norm(np.diff(tl.obj_pos[steps], axis=0), axis=1) / dt]
    mats = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])
    turn = np.r_[0.0, rot.geodesic_angle(mats[1:], mats[:-1]) / dt]
    hinge = np.r_[0.0, np.abs(np.diff(tl.obj_art[steps])) / dt]
    lifted = rec.obj_low[m] - table_z > sim.support_lift_m
    moving = (speed > sim.support_speed_mps) | (np.maximum(turn, hinge)
                                                > sim.support_angular_speed_rps)
    touched = np.zeros(steps.size, dtype=bool)
    for dist in rec.object_dist.values():
        touched |= dist[m] < sim.contact_distance_m
    needs = lifted | moving
    unsupported = needs & ~touched
    sample_dt = float(np.median(dt))
    return dict(unsupported_object=_longest_run(unsupported) * sample_dt,
                unsupported_fraction=float(unsupported.mean()),
                needs_support_fraction=float(needs.mean()))


def free_metrics(rec: ReplayRecord, tl: Timeline) -> Dict[str, float]:
    """Object tracking error and drop of the free replay, against the plan's object track."""
    m = rec.in_plan
    steps = rec.steps[m]
    pos_err = np.linalg.norm(rec.obj_pos[m] - tl.obj_pos[steps], axis=1)
    sim_rot = rot.quaternion_to_matrix(rec.obj_quat[m][:, [1, 2, 3, 0]])
    plan_rot = rot.quaternion_to_matrix(tl.obj_quat[steps][:, [1, 2, 3, 0]])
    rot_err = np.degrees(rot.geodesic_angle(sim_rot, plan_rot)) if steps.size else np.zeros(0)
    fall = (tl.obj_pos[steps, 2] - rec.obj_pos[m, 2]).clip(min=0.0)
    held = tl.held[steps]
    return dict(object_position_error_max=float(pos_err.max(initial=0.0)),
                object_position_error_mean=float(pos_err.mean()) if pos_err.size else 0.0,
                object_rotation_error_max=float(np.max(rot_err, initial=0.0)),
                articulation_error_max=float(np.abs(rec.obj_art[m] - tl.obj_art[steps])
                                             .max(initial=0.0)),
                object_drop=float(fall[held].max(initial=0.0)),
                held_fraction=float(held.mean()) if held.size else 0.0)


def _make_check(name: str, value: float, cfg: VerificationConfig, side: str = "") -> \
        Optional[Check]:
    threshold = cfg.checks.get(name)
    if threshold is None:
        return None
    unit, direction, mode = CHECKS[name]
    ok = value >= threshold if direction == "min" else value <= threshold
    return Check(name, float(value), float(threshold), unit, bool(ok), side, mode,
                 gating=name not in cfg.report_only)


# --------------------------------------------------------------------------- entry points
def _needs(cfg: VerificationConfig, mode: str) -> bool:
    return any(cfg.checks.get(n) is not None for n, (_, _, m) in CHECKS.items() if m == mode)


def _validate_inputs(results: Mapping[str, Any], seq: Any) -> None:
    if not isinstance(results, Mapping) or not results:
        raise InvalidInput("must be a non-empty dict side -> RetargetResult", "results")
    for side in results:
        if side not in ms.SIDES:
            raise InvalidInput(f"keys must be 'left'/'right', got {side!r}", "results")
    if seq is None:
        raise InvalidInput("a sequence (object track and contact labels) is required", "seq")
    seq.validate()


def _object_geometry(seq: Any, obj: Any, cfg: VerificationConfig) -> \
        Optional[ms.ObjectGeometry]:
    geometry = ms.object_geometry(obj) if obj is not None else ms.object_for_sequence(seq)
    if geometry is not None and cfg.simulation.object_mass_kg > 0:
        geometry = ms.ObjectGeometry(geometry.primitives, geometry.hinge,
                                     cfg.simulation.object_mass_kg, geometry.name,
                                     geometry.sdf_model)
    return geometry


def verify_plan(results: Mapping[str, Any], seq: Any, hand_name: Any,
                config: Any = None, obj: Any = None,
                cancel: Optional[Callable[[], None]] = None) -> VerificationReport:
    """Replay ``results`` (side -> RetargetResult) with ``seq``'s object; check every metric.

    ``hand_name`` is a hand name (``allegro``), a URDF path or a hand description;
    ``obj`` overrides the object of ``seq`` (an ``ObjectModel`` or ``ObjectGeometry``);
    ``cancel`` is called before each replay and during it (:func:`replay`).
    """
    cfg = load_config(config)
    _validate_inputs(results, seq)
    wall = time.perf_counter()
    descs = [ms.describe_hand(hand_name, side) for side in results]
    name = descs[0].name
    geometry = _object_geometry(seq, obj, cfg)
    checks: List[Check] = []
    metrics: Dict[str, Any] = {"sides": {}, "object": {}, "skipped": []}
    sim_time = 0.0
    for mode in ("scripted", "free"):
        if mode == "free" and geometry is None:
            metrics["skipped"].append("free replay: the sequence has no object")
            continue
        if mode == "free" and not _needs(cfg, "free"):
            continue
        if cancel is not None:
            cancel()
        scene = ms.build_scene(descs, geometry, cfg.scene_options(name, mode))
        tl = build_timeline(results, seq, scene, cfg.simulation.settle_time_s)
        every = max(1, int(round(1.0 / (cfg.simulation.sample_rate_hz * tl.timestep))))
        rec = replay(scene, tl, every, cancel=cancel)
        sim_time += float(tl.step_time[-1])
        metrics[f"{mode}_wall_time_s"] = rec.wall_time_s
        if mode == "scripted":
            sdf = geometry.sdf_model if geometry is not None else None
            for side, track in tl.hands.items():
                exact = probe_depths(rec, tl, sdf, side) if side in rec.probes else None
                values = dict(plan_metrics(track, scene.hands[side].description),
                              **scripted_metrics(rec, tl, side, cfg.simulation, exact))
                metrics["sides"][side] = values
                checks += _side_checks(values, cfg, side)
            support = support_metrics(rec, tl, cfg.simulation)
            metrics["support"] = support
            checks += [c for c in [_make_check("unsupported_object",
                                               support["unsupported_object"], cfg)] if c]
        else:
            values = free_metrics(rec, tl)
            metrics["object"] = values
            checks += [c for c in (_make_check(n, values[n], cfg)
                                   for n, (_, _, m) in CHECKS.items() if m == "free") if c]
    return VerificationReport(passed=all(c.passed for c in checks if c.gating), checks=checks,
                              metrics=metrics, timestep=cfg.simulation.timestep_s,
                              sim_time_s=sim_time, wall_time_s=time.perf_counter() - wall,
                              hand=name)


def _side_checks(values: Dict[str, float], cfg: VerificationConfig, side: str) -> List[Check]:
    out = []
    for n, (_, _, mode) in CHECKS.items():
        if mode in ("plan", "scripted") and n in values:
            check = _make_check(n, values[n], cfg, side)
            if check is not None:
                out.append(check)
    return out


_RELEASE_KEY = object()  # held by gate() alone: the only maker of a ReleasedPlan


def _read_only_copy(results: Mapping[str, Any]) -> Dict[str, Any]:
    """Deep copy of a plan whose arrays cannot be written (what passed is what is released)."""
    out = {}
    for side, result in results.items():
        frozen = copy.deepcopy(result)
        for value in vars(frozen).values() if hasattr(frozen, "__dict__") else ():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        out[side] = frozen
    return out


class ReleasedPlan(Mapping):
    """A plan that passed the gate: ``side -> RetargetResult``, read-only, with its report.

    Only :func:`gate` can make one (the constructor needs a key private to this module),
    so code that publishes trajectories can demand this type and nothing else; a refused
    or unverified plan (a plain dict, a ``RetargetResult``) is a ``TypeError`` there.
    """

    __slots__ = ("_results", "_report")

    def __init__(self, key: object, results: Mapping[str, Any],
                 report: VerificationReport) -> None:
        if key is not _RELEASE_KEY:
            raise TypeError("a ReleasedPlan is made only by verification.gate")
        if not isinstance(report, VerificationReport) or not report.passed:
            raise TypeError("only a plan whose verification passed can be released")
        object.__setattr__(self, "_results", dict(results))
        object.__setattr__(self, "_report", report)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("a ReleasedPlan is read-only")

    def __getitem__(self, side: str) -> Any:
        return self._results[side]

    def __iter__(self) -> Iterator[str]:
        return iter(self._results)

    def __len__(self) -> int:
        return len(self._results)

    @property
    def report(self) -> VerificationReport:
        """The passing report of the replay that released this plan."""
        return self._report

    def __repr__(self) -> str:
        return f"ReleasedPlan({sorted(self._results)}, hand={self._report.hand!r})"


def gate(results: Mapping[str, Any], seq: Any, hand_name: Any, config: Any = None,
         obj: Any = None, cancel: Optional[Callable[[], None]] = None
         ) -> Tuple[VerificationReport, Optional[ReleasedPlan]]:
    """Verify and release: ``(report, ReleasedPlan)`` when the plan passed, ``(report, None)``.

    This is the only path by which a trajectory is released to a robot. The plan is copied
    (read-only) before the replay, and the copy that was replayed is the one released.
    """
    frozen = _read_only_copy(results) if isinstance(results, Mapping) else results
    report = verify_plan(frozen, seq, hand_name, config, obj, cancel)
    return report, (ReleasedPlan(_RELEASE_KEY, frozen, report) if report.passed else None)
