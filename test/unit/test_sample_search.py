"""The planner's sample search (``nodes.generator_link.search_samples``), without rclpy."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from hoigpt_ros.core.errors import MODEL_ERROR, SUCCESS, VERIFICATION_FAILED, Canceled
from hoigpt_ros.nodes.generator_link import Pending, search_samples

pytestmark = pytest.mark.unit


@dataclass
class Outcome:
    error_code: int


class Recorder:
    """Generations and tries in the order they happen; sample k's verdict from ``codes``."""

    def __init__(self, codes):
        self.codes, self.events = codes, []

    def start(self, k: int) -> Pending:
        self.events.append(("start", k))
        return Pending(lambda: self.events.append(("result", k)) or f"seq{k}",
                       lambda: self.events.append(("cancel", k)))

    def attempt(self, k: int, seq: str):
        self.events.append(("try", k))
        code = self.codes[k]
        if isinstance(code, Exception):
            raise code
        return seq + "'", Outcome(code)


def test_the_next_sample_is_drawn_while_one_is_tried_and_dropped_once_one_passes():
    rec = Recorder([VERIFICATION_FAILED, VERIFICATION_FAILED, SUCCESS, SUCCESS])
    refused = []
    seq, outcome = search_samples(rec.start, rec.attempt, 4, True,
                                  refused=lambda k, o: refused.append(k))
    assert (seq, outcome.error_code, refused) == ("seq2'", SUCCESS, [0, 1])
    assert rec.events == [("start", 0), ("result", 0), ("start", 1), ("try", 0),
                          ("result", 1), ("start", 2), ("try", 1),
                          ("result", 2), ("start", 3), ("try", 2), ("cancel", 3)]


def test_without_prefetch_a_sample_is_drawn_only_after_a_refusal():
    rec = Recorder([VERIFICATION_FAILED, SUCCESS])
    seq, outcome = search_samples(rec.start, rec.attempt, 3, False)
    assert seq == "seq1'" and outcome.error_code == SUCCESS
    assert rec.events == [("start", 0), ("result", 0), ("try", 0), ("start", 1),
                          ("result", 1), ("try", 1)]


def test_every_refusal_tries_all_samples_and_starts_no_extra_one():
    rec = Recorder([VERIFICATION_FAILED] * 3)
    seq, outcome = search_samples(rec.start, rec.attempt, 3, True)
    assert seq == "seq2'" and outcome.error_code == VERIFICATION_FAILED
    assert [e for e in rec.events if e[0] == "start"] == [("start", k) for k in range(3)]
    assert not [e for e in rec.events if e[0] == "cancel"]


def test_a_model_error_or_a_cancel_ends_the_search_and_drops_the_started_sample():
    rec = Recorder([MODEL_ERROR, SUCCESS])
    _, outcome = search_samples(rec.start, rec.attempt, 2, True)
    assert outcome.error_code == MODEL_ERROR and rec.events[-1] == ("cancel", 1)
    rec = Recorder([Canceled("canceled by the client"), SUCCESS])
    with pytest.raises(Canceled):
        search_samples(rec.start, rec.attempt, 2, True)
    assert rec.events[-1] == ("cancel", 1)
