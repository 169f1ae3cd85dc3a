"""How the planner gets a sequence from text: in its own process, or over a generator's action.

Both sources have ``generate(text, object_msg, seed, check, candidates, hands)``,
returning a core :class:`~hoigpt_ros.core.sequence.HOISequence` (the best of
``candidates`` drawn, see ``Runtime.generate``); ``check()`` raises
:class:`~hoigpt_ros.core.errors.Canceled` when the planner's goal is canceled. ``start``
(same arguments) begins a generation and returns a :class:`Pending` whose ``result()``
waits for it and whose ``cancel()`` drops it: the planner asks for its next sample while
it retargets and verifies the last one (over the action the generator works in its own
process meanwhile; in process the work happens in ``result()``).

:class:`ActionGenerator` lets the planner and a ``hoigpt_generator`` node run in separate
processes (or machines): it waits for the server at most ``timeout_s``, polls every
:data:`POLL_S` for the planner's cancel (forwarding it to the generator's goal), and
ends a generation whose server stops answering with ``MODEL_ERROR`` once the timeout
has passed, so goals in flight never hang on a dead generator.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Optional, Tuple

from ..core.errors import (MODEL_ERROR, SUCCESS, VERIFICATION_FAILED, Canceled, HOIError,
                           InvalidInput)
from ..core.sequence import HOISequence

POLL_S = 0.05  # how often a wait looks at the goal's cancel flag and the deadline
GENERATORS = ("in_process", "action")
HAND_SOURCES = ("prompt", "robot_side", "left", "right", "both")  # the planner's hands


def cancel_requested(check: Callable[[], None]) -> bool:
    """Whether a cancel check would stop the goal (for callers that poll a predicate)."""
    try:
        check()
    except Canceled:
        return True
    return False


class Pending:
    """A generation asked for: :meth:`result` waits for its sequence, :meth:`cancel` drops it."""

    def __init__(self, wait: Callable[[], HOISequence],
                 drop: Callable[[], None] = lambda: None) -> None:
        self._wait, self._drop = wait, drop

    def result(self) -> HOISequence:
        """Return the sequence (raises what the generation raised)."""
        return self._wait()

    def cancel(self) -> None:
        """Drop the generation (a result no one will read); never raises."""
        self._drop()


class InProcessGenerator:
    """Generation by the planner's own :class:`~hoigpt_ros.runtime.facade.Runtime`."""

    WARMUP_TEXT = "Pick up the box with the right hand."

    def __init__(self, runtime: Any) -> None:
        self.runtime = runtime
        self._ready = False

    def prepare(self) -> None:
        """Load the language model and its text encoder once (a 0.2 s warm-up generation).

        The planner calls this before it starts watching a text goal's memory: loading
        the model (~1 GB) is the node's one-time cost, not the goal's.
        """
        if not self._ready:
            self.runtime.generate(self.WARMUP_TEXT, object_id="box", duration=0.2)
            self._ready = True

    def generate(self, text: str, object_msg: Any, seed: int,
                 check: Callable[[], None], candidates: int = 1,
                 hands: Optional[str] = None) -> HOISequence:
        """Return one sequence for ``text`` with the goal's object (library id)."""
        return self.runtime.generate(text, object_id=object_msg.object_id or None, seed=seed,
                                     should_stop=lambda: cancel_requested(check),
                                     candidates=int(candidates), hands=hands)[0]

    def start(self, *args: Any, **kwargs: Any) -> Pending:
        """Return a :class:`Pending` that generates when its result is asked for.

        The planner's process has one interpreter: generating on a thread beside the
        retargeting would only take turns with it.
        """
        return Pending(lambda: self.generate(*args, **kwargs))


class ActionGenerator:
    """Generation over a ``hoigpt_generator``'s ``GenerateHOI`` action (see the module)."""

    def __init__(self, node: Any, action_name: str, timeout_s: float) -> None:
        from rclpy.action import ActionClient
        from rclpy.callback_groups import ReentrantCallbackGroup

        from hoigpt_msgs.action import GenerateHOI

        from .spin import SERVICE_QOS

        self._action = GenerateHOI
        self.name, self.timeout_s = action_name, float(timeout_s)
        self.client = ActionClient(node, GenerateHOI, action_name,
                                   callback_group=ReentrantCallbackGroup(),
                                   goal_service_qos_profile=SERVICE_QOS,
                                   result_service_qos_profile=SERVICE_QOS,
                                   cancel_service_qos_profile=SERVICE_QOS)

    def prepare(self) -> None:
        """Do nothing: the generator node holds the model."""

    def generate(self, text: str, object_msg: Any, seed: int,
                 check: Callable[[], None], candidates: int = 1,
                 hands: Optional[str] = None) -> HOISequence:
        """Send one GenerateHOI goal and return its first sequence (see the module)."""
        return self.start(text, object_msg, seed, check, candidates, hands).result()

    def start(self, text: str, object_msg: Any, seed: int, check: Callable[[], None],
              candidates: int = 1, hands: Optional[str] = None) -> Pending:
        """Send one GenerateHOI goal now; the :class:`Pending` waits for its sequence.

        The timeout counts from here; ``check`` is polled while ``result()`` waits.
        """
        deadline = time.monotonic() + self.timeout_s
        goal = self._action.Goal(text=text, object=object_msg, num_samples=1,
                                 seed=int(seed) % (1 << 32), candidates=int(candidates),
                                 hands=hands or "")
        requests = [self.client.send_goal_async(goal)] if self.client.server_is_ready() else []

        def drop() -> None:  # cancels the goal once (or as soon as) it is accepted
            if requests:
                requests[-1].add_done_callback(_cancel_accepted)

        def wait() -> HOISequence:
            if not requests:
                self._wait(self.client.server_is_ready, deadline, check,
                           f"no generator serves the action '{self.name}'")
                requests.append(self.client.send_goal_async(goal))
            handle = self._wait_future(requests[-1], deadline, check,
                                       "the generator did not answer the goal request")
            return self._result(handle, deadline, check)

        return Pending(wait, drop)

    def _result(self, handle: Any, deadline: float, check: Callable[[], None]) -> HOISequence:
        """Wait for an accepted (or refused) goal's result; its first sequence."""
        from .conversions import msg_to_sequence

        if not handle.accepted:
            raise HOIError(f"the generator on '{self.name}' rejected the goal (its "
                           "goal_rejections topic says why)", "text", MODEL_ERROR)
        try:
            response = self._wait_future(handle.get_result_async(), deadline, check,
                                         "the generator did not finish")
        except (Canceled, HOIError):
            handle.cancel_goal_async()
            raise
        result = response.result
        if result.error_code != SUCCESS:
            raise HOIError(f"generator: {result.error_message}", "text", result.error_code)
        if not result.sequences:
            raise HOIError("the generator returned no sequence", "text", MODEL_ERROR)
        return msg_to_sequence(result.sequences[0], "generated sequence")

    def _wait_future(self, future: Any, deadline: float, check: Callable[[], None],
                     what: str) -> Any:
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        self._wait(done.is_set, deadline, check, what)
        return future.result()

    def _wait(self, ready: Callable[[], bool], deadline: float, check: Callable[[], None],
              what: str) -> None:
        while not ready():
            check()
            if time.monotonic() >= deadline:
                raise HOIError(f"{what} within generator_timeout_s ({self.timeout_s:g} s)",
                               "generator", MODEL_ERROR)
            time.sleep(POLL_S)

    def close(self) -> None:
        """Destroy the action client."""
        self.client.destroy()


def search_samples(start: Callable[[int], Pending],
                   attempt_sample: Callable[[int, HOISequence], Tuple[HOISequence, Any]],
                   samples: int, prefetch: bool = True,
                   generating: Callable[[int], None] = lambda attempt: None,
                   refused: Callable[[int, Any], None] = lambda attempt, outcome: None
                   ) -> Tuple[HOISequence, Any]:
    """Try samples 0, 1, ... (``start(k)`` generates one) until one is not refused.

    ``attempt_sample(k, seq)`` returns ``(seq', outcome)``; an outcome whose
    ``error_code`` is ``VERIFICATION_FAILED`` draws the next sample (``refused`` is told),
    any other (success, an input or model error) ends the search. With ``prefetch`` the
    next sample is started before a sample is tried, so the generator works while the
    planner verifies; a started sample no longer needed is canceled, whatever ends the
    search (exceptions included). ``generating(k)`` is called as sample ``k`` is awaited.
    Returns the last ``(seq', outcome)``.
    """
    pending: Optional[Pending] = start(0)
    try:
        for attempt in range(samples):
            generating(attempt)
            seq, pending = pending.result(), None
            if prefetch and attempt + 1 < samples:
                pending = start(attempt + 1)
            seq, outcome = attempt_sample(attempt, seq)
            if outcome.error_code != VERIFICATION_FAILED:
                break
            refused(attempt, outcome)
            if pending is None and attempt + 1 < samples:
                pending = start(attempt + 1)
    finally:
        if pending is not None:
            pending.cancel()
    return seq, outcome


def _cancel_accepted(future: Any) -> None:
    """Done-callback of a goal request: cancel the goal if the server accepted it."""
    try:
        handle = future.result()
    except Exception:  # noqa: BLE001 - a failed request has no goal to cancel
        return
    if handle is not None and handle.accepted:
        handle.cancel_goal_async()


def check_hand_source(value: str) -> str:
    """Validate the planner's ``hands`` parameter (one of :data:`HAND_SOURCES`)."""
    if value not in HAND_SOURCES:
        raise InvalidInput(f"must be one of {', '.join(HAND_SOURCES)}, got {value!r}",
                           "hands")
    return value


def generation_hands(source: str, side: str) -> Optional[str]:
    """Return the ``hands`` a text goal is generated with (None: read from the prompt)."""
    source = check_hand_source(source)
    if source == "prompt":
        return None
    return side if source == "robot_side" else source


def make_generator(kind: str, node: Any, runtime: Any, action_name: str,
                   timeout_s: float) -> Any:
    """Build the generation source the ``generator`` parameter names."""
    if kind == "in_process":
        return InProcessGenerator(runtime)
    if kind == "action":
        return ActionGenerator(node, action_name, timeout_s)
    raise HOIError(f"must be one of {', '.join(GENERATORS)}, got {kind!r}", "generator")


__all__ = ["ActionGenerator", "cancel_requested", "InProcessGenerator", "make_generator",
           "Pending", "search_samples",
           "check_hand_source", "generation_hands", "HAND_SOURCES",
           "GENERATORS", "POLL_S"]
