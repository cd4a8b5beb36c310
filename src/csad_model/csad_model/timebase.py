"""Time at the boundaries: integer nanoseconds, and the one conversion to seconds.

The rule (docs/CONTRACT.md, "Time"): every stamp, clock reading and deadline that crosses a
boundary (a message, a bag, a node's clock, the twin's step counter) is an ``int`` of
nanoseconds. Seconds (``float``) exist only inside a core, and are made from nanoseconds by
:func:`ns_to_s` alone, so that a DDS node and the offline twin compute bit-identical floats from
the same stamp (``sec + nanosec * 1e-9``, exactly what a ``builtin_interfaces/Time`` gives).
"""
from __future__ import annotations

NS_PER_S = 1_000_000_000


def ns_to_s(t_ns: int) -> float:
    """Seconds from integer nanoseconds: ``sec + nanosec * 1e-9`` of the stamp (sec, nanosec)."""
    sec, nsec = divmod(int(t_ns), NS_PER_S)
    return sec + nsec * 1e-9


def s_to_ns(t_s: float) -> int:
    """Integer nanoseconds from seconds (float), rounded to the nearest nanosecond."""
    return int(round(t_s * NS_PER_S))


def split_ns(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp, nanosec in [0, 1e9)."""
    return divmod(int(t_ns), NS_PER_S)


def join_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a stamp (sec, nanosec)."""
    return int(sec) * NS_PER_S + int(nanosec)
