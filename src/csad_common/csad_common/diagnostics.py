"""/diagnostics helpers: one DiagnosticStatus per node, values as key/value strings."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def status(name: str, level, message: str, values: dict, hardware_id: str = "csad") \
        -> DiagnosticStatus:
    s = DiagnosticStatus()
    s.level = level
    s.name = name
    s.message = message
    s.hardware_id = hardware_id
    s.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    return s


def array(stamp, *statuses) -> DiagnosticArray:
    a = DiagnosticArray()
    a.header.stamp = stamp
    a.status = list(statuses)
    return a


def values_of(s: DiagnosticStatus) -> dict:
    return {kv.key: kv.value for kv in s.values}
