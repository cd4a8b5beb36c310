"""Helpers for the tests (one copy: every test imports these): spinning an executor until a
condition holds, and two network-namespace "hosts" (tests/system/conftest.py's ``hosts``)."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


def executor_of(*nodes):
    """A SingleThreadedExecutor holding ``nodes`` (the in-process tests' usual set-up)."""
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
    for n in nodes:
        ex.add_node(n)
    return ex


def spin_until(executor, cond, timeout_s: float = 10.0, *, step_s: float = 0.02) -> bool:
    """Spin ``executor`` until ``cond()`` is true or ``timeout_s`` passes; returns ``cond()``.

    A deadline for a condition, never an assertion on how long it took.
    """
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return bool(cond())
        executor.spin_once(timeout_sec=step_s)
    return True


# ------------------------------------------------------------------ two hosts on one machine
ROOT = Path(__file__).resolve().parents[1]
SHORE_IP, VESSEL_IP = "10.231.0.1", "10.231.0.2"        # scripts/netns.sh


def netns(*args: str) -> subprocess.CompletedProcess:
    """``scripts/netns.sh ARGS`` (captured, text)."""
    return subprocess.run(["bash", str(ROOT / "scripts" / "netns.sh"), *args],
                          capture_output=True, text=True, timeout=60)


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here (None when they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "network namespaces need iproute2 ('ip' not found)"
    return None


@dataclass(frozen=True)
class Hosts:
    """Two "hosts" of scripts/netns.sh: namespaces ``shore`` (SHORE_IP) and ``vessel``
    (VESSEL_IP) joined by a veth pair."""

    prefix: str
    shore: str
    vessel: str

    @property
    def names(self) -> str:
        """``SHORE,VESSEL``, as run_4corner.sh --hosts takes them."""
        return f"{self.shore},{self.vessel}"

    def rx_bytes(self) -> dict[str, int]:
        """Bytes received so far on each side of the link: {namespace: bytes}."""
        out = netns("stats", self.prefix).stdout.split("\n")
        return {line.split()[0]: int(line.split()[1]) for line in out if line.strip()}


@contextmanager
def two_hosts(prefix: str):
    """Make the two namespaces (``prefix``: at most 8 characters), yield :class:`Hosts`, and take
    them down afterwards, also after a half-made ``up``. A leftover of the same prefix (a killed
    run) is removed first."""
    netns("down", prefix)
    try:
        r = netns("up", prefix)
        if r.returncode != 0:
            raise RuntimeError(f"scripts/netns.sh up {prefix} failed: {r.stderr.strip()}")
        shore, vessel = r.stdout.strip().split(",")
        yield Hosts(prefix, shore, vessel)
    finally:
        netns("down", prefix)


def dead_pid() -> int:
    """The PID of a process that has just exited (a writer killed before it cleaned up)."""
    import subprocess
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid
