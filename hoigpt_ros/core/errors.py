"""Error codes shared by the runtime, the CLI and the ROS interfaces.

``RESULT_CODES`` are the ``error_code`` constants of the ``hoigpt_msgs`` action results
and service responses (``int32 SUCCESS=0`` ...), each interface declaring the ones it can
answer; ``test/unit/test_error_codes.py`` parses every ``.action`` / ``.srv`` file and
checks them against this module both ways, names and values. ``REJECTION_CODES`` never
reach a result: they travel only in the JSON reason of a rejected goal (the planner's
``goal_rejections`` topic), so no interface declares them.
"""

from __future__ import annotations

from typing import Dict

SUCCESS = 0
INVALID_INPUT = 1
UNKNOWN_OBJECT = 2
UNKNOWN_HAND = 3
MODEL_ERROR = 4
VERIFICATION_FAILED = 5
CANCELED = 6
QUEUE_FULL = 8  # a goal rejected because the plan node's queue is full (retry later)
UNAVAILABLE = 9  # a goal rejected because the node is shutting down or not ready
INTERNAL_ERROR = 99

RESULT_CODES: Dict[str, int] = dict(
    SUCCESS=SUCCESS, INVALID_INPUT=INVALID_INPUT, UNKNOWN_OBJECT=UNKNOWN_OBJECT,
    UNKNOWN_HAND=UNKNOWN_HAND, MODEL_ERROR=MODEL_ERROR, VERIFICATION_FAILED=VERIFICATION_FAILED,
    CANCELED=CANCELED, INTERNAL_ERROR=INTERNAL_ERROR)

REJECTION_CODES: Dict[str, int] = dict(QUEUE_FULL=QUEUE_FULL, UNAVAILABLE=UNAVAILABLE)

ERROR_NAMES: Dict[int, str] = {code: name for name, code in
                               {**RESULT_CODES, **REJECTION_CODES}.items()}


class HOIError(ValueError):
    """An error that carries an ``error_code`` and the name of the offending field."""

    def __init__(self, message: str, field: str = "", code: int = INVALID_INPUT) -> None:
        self.field = field
        self.code = code
        self.message = f"{field}: {message}" if field else message
        super().__init__(self.message)


class InvalidInput(HOIError):
    """Bad user input: wrong shape, NaN, out of range, missing key or file."""

    def __init__(self, message: str, field: str = "") -> None:
        super().__init__(message, field, INVALID_INPUT)


class Canceled(Exception):
    """Raised by a cancel check to stop work in progress (not an :class:`HOIError`).

    It deliberately does not derive from ``HOIError`` / ``ValueError``, so code that turns
    input errors into results cannot swallow it.
    """

    code = CANCELED

    def __init__(self, message: str = "canceled") -> None:
        self.message = message
        super().__init__(message)
