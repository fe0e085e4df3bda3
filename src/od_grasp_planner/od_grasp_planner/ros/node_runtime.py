"""Run one node: rclpy.init, a MultiThreadedExecutor, clean exit on Ctrl-C / SIGTERM.

Exit codes: 0 after a normal shutdown, 2 when the node could not start (invalid parameters, or a
parameter given at start-up that the node does not declare, which rclpy alone ignores: the reason
is printed, naming the parameter). An exception raised by a callback is logged with its traceback
and the node keeps spinning (it used to end the node: one bad request took a node, and with it
od-bringup's graph, down). rclpy's default signal handlers turn SIGINT and SIGTERM into a context
shutdown, which ends ``spin`` with ExternalShutdownException; the executor is shut down before
rclpy so that no executor thread outlives the context (that aborts the process).
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable
from difflib import get_close_matches

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from od_grasp_planner.heap_trim import limit_malloc_arenas
from od_grasp_planner.ros.parameters import undeclared_overrides


def run_node(make_node: Callable[[], Node], name: str, num_threads: int = 4, args: list[str] | None = None) -> int:
    """Create the node with ``make_node()`` and spin it until shutdown; returns the exit code."""
    limit_malloc_arenas()  # before rclpy and Fast DDS start their threads (heap_trim.py)
    rclpy.init(args=sys.argv if args is None else args)
    try:
        node = make_node()
    except (ValueError, FileNotFoundError) as exc:
        print(f"[{name}] cannot start: {exc}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    unknown = undeclared_overrides(node)
    if unknown:
        declared = node.list_parameters([], 0).names
        hints = [f"{u} (did you mean {', '.join(close)}?)" if (close := get_close_matches(u, declared, 2)) else u
                 for u in unknown]
        print(f"[{name}] cannot start: unknown parameter(s) {'; '.join(hints)}: {name} declares "
              f"{', '.join(sorted(declared))}", file=sys.stderr, flush=True)
        close = getattr(node, "close", None)
        if callable(close):
            close()
        node.destroy_node()
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=num_threads)
    executor.add_node(node)
    node.get_logger().info(f"{name} ready")
    try:
        while True:
            try:
                executor.spin()
                break
            except (KeyboardInterrupt, ExternalShutdownException):
                break
            except Exception:  # a callback raised: log it and keep serving (the context may also be shutting down)
                if not rclpy.ok():
                    break
                node.get_logger().error(f"a callback raised; {name} keeps serving:\n{traceback.format_exc()}")
    finally:
        close = getattr(node, "close", None)
        if callable(close):
            close()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
