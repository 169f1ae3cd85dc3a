"""Gate settings: the checks, the simulation and servo sections, validated from YAML."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

from ...core.config import require_number, section_from_mapping
from ...core.errors import InvalidInput
from ...resources import share_path
from .. import mujoco_scene as ms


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


# Fidelity to the human plan (``fidelity.py``), thresholds in the config's ``fidelity``
# section. Kept apart from the physical checks: they need the hand YAML's fingertip map, so
# a hand given as a bare URDF or scene description is replayed without them (the report's
# ``metrics["skipped"]`` says so).
FIDELITY_CHECKS: Dict[str, Tuple[str, str, str]] = {
    "fingertip_error_mean": ("m", "max", "fidelity"),
    "wrist_offset_mean": ("m", "max", "fidelity"),
    "contact_tip_distance_mean": ("m", "max", "fidelity"),
}


def check_spec(name: str) -> Tuple[str, str, str]:
    """Return ``(unit, direction, mode)`` of a physical or fidelity check (KeyError if neither)."""
    return CHECKS[name] if name in CHECKS else FIDELITY_CHECKS[name]


SIDE_INDEX = {"left": 0, "right": 1}


CANCEL_CHECK_STEPS = 250  # simulation steps between two calls of a replay's ``cancel``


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
    fidelity: Dict[str, Optional[float]] = field(default_factory=dict)

    def threshold(self, name: str) -> Optional[float]:
        """Threshold of a physical or fidelity check (None: disabled)."""
        return self.checks.get(name, self.fidelity.get(name))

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


POSITIVE_KEYS = ("timestep_s", "sample_rate_hz", "weld_timeconst_s", "kp")


def _section(cls: type, raw: Any, key: str, base: Any = None) -> Any:
    """Build section ``cls`` from ``raw`` numbers; keys ``raw`` leaves out come from ``base``."""
    section_from_mapping(cls, raw, key)
    values = {f.name: getattr(base, f.name) for f in fields(cls)} if base else {}
    for name, value in raw.items():
        values[name] = require_number(value, f"{key}.{name}", positive=name in POSITIVE_KEYS)
    return cls(**values)


def config_from_dict(raw: Mapping[str, Any]) -> VerificationConfig:
    """Validate a parsed config mapping; unknown keys or wrong types raise InvalidInput."""
    if not isinstance(raw, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(raw).__name__}", "config")
    known = ("simulation", "actuators", "hands", "checks", "report_only", "fidelity")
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
                              _report_only(raw.get("report_only") or []),
                              _checks(raw.get("fidelity") or {}, FIDELITY_CHECKS, "fidelity"))


def _report_only(raw: Any) -> Tuple[str, ...]:
    if isinstance(raw, str) or not isinstance(raw, (list, tuple)):
        raise InvalidInput(f"must be a list of check names, got {type(raw).__name__}",
                           "report_only")
    for name in raw:
        if name not in CHECKS and name not in FIDELITY_CHECKS:
            raise InvalidInput(f"unknown check {name!r} (known: "
                               f"{sorted(CHECKS) + sorted(FIDELITY_CHECKS)})", "report_only")
    return tuple(str(n) for n in raw)


def _checks(raw: Any, known: Mapping[str, Any] = CHECKS,
            key: str = "checks") -> Dict[str, Optional[float]]:
    if not isinstance(raw, Mapping):
        raise InvalidInput(f"must be a mapping, got {type(raw).__name__}", key)
    out: Dict[str, Optional[float]] = {name: None for name in known}
    for name, value in raw.items():
        if name not in known:
            raise InvalidInput(f"unknown check (known: {sorted(known)})", f"{key}.{name}")
        out[name] = None if value is None else require_number(value, f"{key}.{name}")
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
