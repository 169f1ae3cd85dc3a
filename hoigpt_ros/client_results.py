"""The answers :class:`hoigpt_ros.client.HOIClient` gives, and its goals in flight.

:class:`HOIResult` answers an ``execute_hoi`` goal (:class:`GenerateResult` a
``generate_hoi`` one, :class:`CompleteResult` a ``complete_hoi`` one) with the action's
terminal state, or ``REJECTED`` / ``TIMEOUT``; :class:`CaptionResult` answers a
``caption_hoi`` call; :class:`HOIGoal` is a goal sent and not yet answered.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, List, Optional

from action_msgs.msg import GoalStatus

from .core.errors import ERROR_NAMES, SUCCESS

STATUS_NAMES = {
    GoalStatus.STATUS_SUCCEEDED: "SUCCEEDED",
    GoalStatus.STATUS_ABORTED: "ABORTED",
    GoalStatus.STATUS_CANCELED: "CANCELED",
    GoalStatus.STATUS_UNKNOWN: "UNKNOWN",
}
NO_CODE = -1  # error_code of a result that never came (timeout, no reason received)


@dataclass
class HOIResult:
    """The answer to one goal.

    ``status``: ``SUCCEEDED``, ``ABORTED``, ``CANCELED`` (the action's terminal states),
    ``REJECTED`` (the goal callback refused it; ``error_code`` / ``error_message`` are
    the node's reason), ``TIMEOUT`` (no answer within the time given) or ``UNKNOWN``.
    ``result`` is the ``ExecuteHOI.Result`` message when one came.
    """

    status: str
    error_code: int
    error_message: str
    result: Any = None
    answer_s: float = 0.0  # seconds from sending to the final answer
    stages: List[str] = field(default_factory=list)  # feedback stages, in order

    @property
    def ok(self) -> bool:
        """SUCCEEDED with error code SUCCESS."""
        return self.status == "SUCCEEDED" and self.error_code == SUCCESS

    @property
    def accepted(self) -> bool:
        """Whether the node accepted the goal (a terminal state came back)."""
        return self.status in ("SUCCEEDED", "ABORTED", "CANCELED", "UNKNOWN")

    @property
    def code_name(self) -> str:
        """The error code's name (``INVALID_INPUT``...), ``NONE`` when no code came."""
        return ERROR_NAMES.get(self.error_code, "NONE" if self.error_code == NO_CODE
                               else str(self.error_code))

    @property
    def published(self) -> bool:
        """Whether the node published the trajectory (``ExecuteHOI`` only)."""
        return bool(getattr(self.result, "published", False))

    @property
    def report(self) -> Any:
        """The ``VerificationReport`` message (None without an ``ExecuteHOI`` result)."""
        return getattr(self.result, "report", None)


def _core(msg: Any) -> Any:
    from .nodes.conversions import msg_to_sequence

    return msg_to_sequence(msg)


@dataclass
class GenerateResult(HOIResult):
    """The answer to a ``generate_hoi`` goal (``result``: ``GenerateHOI.Result``)."""

    @property
    def sequences(self) -> list:
        """The generated ``hoigpt_msgs/HOISequence`` messages (empty without a result)."""
        return list(getattr(self.result, "sequences", []))

    def core_sequences(self) -> list:
        """Return the generated sequences as core ``HOISequence`` objects."""
        return [_core(msg) for msg in self.sequences]


@dataclass
class CompleteResult(HOIResult):
    """The answer to a ``complete_hoi`` goal (``result``: ``CompleteHOI.Result``)."""

    @property
    def sequence(self) -> Any:
        """The completed ``hoigpt_msgs/HOISequence`` (None without a result)."""
        return self.result.sequence if self.ok else None

    def core_sequence(self) -> Any:
        """Return the completed sequence as a core ``HOISequence`` (None without a result)."""
        return None if self.sequence is None else _core(self.sequence)


@dataclass
class CaptionResult:
    """The answer to a ``caption_hoi`` call.

    ``status``: ``SUCCEEDED`` (an answer came; its ``error_code`` says whether it is a
    caption), ``TIMEOUT`` (no answer in time) or ``UNAVAILABLE`` (no service).
    """

    status: str
    error_code: int
    error_message: str
    captions: List[str] = field(default_factory=list)
    answer_s: float = 0.0

    @property
    def ok(self) -> bool:
        """An answer with error code SUCCESS."""
        return self.status == "SUCCEEDED" and self.error_code == SUCCESS

    @property
    def caption(self) -> str:
        """Return the first caption, or '' when none came."""
        return self.captions[0] if self.captions else ""

    @property
    def code_name(self) -> str:
        """The error code's name, ``NONE`` when no code came."""
        return ERROR_NAMES.get(self.error_code, "NONE" if self.error_code == NO_CODE
                               else str(self.error_code))


class HOIGoal:
    """A goal in flight: send time, goal handle, result (see :meth:`HOIClient.send`)."""

    def __init__(self, goal: Any, sent_at: float, send_future: Any,
                 result_type: type = HOIResult) -> None:
        self.goal = goal
        self.result_type = result_type  # the answer's class (GenerateResult...)
        self.feedback: Any = None  # the latest feedback message
        self.sent_at = sent_at
        self.send_future = send_future
        self.handle: Any = None
        self.result_future: Any = None
        self.answer: Optional[HOIResult] = None
        self.stages: List[str] = []
        self.response_s: Optional[float] = None  # goal response latency
        self.rejected_at: Optional[float] = None
        self.goal_id = ""  # the UUID sent with the goal (hex)

    @property
    def done(self) -> bool:
        """Whether the final answer is in."""
        return self.answer is not None


__all__ = ["HOIResult", "GenerateResult", "CompleteResult", "CaptionResult", "HOIGoal",
           "NO_CODE", "STATUS_NAMES"]
