"""The recorder's time axis (pure: no rclpy, every time an ``int`` of nanoseconds passed in).

A bag message has a *log time* (the MCAP ``log_time``, what a player orders and paces by, what
``csad_metrics.runlog`` gives the metrics join as its clock). In real time (wall clock) it is
the receive time, as it always was. In lockstep the plant publishes ``/clock`` only every
``node.clock_period_s`` (0.1 s simulated by default, docs/LOCKSTEP.md) while every data message
carries the stamp of its sample, so the receive time on the simulated clock would be a 10 Hz
staircase. :class:`LogClock` keeps the axis at the samples' resolution:

- ``clock``: the recorder's simulated time at receipt (rclpy's time source: the newest
  ``/clock`` delivered, best effort, depth 1), the former log time. Not the newest ``/clock``
  *recorded*: a lagging recorder drains its subscriptions' queues in no common order, so its
  recorded ``/clock`` may be seconds behind the data it writes next (seen in a lab2 run);
- a message whose first field is a header stamp (or a ``builtin_interfaces/Time``) stamped in
  ``[clock, clock + window]`` is logged at its stamp; any other (unstamped, stamped before the
  clock: late, or further ahead than ``window``) at ``clock``;
- per topic the log time never goes backwards (a topic with several publishers, e.g.
  ``/diagnostics``, whose stamps interleave): it is at least the topic's previous log time;
- a ``/clock`` that goes backwards (a plant reset to t = 0) starts the axis again (the topics'
  previous log times are forgotten), as the receive time did.

``window`` defaults to the graph's stamp tolerance (``csad_common.stamps.DEFAULT_MAX_FUTURE_S``,
0.5 s): a message is logged ahead of the clock only within the tolerance every node accepts,
so the metrics join run on a bag (log time as its clock) refuses the same future stamps as on
the recorder's clock (with one corner: a topic that had a message logged ahead of the clock
and then one stamped more than ``window`` ahead before the next ``/clock`` gets that earlier
log time, not the clock). ``window = 0`` logs everything at the newest ``/clock`` (the former
rule, at the clock's resolution).

The recorder's ``/recorder/progress`` (the plant's back-pressure) stays the newest ``/clock`` it
has *recorded*: what it has written, not what it has heard.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from csad_common import cdr
from csad_model.timebase import join_ns

#: The first field types whose CDR value is a time at the start of the message.
STAMP_FIRST = ("std_msgs/Header", "builtin_interfaces/Time")


def stamped_type(first_field_type: str) -> bool:
    """Whether a message type whose first field has this type (``get_fields_and_field_types``
    order, e.g. ``std_msgs/Header``) starts with a stamp."""
    return first_field_type in STAMP_FIRST


def cdr_stamp_ns(data: bytes) -> int | None:
    """The time at the start of a serialized message (after the 4-byte CDR encapsulation:
    ``int32 sec, uint32 nanosec``, the header's stamp), in ns; None for a message too short."""
    try:
        return join_ns(*cdr.clock(data))    # a Clock is that leading builtin_interfaces/Time
    except cdr.CdrError:
        return None


@dataclass
class LogClock:
    """The log time of each recorded message (see the module). ``window_ns``: how far ahead of
    the newest ``/clock`` a stamp still sets its log time (0: never)."""

    window_ns: int
    clock_ns: int | None = None
    _last: dict = field(default_factory=dict)       # topic -> its newest log time

    def __post_init__(self):
        if self.window_ns < 0:
            raise ValueError(f"log time window {self.window_ns} ns: must not be negative")

    def on_clock(self, clock_ns: int):
        """The recorder's simulated time (the newest ``/clock`` it heard): the base."""
        clock_ns = int(clock_ns)
        if self.clock_ns is not None and clock_ns < self.clock_ns:
            self._last.clear()                      # a reset: the axis starts again
        self.clock_ns = clock_ns

    def log_time(self, topic: str, stamp_ns: int | None, receive_ns: int) -> int:
        """The log time of a message of ``topic`` stamped ``stamp_ns`` (None: unstamped)
        received at ``receive_ns`` (the recorder's clock: wall time in real time). Without a
        clock (real time, or before the first ``/clock``) it is the receive time."""
        c = self.clock_ns
        if c is None:
            return int(receive_ns)
        t = stamp_ns if stamp_ns is not None and c <= stamp_ns <= c + self.window_ns else c
        prev = self._last.get(topic)
        if prev is not None and prev > t:
            t = prev
        self._last[topic] = t
        return t


__all__ = ["LogClock", "STAMP_FIRST", "cdr_stamp_ns", "stamped_type"]
