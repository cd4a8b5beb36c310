"""Running a node: init, executor, clean shutdown on SIGINT/SIGTERM, exit codes."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor


def make_executor():
    """The EventsExecutor where the wheels have it (lower latency per hop), else single-threaded."""
    try:
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    except Exception:  # noqa: BLE001 - not in every rclpy
        return SingleThreadedExecutor()


def run(node_factory, argv=None, *, executor=None) -> int:
    """``main()`` of every node: build it with the ROS arguments, spin until shut down."""
    argv = sys.argv if argv is None else argv
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = node_factory()
        ex = executor or make_executor()
        ex.add_node(node)
        run_loop = getattr(node, "run", None)
        if callable(run_loop):
            code = run_loop(ex) or 0
        else:
            # spin_once in a loop: the wheels' EventsExecutor.spin() was seen to deliver
            # nothing to a node with timers in another process, spin_once works
            while rclpy.ok():
                ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception as exc:  # noqa: BLE001 - a node that cannot start says why
        print(f"[{getattr(node, 'get_name', lambda: 'node')()}] fatal: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            try:
                closer = getattr(node, "close", None)
                if callable(closer):
                    closer()
                node.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        if rclpy.ok():
            rclpy.try_shutdown()
    return code
