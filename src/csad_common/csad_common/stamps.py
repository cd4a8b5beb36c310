"""The one stamp policy of the graph (pure Python, no rclpy): integer nanoseconds in, a verdict out.

Every node that takes a stamped input checks it against its own clock with :func:`check_stamp`
before the stamp can change any state (the latest answered stamp, a join, a filter):

- ``future``: the stamp is more than ``max_future_ns`` ahead of the node's clock. A sample from
  the future would otherwise become "the latest" and make every true sample after it look old
  (a 10 s future stamp stopped control for 10 s). Refused and counted.
- ``old``: the stamp is more than ``max_age_ns`` behind the node's clock (real-time mode: a
  sample that waited in a queue is no longer worth acting on). Refused and counted.
- ``None``: accepted.

While the clock is unknown (``now_ns <= 0``: simulated time before the first ``/clock``) no
verdict can be given and the stamp is accepted; in lockstep the plant's stamp *is* the clock.

:func:`age_s` is the age of a stamp on the node's clock; a negative age (a stamp ahead of the
clock) is returned as ``math.inf`` so that a watchdog treats it as stale, never as fresh.
"""
from __future__ import annotations

import math

from csad_model.timebase import NS_PER_S, ns_to_s, s_to_ns  # noqa: F401 (the one conversion)

#: Default tolerance for a stamp ahead of the node's clock (documented in docs/CONTRACT.md).
#: It covers the delivery order of a pose and the ``/clock`` of the same lockstep step and the
#: clock offset of two hosts synchronised by NTP/PTP.
DEFAULT_MAX_FUTURE_S = 0.5

FUTURE = "future"
OLD = "old"


def check_stamp(stamp_ns: int, now_ns: int, *, max_future_ns: int,
                max_age_ns: int | None = None) -> str | None:
    """The verdict on a stamp: ``"future"``, ``"old"`` or ``None`` (accepted). See the module."""
    if now_ns <= 0:
        return None
    if stamp_ns - now_ns > max_future_ns:
        return FUTURE
    if max_age_ns is not None and now_ns - stamp_ns > max_age_ns:
        return OLD
    return None


def age_s(now_ns: int, stamp_ns: int, *, max_future_ns: int = 0) -> float:
    """Age of ``stamp_ns`` on the clock ``now_ns`` in seconds; a stamp more than
    ``max_future_ns`` ahead of the clock is infinitely old (stale), not fresh."""
    d = now_ns - stamp_ns
    if d < -max_future_ns:
        return math.inf
    return ns_to_s(max(d, 0))
