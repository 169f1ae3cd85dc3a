"""The one way a node process starts, spins and shuts down (Jazzy and Kilted rclpy).

SIGINT and SIGTERM do not tear the context down under running callbacks: rclpy's own
signal handlers are off, and the first signal asks the node to stop. A node with a
``begin_shutdown()`` method (the plan node) then cancels its goals and keeps spinning
until ``idle()`` says every client has its answer (at most ``grace_s`` seconds), so no
result is lost and no ``InvalidHandle`` traceback is printed. A second signal stops at
once.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading
import time
from typing import Any, Callable, Dict, List, NoReturn, Optional

import rclpy
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..core.errors import HOIError

SPIN_PERIOD_S = 0.1  # how often the spin loop looks at the stop flag
LINGER_S = 0.5  # spinning after the last answer, so DDS delivers it before the node goes
# Action and service queues deep enough for a burst of goals (the default keeps 10).
SERVICE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def latched_qos(depth: int = 1) -> QoSProfile:
    """Reliable, transient-local QoS: late subscribers get the latest message(s)."""
    return QoSProfile(depth=depth, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      reliability=ReliabilityPolicy.RELIABLE)


class StatusPublisher:
    """A latched ``status`` topic (``std_msgs/String``, JSON) announcing a node's state.

    ``state`` is ``starting`` (loading), ``ready`` (serving) or ``shutting_down``; other
    keys describe the node (see the node's docstring). Clients wait for ``ready``
    (``hoigpt_ros.client.HOIClient.wait_until_ready``).
    """

    def __init__(self, node: Node, topic: str = "status") -> None:
        from std_msgs.msg import String

        self._msg_type = String
        self._pub = node.create_publisher(String, topic, latched_qos())
        self._lock = threading.Lock()
        self.state = ""
        self.fields: dict = {}

    def publish(self, state: Optional[str] = None, **fields: Any) -> None:
        """Publish the state (unchanged when None) with ``fields`` merged into the last ones."""
        with self._lock:
            if state is not None:
                self.state = state
            self.fields.update(fields)
            data = dict(self.fields, state=self.state, stamp=time.time())
            self._pub.publish(self._msg_type(data=json.dumps(data, sort_keys=True)))


def parameter_descriptor(name: str, spec: Any):
    """``ParameterDescriptor`` of a :class:`~.limits.ParamSpec`: description, range, read-only."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(name=name, description=spec.description,
                               read_only=spec.read_only)
    if spec.low is None:
        return desc
    if isinstance(spec.default, int):
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
    else:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
    return desc


def declare_parameters(node: Node, specs: Dict[str, Any]) -> Dict[str, Any]:
    """Declare every ``ParamSpec`` of ``specs`` on ``node``; return the values it starts with.

    A list default declares a string array (an unset one reads as ``[]``).
    """
    from rclpy.parameter import Parameter

    values = {}
    for name, spec in specs.items():
        is_list = isinstance(spec.default, list)
        default = Parameter.Type.STRING_ARRAY if is_list else spec.default
        node.declare_parameter(name, default, parameter_descriptor(name, spec))
        value = node.get_parameter_or(name, Parameter(name, value=[])).value
        values[name] = list(value or []) if is_list else value
    return values


def _parameter_errors() -> tuple:
    from rclpy.exceptions import (InvalidParameterTypeException,
                                  InvalidParameterValueException, ParameterException)

    return (InvalidParameterTypeException, InvalidParameterValueException, ParameterException)


def exit_process(code: int) -> NoReturn:
    """Exit with ``code`` now, after a node's clean shutdown, skipping interpreter teardown.

    Unloading the native libraries a model node holds (onnxruntime sessions, torch) at
    interpreter exit took 8 s for the generator, longer than a supervisor waits after
    SIGINT before it kills; by now the node, its executor and rclpy are shut down and
    the clients have their answers, so nothing is left to tear down.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def run_node(make_node: Callable[[], Node], name: str, argv: Optional[List[str]] = None,
             threads: int = 4, grace_s: float = 10.0) -> int:
    """Create the node, spin it until SIGINT / SIGTERM or shutdown; exit cleanly.

    A bad parameter (``HOIError`` or an rclpy parameter error while constructing) is
    printed naming the parameter and the process exits with status 2. ``rclpy.init`` is
    paired with ``rclpy.shutdown`` by hand because ``with rclpy.init()`` is Kilted-only.
    """
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=argv if argv is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = executor = None
    try:
        node = make_node()
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        if rclpy.ok() and hasattr(node, "begin_shutdown"):
            node.begin_shutdown()
            deadline = time.monotonic() + grace_s
            while rclpy.ok() and not node.idle() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            linger = time.monotonic() + LINGER_S
            while rclpy.ok() and time.monotonic() < linger:
                executor.spin_once(timeout_sec=0.05)
    except HOIError as exc:
        print(f"{name}: {exc.message}", file=sys.stderr)
        return 2
    except _parameter_errors() as exc:
        print(f"{name}: bad parameter: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
