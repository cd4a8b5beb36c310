"""Helpers for the in-process ROS tests (one copy: every node test imports these)."""
from __future__ import annotations

import time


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
