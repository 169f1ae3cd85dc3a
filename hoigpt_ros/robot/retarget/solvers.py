"""Keypoint solvers as types, and the one config that builds the retargeting pipeline.

A :class:`RetargetConfig` names the solver (``method``, default the hand's
``default_method``) with its options, whether the object-aware world fit runs and with
which options, how a plan too fast for the hand is slowed down, and the output rate;
:meth:`RetargetConfig.build_solver` turns it into a :class:`KeypointSolver` for one hand
(dex-retargeting's one-config-builds-the-retargeter shape). The pipeline stages then pass
the solver and typed results, not method strings and dicts.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Union

import numpy as np

from ...core.config import require_number, section_from_mapping
from ...core.errors import InvalidInput
from ..hands import RobotHand
from .dls import solve_dls
from .options import TIME_SCALING_MODES, DLSOptions, TimeScaling, WorldFitOptions
from .result import DEFAULT_METHOD, METHODS
from .targets import _check_keypoints


class KeypointSolver(ABC):
    """Wrist-frame human keypoints (T, 21, 3) -> raw joint values (T, J) of one hand."""

    method: str = ""

    def __init__(self, hand: RobotHand) -> None:
        self.hand = hand

    @abstractmethod
    def solve(self, keypoints: np.ndarray, init: Optional[np.ndarray] = None) -> np.ndarray:
        """Raw joint values (T, J), before filtering; ``init`` (J,) seeds the solve."""


class DLSSolver(KeypointSolver):
    """This project's batched damped least squares over the whole trajectory (``dls``)."""

    method = "dls"

    def __init__(self, hand: RobotHand, options: Optional[DLSOptions] = None) -> None:
        super().__init__(hand)
        self.options = options or DLSOptions()

    def solve(self, keypoints: np.ndarray, init: Optional[np.ndarray] = None) -> np.ndarray:
        """See :func:`~.dls.solve_dls`."""
        return solve_dls(self.hand, _check_keypoints(keypoints), init, self.options)


class DexSolver(KeypointSolver):
    """dex-retargeting's per-frame SLSQP (``dex_position`` / ``dex_vector`` / ...)."""

    def __init__(self, hand: RobotHand, method: str) -> None:
        super().__init__(hand)
        if method not in METHODS or method == DLSSolver.method:
            raise InvalidInput(f"not a dex-retargeting method: {method!r}", "method")
        self.method = method
        self._built: Any = None

    def solve(self, keypoints: np.ndarray, init: Optional[np.ndarray] = None) -> np.ndarray:
        """Frame by frame from ``init`` (default: the neutral pose), clipped to the limits."""
        from ..retarget_dex import DexRetargeter
        kp = _check_keypoints(keypoints)
        if self._built is None:  # building parses the URDF once per solver
            self._built = DexRetargeter(self.hand, self.method)
        start = self.hand.clip(init if init is not None else self.hand.neutral())
        return self.hand.clip(self._built.solve(self.hand.targets(kp), start))


def check_method(method: Optional[str]) -> Optional[str]:
    """Return ``method`` (None or empty: the hand's default) or raise naming ``method``."""
    if method and method not in METHODS:
        raise InvalidInput(f"unknown method {method!r}; one of {', '.join(METHODS)}", "method")
    return method or None


def check_time_scaling(value: Union[str, TimeScaling, None]) -> TimeScaling:
    """Return a checked :class:`TimeScaling` from itself, its mode or None (the default)."""
    scaling = TimeScaling() if value is None else (
        value if isinstance(value, TimeScaling) else TimeScaling(mode=str(value)))
    if scaling.mode not in TIME_SCALING_MODES:
        raise InvalidInput(f"must be one of {', '.join(TIME_SCALING_MODES)}, got "
                           f"{scaling.mode!r}", "time_scaling")
    if not scaling.max_factor >= 1.0 or not scaling.window_s > 0:
        raise InvalidInput("needs max_factor >= 1 and window_s > 0", "time_scaling")
    return scaling


def check_rate(value: Any, name: str) -> float:
    """Return ``value`` as a finite rate > 0 (Hz) or raise naming ``name``."""
    if isinstance(value, np.number):
        value = value.item()
    return require_number(value, name, positive=True)


@dataclass
class RetargetConfig:
    """Everything that shapes a retargeting run; :meth:`build_solver` makes its solver."""

    method: Optional[str] = None  # None: each hand's YAML default_method
    dls: DLSOptions = field(default_factory=DLSOptions)
    world_fit: bool = True  # object-aware fit of joints and base in the world
    world: WorldFitOptions = field(default_factory=WorldFitOptions)
    time_scaling: TimeScaling = field(default_factory=TimeScaling)
    rate_hz: Optional[float] = None  # output rate (None: the sequence's fps)

    def __post_init__(self) -> None:
        self.method = check_method(self.method)
        self.time_scaling = check_time_scaling(self.time_scaling)
        if self.rate_hz is not None:
            self.rate_hz = check_rate(self.rate_hz, "rate_hz")

    def method_for(self, hand: Optional[RobotHand] = None) -> str:
        """Return this config's method, else ``hand``'s ``default_method``, else ``dls``."""
        method = self.method or (hand.default_method if hand is not None else DEFAULT_METHOD)
        return check_method(method) or DEFAULT_METHOD

    def build_solver(self, hand: RobotHand) -> KeypointSolver:
        """Build this config's keypoint solver for ``hand``."""
        method = self.method_for(hand)
        if method == DLSSolver.method:
            return DLSSolver(hand, self.dls)
        return DexSolver(hand, method)

    @classmethod
    def from_dict(cls, data: Optional[Mapping[str, Any]], section: str = "retarget"
                  ) -> "RetargetConfig":
        """Build from a mapping (e.g. a YAML section).

        Keys: ``method``, ``world_fit``, ``rate_hz`` and the nested ``dls`` / ``world`` /
        ``time_scaling`` option mappings. Unknown keys and bad values raise InvalidInput
        naming ``section.key``.
        """
        if data is not None and not isinstance(data, Mapping):
            raise InvalidInput(f"must be a mapping, got {type(data).__name__}", section)
        raw = dict(data or {})
        nested = {"dls": DLSOptions, "world": WorldFitOptions, "time_scaling": TimeScaling}
        for key, kind in nested.items():
            if key in raw:
                raw[key] = section_from_mapping(kind, raw[key], f"{section}.{key}")
        if not isinstance(raw.get("world_fit", True), bool):
            raise InvalidInput(f"must be true or false, got {raw['world_fit']!r}",
                               f"{section}.world_fit")
        if raw.get("rate_hz") in (0, 0.0):  # the node YAMLs' "same as the sequence"
            raw["rate_hz"] = None
        return section_from_mapping(cls, raw, section)
