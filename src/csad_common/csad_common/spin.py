"""Running a node: init, executor, clean shutdown on SIGINT/SIGTERM, exit codes."""
from __future__ import annotations

import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from . import realtime

PR_SET_PDEATHSIG = 1
#: The process a node must not outlive (set by scripts/run_4corner.sh to its own pid).
PARENT_ENV = "CSAD_PARENT_PID"


def set_parent_death_signal(sig: int = signal.SIGTERM) -> bool:
    """``prctl(PR_SET_PDEATHSIG, sig)``: the kernel sends ``sig`` to this process when its parent
    dies (SIGKILL included). Linux only; returns whether it was set."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _start_time(pid: int):
    """The start time of ``pid`` (clock ticks since boot), or None when it does not exist."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def watch_parent(period_s: float = 0.2, env=None) -> threading.Thread | None:
    """When ``CSAD_PARENT_PID`` names a process (the run script), end this process with SIGTERM
    as soon as that process is gone: a run's nodes end with its script, however the script ends
    and whatever stands between them (``ros2 run``, ``ip netns exec``). A daemon thread polls
    /proc (the pid's start time guards against a reused pid)."""
    env = os.environ if env is None else env
    try:
        pid = int(env.get(PARENT_ENV, ""))
    except ValueError:
        return None
    start = _start_time(pid)

    def gone():
        return start is None or _start_time(pid) != start

    if gone():
        os.kill(os.getpid(), signal.SIGTERM)
        return None
    ev = threading.Event()

    def loop():
        while not ev.wait(period_s):
            if gone():
                os.kill(os.getpid(), signal.SIGTERM)
                return

    t = threading.Thread(target=loop, name="csad-parent-watch", daemon=True)
    t.start()
    return t


def _factory_name(node_factory, argv) -> str:
    """The name a node that failed in its constructor is reported by: its class's (PlantNode:
    plant), else the executable's."""
    name = getattr(node_factory, "__name__", "") or ""
    if name.endswith("Node") and len(name) > 4:
        return name[:-4].lower()
    exe = os.path.basename(argv[0]) if argv and argv[0] else ""
    return exe or name or "node"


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
    watch_parent()
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = node_factory()
        ex = executor or make_executor()
        ex.add_node(node)
        realtime.apply_from_env(node)   # CSAD_RT_*; real time: gc.freeze by default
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
        name = node.get_name() if node is not None else _factory_name(node_factory, argv)
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"[{name}] fatal: {msg}", file=sys.stderr)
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
