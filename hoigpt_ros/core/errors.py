"""Error codes shared by the runtime, the CLI and the ROS interfaces.

The integer values are the ``error_code`` constants of the ``hoigpt_msgs`` results
(``SUCCESS = 0``); keep them in step with the ``.action`` / ``.srv`` files.
"""

from __future__ import annotations

SUCCESS = 0
INVALID_INPUT = 1
UNKNOWN_OBJECT = 2
UNKNOWN_HAND = 3
MODEL_ERROR = 4
VERIFICATION_FAILED = 5
CANCELED = 6
TIMEOUT = 7
INTERNAL_ERROR = 99

ERROR_NAMES = {
    SUCCESS: "SUCCESS",
    INVALID_INPUT: "INVALID_INPUT",
    UNKNOWN_OBJECT: "UNKNOWN_OBJECT",
    UNKNOWN_HAND: "UNKNOWN_HAND",
    MODEL_ERROR: "MODEL_ERROR",
    VERIFICATION_FAILED: "VERIFICATION_FAILED",
    CANCELED: "CANCELED",
    TIMEOUT: "TIMEOUT",
    INTERNAL_ERROR: "INTERNAL_ERROR",
}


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
