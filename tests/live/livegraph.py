"""Helpers of the bridge tests: the bridge as a process (``ros2 run csad_metrics live``), the
in-process graph stepping in lockstep on a thread of its own."""
from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import tempfile
import threading
import time

import rclpy

from csad_common.spin import make_executor

ADDRESS = re.compile(r"^live: ws://127\.0\.0\.1:(\d+) \(open in Foxglove: ")
#: the address line of ``record --live`` (the view served from the recorder's process)
RECORDER_ADDRESS = re.compile(r"^recorder: ws://127\.0\.0\.1:(\d+) \(open in Foxglove: ")


class BridgeProcess:
    """``ros2 run csad_metrics live --port 0``; ``port`` from the line it prints. ``cmd`` /
    ``address``: another program serving the view (``record ... --live --live-port 0``)."""

    def __init__(self, timeout_s: float = 60.0, cmd=None, address=ADDRESS):
        # stderr to a file: a pipe nobody reads could fill and stall the bridge
        self.err = tempfile.TemporaryFile(mode="w+")
        cmd = cmd or ["ros2", "run", "csad_metrics", "live", "--port", "0"]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.err,
                                     text=True, start_new_session=True)
        self.port = None
        self.line = ""
        end = time.monotonic() + timeout_s
        while self.port is None:
            left = end - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                self.kill()
                raise AssertionError(f"the bridge printed no address: {self.line!r} "
                                     f"{self.stderr()[-2000:]}")
            r, _, _ = select.select([self.proc.stdout], [], [], min(left, 0.5))
            if r:
                self.line = self.proc.stdout.readline()
                m = address.match(self.line)
                if m:
                    self.port = int(m.group(1))

    def stop(self, sig=signal.SIGINT, timeout_s: float = 20.0):
        """Signal it and wait; returns (exit code, stderr)."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"the bridge did not exit within {timeout_s} s of {sig!r}")
        return code, self.stderr()

    def stderr(self) -> str:
        self.err.seek(0)
        return self.err.read()

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


class SteppingGraph:
    """The graph's nodes on one executor in a thread, the plant stepping in lockstep until
    stopped (after the test completes it keeps holding the last target)."""

    def __init__(self, nodes):
        self.nodes = nodes
        self.ex = make_executor()
        self.stop_flag = threading.Event()
        self.error = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        try:
            plant = self.nodes["plant"]
            for n in self.nodes.values():
                self.ex.add_node(n)
            plant.wait_for_graph(self.ex)
            while not self.stop_flag.is_set() and rclpy.ok():
                plant.lockstep_step(self.ex)
        except Exception as exc:  # noqa: BLE001 - reported by the test
            self.error = exc

    def start(self):
        self.thread.start()
        return self

    def stop(self, timeout_s: float = 30.0):
        """Stop stepping and destroy the nodes; a stepping thread that does not end within
        ``timeout_s`` is an error naming where it is (its nodes are then left alone: removing
        them from an executor another thread still spins is a race of its own)."""
        self.stop_flag.set()
        self.thread.join(timeout=timeout_s)
        if self.thread.is_alive():
            import sys
            import traceback
            frame = sys._current_frames().get(self.thread.ident)
            where = "".join(traceback.format_stack(frame)) if frame is not None else "?"
            raise AssertionError(f"the graph's stepping thread did not stop within "
                                 f"{timeout_s:g} s; it is at:\n{where}")
        for n in self.nodes.values():
            self.ex.remove_node(n)
            n.destroy_node()
