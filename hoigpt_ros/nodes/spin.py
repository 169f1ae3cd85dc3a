"""The one way a node process starts, spins and shuts down (Jazzy and Kilted rclpy)."""

from __future__ import annotations

import sys
from typing import Callable, List, Optional

import rclpy
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                             SingleThreadedExecutor)
from rclpy.node import Node

from ..core.errors import HOIError


def run_node(make_node: Callable[[], Node], name: str, argv: Optional[List[str]] = None,
             threads: int = 4) -> int:
    """Create the node, spin it on a multi-threaded executor until Ctrl-C or shutdown.

    A bad parameter (``HOIError`` while constructing) is printed naming the parameter
    and the process exits with status 2. ``rclpy.init`` is paired with
    ``rclpy.shutdown`` by hand because ``with rclpy.init()`` is Kilted-only.
    """
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = make_node()
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        executor.spin()
    except HOIError as exc:
        print(f"{name}: {exc.message}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
