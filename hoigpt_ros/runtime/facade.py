"""The plain-Python facade that the CLI and the nodes call.

``Runtime`` loads a model directory once and exposes the capabilities that exist:
``plan`` (sequence -> retarget -> MuJoCo gate), ``retarget``, ``verify``,
``list_objects`` and ``list_hands``; the tokenizer's ``tokenize`` / ``detokenize``
when the model directory holds a tokenizer. Text-to-HOI generation, captioning and
completion arrive with the language model; until then ``generate`` raises
``HOIError(MODEL_ERROR)`` naming what the model directory lacks.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from ..core.errors import (MODEL_ERROR, SUCCESS, UNKNOWN_HAND, UNKNOWN_OBJECT,
                           VERIFICATION_FAILED, HOIError)
from ..core.sequence import HOISequence

DEFAULT_MODEL_DIR = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..",
                                                  "models", "default"))


def default_model_dir() -> str:
    """``$HOIGPT_MODEL_DIR``, else the embedded ``models/default`` (source or installed share)."""
    if os.environ.get("HOIGPT_MODEL_DIR"):
        return os.environ["HOIGPT_MODEL_DIR"]
    if os.path.isdir(DEFAULT_MODEL_DIR):
        return DEFAULT_MODEL_DIR
    try:
        from ament_index_python.packages import get_package_share_directory
        return os.path.join(get_package_share_directory("hoigpt_ros"), "models", "default")
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source layout
        return DEFAULT_MODEL_DIR


@dataclass
class PlanOutcome:
    """What :meth:`Runtime.plan` returns: the gate's verdict and, when passed, the trajectory."""

    error_code: int
    error_message: str
    report: Any = None  # robot.verification.VerificationReport
    results: Optional[Dict[str, Any]] = None  # side -> RetargetResult, only when released
    candidate: Dict[str, Any] = field(default_factory=dict)  # what was verified, always

    @property
    def released(self) -> bool:
        """True when the gate released the trajectory."""
        return self.results is not None


class Runtime:
    """One loaded model directory plus the robot path; thread-compatible, not thread-safe."""

    def __init__(self, model_dir: Optional[str] = None,
                 verification_config: Optional[str] = None) -> None:
        self.model_dir = model_dir or default_model_dir()
        self.verification_config = verification_config
        self._tokenizer = None

    # ------------------------------------------------------------------ catalogue
    @staticmethod
    def list_objects() -> List[Any]:
        """Return the library objects (``core.objects.ObjectModel``) at default sizes."""
        from ..core import objects

        return [objects.get_object(object_id) for object_id in objects.list_objects()]

    @staticmethod
    def list_hands() -> List[Any]:
        """Return the shipped robot hands (``robot.hands.RobotHand``), right side."""
        from ..robot import hands

        out = []
        for name in hands.list_hands():
            out.append(hands.load_hand(name, "right"))
        return out

    @staticmethod
    def object_for(object_id: str, spec: Optional[dict] = None):
        """Return the object of a request: from a spec when given, else a library id."""
        from ..core import objects

        if spec:
            return objects.object_from_spec(spec)
        if object_id not in objects.list_objects():
            raise HOIError(f"unknown object {object_id!r}; known: "
                           f"{', '.join(objects.list_objects())}", "object_id", UNKNOWN_OBJECT)
        return objects.get_object(object_id)

    # --------------------------------------------------------------- robot path
    @staticmethod
    def retarget(seq: HOISequence, hand: str, side: str = "right",
                 method: Optional[str] = None, rate_hz: Optional[float] = None):
        """Retarget ``seq`` to ``hand``; returns ``{side: RetargetResult}``."""
        from ..robot import hands, retarget

        seq.validate()
        if not os.path.isfile(hand) and hand not in hands.list_hands():
            raise HOIError(f"unknown robot hand {hand!r}; known: {', '.join(hands.list_hands())}"
                           " or a path to a hand YAML", "robot_hand", UNKNOWN_HAND)
        return retarget.retarget_sequence(seq, hand, side, method, rate_hz)

    def verify(self, results: Dict[str, Any], seq: HOISequence, hand: str):
        """Replay ``results`` in MuJoCo; returns the ``VerificationReport``."""
        from ..robot import verification

        return verification.verify_plan(results, seq, hand, self.verification_config)

    def plan(self, seq: HOISequence, hand: str, side: str = "right",
             method: Optional[str] = None, rate_hz: Optional[float] = None) -> PlanOutcome:
        """Retarget and verify; the trajectory is released only when the gate passes."""
        from ..robot import verification

        candidate = self.retarget(seq, hand, side, method, rate_hz)
        report, released = verification.gate(candidate, seq, hand, self.verification_config)
        if released is None:
            return PlanOutcome(VERIFICATION_FAILED, "verification failed: " + report.reason(),
                               report, None, candidate)
        return PlanOutcome(SUCCESS, "", report, dict(released), candidate)

    # ---------------------------------------------------------------- language
    def generate(self, text: str, **_: Any) -> List[HOISequence]:
        """Text to HOI: needs the language model, which this model directory does not hold."""
        raise HOIError(f"text-to-HOI needs a language model; {self.model_dir} has none "
                       "(pass a sequence instead)", "text", MODEL_ERROR)
