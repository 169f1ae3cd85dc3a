"""The plain-Python facade that the CLI and the nodes call.

``Runtime`` loads a model directory once and exposes the capabilities that exist:
``plan`` (sequence -> retarget -> MuJoCo gate), ``retarget``, ``verify``,
``use_object`` (a user's object in place of a sequence's, grasps re-fitted),
``list_objects`` and ``list_hands``; the tokenizer's ``tokenize`` / ``detokenize``
when the model directory holds a tokenizer; and with a language model
(``<model_dir>/language_model``) ``generate`` (text -> HOI), ``caption`` and
``complete``; without one they raise ``HOIError(MODEL_ERROR)`` naming what is missing.
"""

from __future__ import annotations

import os

import numpy as np
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional

from ..core.errors import (MODEL_ERROR, SUCCESS, UNKNOWN_HAND, UNKNOWN_OBJECT,
                           VERIFICATION_FAILED, HOIError)
from ..core.sequence import HOISequence, acting_sides
from ..resources import default_model_dir  # the one lookup (re-exported for callers)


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


def _same_object(seq: HOISequence, spec: dict) -> bool:
    """Whether ``seq`` was made for the object of ``spec`` (an unreadable old one: no)."""
    from ..core.objects.catalog import object_key

    try:
        before = object_key(seq.meta.get("object_spec"), seq.object_id)
    except (ValueError, OSError, KeyError, TypeError):  # HOIError is a ValueError
        return False
    return before == object_key(spec)


class Runtime:
    """One loaded model directory plus the robot path; thread-compatible, not thread-safe."""

    def __init__(self, model_dir: Optional[str] = None,
                 verification_config: Optional[str] = None,
                 language_backend: str = "auto") -> None:
        self.model_dir = model_dir or default_model_dir()
        self.verification_config = verification_config
        self._tokenizer = None
        self._language = None
        self.language_backend = language_backend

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

    @staticmethod
    def use_object(seq: HOISequence, spec: dict, refit: bool = True):
        """Return ``(seq', refit report or None)``: ``seq`` with the object of ``spec``.

        A sequence made for another object (compared by shape: a mesh by its file's
        content) has its grasps re-fitted to the new surface
        (``robot.grasp_refit.refit_to_object``), which raises ``ObjectMismatch``
        (VERIFICATION_FAILED, "object mismatch: ...") when a grasp cannot make contact;
        ``refit=False`` swaps the object and leaves the hands as they are.
        """
        from ..core import objects
        from ..robot import grasp_refit

        obj = objects.object_from_spec(spec)
        if not refit or _same_object(seq, spec):
            return grasp_refit.with_object(seq, obj), None
        return grasp_refit.refit_to_object(seq, obj)

    # --------------------------------------------------------------- robot path
    @staticmethod
    def retarget(seq: HOISequence, hand: str, side: str = "right",
                 method: Optional[str] = None, rate_hz: Optional[float] = None,
                 cancel: Optional[Callable[[], None]] = None):
        """Retarget ``seq`` to ``hand``; returns ``{side: RetargetResult}``.

        ``cancel`` (if given) is called between the retargeting stages and stops the work
        by raising (see ``robot.retarget.retarget_sequence``).
        """
        from ..robot import hands, retarget

        seq.validate()
        if not os.path.isfile(hand) and hand not in hands.list_hands():
            raise HOIError(f"unknown robot hand {hand!r}; known: {', '.join(hands.list_hands())}"
                           " or a path to a hand YAML", "robot_hand", UNKNOWN_HAND)
        config = retarget.RetargetConfig(method=method, rate_hz=rate_hz)
        return retarget.retarget_sequence(seq, hand, side, cancel=cancel, config=config)

    def verify(self, results: Dict[str, Any], seq: HOISequence, hand: str,
               cancel: Optional[Callable[[], None]] = None):
        """Replay ``results`` in MuJoCo; returns the ``VerificationReport`` (nothing released)."""
        from ..robot import verification

        return verification.verify_plan(results, seq, hand, self.verification_config,
                                        cancel=cancel)

    def plan(self, seq: HOISequence, hand: str, side: str = "right",
             method: Optional[str] = None, rate_hz: Optional[float] = None,
             cancel: Optional[Callable[[], None]] = None,
             on_stage: Optional[Callable[[str], None]] = None,
             check_candidate: Optional[Callable[[Dict[str, Any]], Any]] = None,
             screen_s: float = 0.0, report_only: bool = True) -> PlanOutcome:
        """Retarget and verify; the trajectory is released only when the gate passes.

        ``PlanOutcome.results`` is then the gate's ``verification.ReleasedPlan`` (a
        read-only mapping side -> RetargetResult), the only value a node may publish.
        ``on_stage`` is called with ``"retargeting"`` and ``"verifying"`` as each begins;
        ``cancel`` is passed to both stages; ``check_candidate(results)`` runs between
        them and may raise (a node's limit on the retargeted plan, e.g. its replay length).
        ``screen_s`` > 0 (for generated samples) refuses a sequence whose object moves
        longer than that with no hand of ``side`` labelled in contact before any retargeting
        (``robot.verification.screen``); its report has that one check.
        ``report_only=False`` skips replays that only report (``verification.verify_plan``).
        """
        from ..robot import verification
        from ..robot.verification.screen import screen_sequence

        if screen_s > 0:
            screened = screen_sequence(seq, verification.load_config(
                self.verification_config).simulation, screen_s, hand, acting_sides(side))
            if not screened.passed:
                return PlanOutcome(VERIFICATION_FAILED, "verification failed (screened before "
                                   "retargeting: the human hand holds nothing): "
                                   + screened.reason(), screened, None)
        if on_stage is not None:
            on_stage("retargeting")
        candidate = self.retarget(seq, hand, side, method, rate_hz, cancel=cancel)
        if check_candidate is not None:
            check_candidate(candidate)
        if on_stage is not None:
            on_stage("verifying")
        report, released = verification.gate(candidate, seq, hand, self.verification_config,
                                             cancel=cancel, report_only=report_only)
        if released is None:
            return PlanOutcome(VERIFICATION_FAILED, "verification failed: " + report.reason(),
                               report, None, candidate)
        return PlanOutcome(SUCCESS, "", report, released, candidate)

    # ---------------------------------------------------------------- language
    @property
    def language_model_dir(self) -> str:
        """``<model_dir>/language_model``."""
        return os.path.join(self.model_dir, "language_model")

    @property
    def has_language_model(self) -> bool:
        """True when the model directory holds a trained language model."""
        from ..models.lm.checkpoint import is_lm_dir
        return is_lm_dir(self.language_model_dir)

    def language(self):
        """Return the :class:`~hoigpt_ros.models.lm.runtime.LanguageRuntime` (loaded once)."""
        if self._language is None:
            if not self.has_language_model:
                raise HOIError(f"text-to-HOI, captioning and completion need a language "
                               f"model; {self.model_dir} has none", "model_dir", MODEL_ERROR)
            from ..models.lm.runtime import LanguageRuntime
            self._language = LanguageRuntime(self.language_model_dir,
                                             backend=self.language_backend)
        return self._language

    def generate(self, text: str, object_id: Optional[str] = None,
                 object_spec: Optional[dict] = None, duration: Optional[float] = None,
                 num_samples: int = 1, seed: int = 0, temperature: float = 1.0,
                 top_k: int = 0, top_p: float = 1.0, callback: Any = None,
                 should_stop: Any = None, candidates: int = 1,
                 hands: Optional[str] = None, guidance: Optional[float] = None
                 ) -> List[HOISequence]:
        """Text to HOI: ``num_samples`` sequences with the object (library id or spec).

        ``duration`` (s) fixes the length; None takes one the text states ("for 10
        seconds"), else lets the model end the motion.
        ``callback(sample, token_id)`` streams every generated token; ``should_stop()``
        returning True cancels between tokens. ``candidates`` > 1 draws that many per
        sequence and keeps the ones the robot gate is likeliest to pass
        (``LanguageRuntime.generate``). ``hands`` ("left", "right", "both") states which
        hands act; None reads it from the prompt (the model's hand-plan reader).
        ``guidance`` is the classifier-free guidance scale (1: off; None: the language
        model's ``decoding.guidance_scale``).
        """
        from ..models.lm.runtime import Sampling
        if not object_id and not object_spec:
            raise HOIError("name the object (a library id or a spec)", "object_id",
                           UNKNOWN_OBJECT)
        obj = self.object_for(object_id or "", object_spec)
        return self.language().generate(text, obj, duration, num_samples,
                                        Sampling(temperature, top_k, top_p, seed, guidance),
                                        callback, should_stop, candidates, hands)

    def completion_known_frames(self, num_frames: int, mode: str) -> np.ndarray:
        """(T,) bool: the frames ``complete`` keeps for ``mode`` (the rest it makes)."""
        return self.language().known_frames(num_frames, mode)

    def caption(self, seq: HOISequence) -> str:
        """Caption ``seq`` (greedy)."""
        seq.validate()
        return self.language().caption(seq)

    def complete(self, seq: HOISequence, mode: str, seed: int = 0, temperature: float = 1.0,
                 text: str = "") -> HOISequence:
        """Complete ``seq`` (same length).

        ``predict``: first 20% given; ``interpolate``: middle 50% masked; ``hands``: hands
        from the object's motion.
        """
        from ..models.lm.runtime import Sampling
        seq.validate()
        return self.language().complete(seq, mode, Sampling(temperature, 0, 1.0, seed), text,
                                        self._sequence_object(seq))

    def _sequence_object(self, seq: HOISequence) -> Any:
        """Return the sequence's own object model (its spec, else its id), None if neither.

        Completion attaches the hands to it; a sequence whose object is not known is
        completed without (it has no shape to attach to).
        """
        spec = seq.meta.get("object_spec")
        try:
            return self.object_for(seq.object_id, spec if isinstance(spec, dict) else None)
        except HOIError:
            return None
