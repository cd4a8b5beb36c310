"""A process policy for real-time runs, and the pieces of a real-time loop (no rclpy here).

The policy (:func:`apply_from_env`, called once by ``csad_common.spin.run`` after the node is
built): each knob is an environment variable, so it reaches every node of a run through ``ros2
run``, ``scripts/run_4corner.sh --realtime``, a launch file or a vessel computer's service file
alike (``CSAD_RT_PRIORITY=50 scripts/run_4corner.sh --realtime``). A node on the wall clock
(real time) gets ``CSAD_RT_GC=freeze`` unless the variable says otherwise, and logs once the
policy it got (:func:`policy_line`); SCHED_FIFO, the affinity and the rest are off unless asked;
a node on simulated time (lockstep) gets nothing unless asked. A knob that is refused (a bad
value) or fails (no permission for SCHED_FIFO, a CPU that does not exist) prints one warning on
stderr naming it and the reason, and the node runs without it: never fatal.

``CSAD_RT_GC``
    ``freeze`` (the real-time default): after start-up, one full collection and
    :func:`gc.freeze`, so the start-up objects (rclpy, the message types, numpy, the node: some
    10^5 objects) leave the collector's generations; a later full collection walks only what
    the run created, and pauses a few hundred microseconds instead of tens of milliseconds
    (measured: benchmarks/bench_gc.py, benchmarks/bench_realtime.py prints the pauses of every
    process). ``off`` or ``default``: Python's collector as it is (the lockstep default).
``CSAD_RT_GC_THRESHOLD``
    the youngest generation's threshold (Python's: 700 allocations); 0 = unchanged.
``CSAD_RT_PRIORITY``
    1..98: every thread of the process under SCHED_FIFO at this priority (threads started later
    inherit it); 0 = the normal scheduler. Needs CAP_SYS_NICE or an rtprio limit (a lab's vessel
    computer: ``@csad - rtprio 98`` in /etc/security/limits.conf); the kernel keeps 5 % of every
    second for other work (``/proc/sys/kernel/sched_rt_runtime_us``).
``CSAD_RT_CPUS``
    CPU affinity of every thread, e.g. ``1`` or ``0,1`` or ``0-3``; empty = any CPU.
``CSAD_RT_SWITCH_INTERVAL_S``
    :func:`sys.setswitchinterval`: the longest a thread waits for the interpreter lock while
    another computes (Python's 0.005 s); 0 = unchanged.
``CSAD_RT_REPORT``
    a directory: at exit the process writes ``gc-<node>-<pid>.json`` there (its collections
    and their pauses, what was applied, the warnings), the evidence of the benchmark.

The rest is the real-time loop's toolkit, used by the plant: :class:`GcMonitor` (every
collection's pause, through :data:`gc.callbacks`), :func:`sleep_until_ns` and
:class:`AbsoluteTicker` (absolute deadlines on CLOCK_MONOTONIC: no drift, no catching up in
bursts), :class:`RunStats` (whole-run percentiles of a timing in constant memory) and
:class:`SampleLedger` (every sample answered in time, answered too late, or lost: counted).
"""
from __future__ import annotations

import atexit
import ctypes
import ctypes.util
import gc
import json
import math
import os
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import asdict, dataclass, replace

from csad_model.config import ConfigError, build, param

#: The environment variable of each field of :class:`RealtimePolicyConfig`.
ENV = {"gc": "CSAD_RT_GC", "gc_threshold": "CSAD_RT_GC_THRESHOLD",
       "priority": "CSAD_RT_PRIORITY", "cpus": "CSAD_RT_CPUS",
       "switch_interval_s": "CSAD_RT_SWITCH_INTERVAL_S", "report_dir": "CSAD_RT_REPORT"}
PREFIX = "[csad realtime]"


def parse_cpus(text: str) -> tuple:
    """``"1"``, ``"0,1"``, ``"0-3,6"`` -> sorted CPU numbers; ``""`` -> ``()`` (any CPU)."""
    out = set()
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        lo, sep, hi = part.partition("-")
        try:
            a, b = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ConfigError(f"cpus: '{part}' is not a CPU number or range (e.g. 1, 0,1, "
                              "0-3)") from None
        if a < 0 or b < a:
            raise ConfigError(f"cpus: bad range '{part}'")
        out.update(range(a, b + 1))
    return tuple(sorted(out))


@dataclass(frozen=True)
class RealtimePolicyConfig:
    """The process policy of a real-time run (environment ``CSAD_RT_*``, see the module)."""

    gc: str = param("default", "garbage collector: default or off (untouched) or freeze (a "
                    "full collection and gc.freeze() once the node is built; what a real-time "
                    "node gets when CSAD_RT_GC is not set)", choices=("default", "off", "freeze"))
    gc_threshold: int = param(0, "threshold of the youngest generation (allocations); 0 = "
                              "Python's", lo=0, hi=10**7)
    priority: int = param(0, "SCHED_FIFO priority of every thread (1..98); 0 = the normal "
                          "scheduler", lo=0, hi=98)
    cpus: str = param("", "CPU affinity of every thread (e.g. 1, 0,1, 0-3); empty = any")
    switch_interval_s: float = param(0.0, "sys.setswitchinterval (s); 0 = Python's 0.005",
                                     lo=0.0, hi=0.1)
    report_dir: str = param("", "directory for the process's report at exit; empty = none")

    def validate(self):
        parse_cpus(self.cpus)

    @property
    def asked(self) -> bool:
        return self != RealtimePolicyConfig()


#: What a real-time node (on the wall clock) gets for a variable that is not set.
REALTIME_DEFAULTS = {"gc": "freeze"}


def config_from_env(env=None, *, realtime: bool = False
                    ) -> tuple[RealtimePolicyConfig, list[str]]:
    """The policy the environment asks for, and a warning per refused variable (that variable
    is left at its default; the others still apply). ``realtime``: the defaults of a node on
    the wall clock (:data:`REALTIME_DEFAULTS`: ``gc`` freeze) for the variables not set (or
    refused); an explicit value wins."""
    env = os.environ if env is None else env
    values, warns = {}, []
    if realtime:
        values.update(REALTIME_DEFAULTS)
    for field, var in ENV.items():
        raw = env.get(var)
        if raw is None or raw.strip() == "":
            continue
        raw = raw.strip()
        value = raw
        if field in ("gc_threshold", "priority"):
            try:
                value = int(raw)
            except ValueError:
                warns.append(f"{var}={raw!r} refused: expected an integer")
                continue
        elif field == "switch_interval_s":
            try:
                value = float(raw)
            except ValueError:
                warns.append(f"{var}={raw!r} refused: expected a number of seconds")
                continue
        try:
            build(RealtimePolicyConfig, {field: value})
        except ConfigError as exc:
            warns.append(f"{var}={raw!r} refused: {exc}")
            continue
        values[field] = value
    return build(RealtimePolicyConfig, values), warns


# ---------------------------------------------------------------- the collector's pauses
class GcMonitor:
    """Every collection of this process, timed through :data:`gc.callbacks`: count, total and
    longest pause per generation, pauses over 1 ms and over 10 ms, the longest few with their
    CLOCK_MONOTONIC time (the same clock in every process of the machine)."""

    WORST = 8

    def __init__(self):
        self.count = [0, 0, 0]
        self.total_ns = [0, 0, 0]
        self.max_ns = [0, 0, 0]
        self.over_1ms = 0
        self.over_10ms = 0
        self.worst: list = []             # (pause_ns, generation, monotonic_ns at its start)
        self._t0 = 0
        self.installed = False
        self.paused = False               # the policy's own collection (gc.freeze) is not
        #                                   the run's: apply() pauses the monitor around it

    def install(self) -> "GcMonitor":
        if not self.installed:
            gc.callbacks.append(self._callback)
            self.installed = True
        return self

    def remove(self) -> None:
        if self.installed:
            gc.callbacks.remove(self._callback)
            self.installed = False

    def _callback(self, phase, info):
        if self.paused:
            return
        if phase == "start":
            self._t0 = time.monotonic_ns()
            return
        t0 = self._t0
        dt = time.monotonic_ns() - t0
        self.record(int(info.get("generation", 2)), dt, t0)

    def record(self, generation: int, pause_ns: int, at_ns: int = 0) -> None:
        g = min(max(generation, 0), 2)
        self.count[g] += 1
        self.total_ns[g] += pause_ns
        self.max_ns[g] = max(self.max_ns[g], pause_ns)
        if pause_ns > 1_000_000:
            self.over_1ms += 1
        if pause_ns > 10_000_000:
            self.over_10ms += 1
        if len(self.worst) < self.WORST or pause_ns > self.worst[-1][0]:
            self.worst.append((pause_ns, g, at_ns))
            self.worst.sort(key=lambda w: -w[0])
            del self.worst[self.WORST:]

    def summary(self) -> dict:
        """Diagnostic values: ``gc_collections`` (per generation 0, 1, 2), ``gc_pause_total_ms``,
        ``gc_pause_max_ms`` (per generation), ``gc_pauses_over_1ms``, ``gc_pauses_over_10ms``."""
        return {"gc_collections": tuple(self.count),
                "gc_pause_total_ms": round(sum(self.total_ns) * 1e-6, 3),
                "gc_pause_max_ms": tuple(round(x * 1e-6, 3) for x in self.max_ns),
                "gc_pauses_over_1ms": self.over_1ms, "gc_pauses_over_10ms": self.over_10ms}


_MONITOR: GcMonitor | None = None


def gc_monitor() -> GcMonitor:
    """The process's collector monitor (installed on first use)."""
    global _MONITOR
    if _MONITOR is None:
        _MONITOR = GcMonitor().install()
    return _MONITOR


# ---------------------------------------------------------------- scheduling
def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def set_fifo(priority: int) -> str | None:
    """Every thread of this process under SCHED_FIFO at ``priority``; None, or why not."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO: not available on this system"
    try:
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(
            os.SCHED_FIFO)
    except OSError as exc:
        return f"SCHED_FIFO: {exc}"
    if not lo <= priority <= hi:
        return f"SCHED_FIFO priority {priority}: expected {lo}..{hi}"
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            return (f"SCHED_FIFO priority {priority} refused by the kernel (no CAP_SYS_NICE "
                    "and no rtprio limit: limits.conf '- rtprio 98', or run under chrt): "
                    "running with the normal scheduler")
        except OSError as exc:
            if exc.errno == 3:            # ESRCH: the thread ended meanwhile
                continue
            return f"SCHED_FIFO priority {priority}: {exc}"
    return None


def set_thread_fifo(priority: int) -> str | None:
    """The calling thread alone under SCHED_FIFO at ``priority``; None, or why not."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO: not available on this system"
    try:
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO,
                              os.sched_param(priority))
    except PermissionError:
        return (f"SCHED_FIFO priority {priority} refused by the kernel (no CAP_SYS_NICE and no "
                "rtprio limit): running with the normal scheduler")
    except OSError as exc:
        return f"SCHED_FIFO priority {priority}: {exc}"
    return None


def set_affinity(cpus: tuple) -> str | None:
    """Every thread of this process on ``cpus``; None, or why not."""
    if not hasattr(os, "sched_setaffinity"):
        return "CPU affinity: not available on this system"
    have = os.cpu_count() or 1
    bad = [c for c in cpus if c >= have]
    if bad:
        return f"CPU affinity {list(cpus)}: no CPU {bad[0]} (this machine has 0..{have - 1})"
    for tid in _threads():
        try:
            os.sched_setaffinity(tid, set(cpus))
        except OSError as exc:
            if exc.errno == 3:
                continue
            return f"CPU affinity {list(cpus)}: {exc}"
    return None


# ---------------------------------------------------------------- the policy
@dataclass
class Applied:
    """What :func:`apply` did: the policy, what took effect, the warnings."""
    config: RealtimePolicyConfig
    done: list
    warnings: list
    name: str = ""
    defaults: tuple = ()     # the fields a real-time node got by default (not set in CSAD_RT_*)


def _warn(msg: str) -> None:
    print(f"{PREFIX} {msg}", file=sys.stderr, flush=True)


def apply(config: RealtimePolicyConfig, *, name: str = "", warnings=None) -> Applied:
    """Apply ``config`` to this process (see the module). Never raises: a knob that fails is
    left out with a warning on stderr."""
    warns = list(warnings or [])
    done: list = []
    try:
        if config.switch_interval_s > 0:
            sys.setswitchinterval(config.switch_interval_s)
            done.append(f"switch interval {config.switch_interval_s:g} s")
        cpus = parse_cpus(config.cpus)
        if cpus:
            why = set_affinity(cpus)
            if why:
                warns.append(why)
            else:
                done.append(f"CPUs {','.join(map(str, cpus))}")
        if config.priority > 0:
            why = set_fifo(config.priority)
            if why:
                warns.append(why)
            else:
                done.append(f"SCHED_FIFO {config.priority}")
        if config.gc_threshold:
            t = gc.get_threshold()
            gc.set_threshold(config.gc_threshold, t[1], t[2])
            done.append(f"gc threshold {config.gc_threshold}")
        if config.gc == "freeze":
            t0 = time.monotonic_ns()
            if _MONITOR is not None:          # installed already (the plant's, at start-up)
                _MONITOR.paused = True
            try:
                gc.collect()
                gc.freeze()
            finally:
                if _MONITOR is not None:
                    _MONITOR.paused = False
            done.append(f"gc.freeze ({gc.get_freeze_count()} objects; the full collection "
                        f"before it took {(time.monotonic_ns() - t0) * 1e-6:.1f} ms)")
        if config.gc == "freeze" or config.gc_threshold or config.report_dir:
            gc_monitor()                  # the run's collections (not the one above)
    except Exception as exc:  # noqa: BLE001 - a policy must never stop a node
        warns.append(f"policy stopped at an error: {type(exc).__name__}: {exc}")
    for w in warns:
        _warn(w)
    out = Applied(config, done, warns, name)
    if config.report_dir:
        atexit.register(write_report, out)
    return out


def simulated_time(node) -> bool:
    """Whether ``node`` (an rclpy node, duck-typed) runs on simulated time: lockstep."""
    if getattr(node, "lockstep", False) is True:
        return True
    try:
        return bool(node.get_parameter("use_sim_time").value)
    except Exception:  # noqa: BLE001 - not a node, or no such parameter
        return False


def apply_from_env(node=None, env=None, *, log=None) -> Applied | None:
    """The policy of ``CSAD_RT_*`` applied to this process (``node``: the process's node, or
    its name). A node (an object) on the wall clock is a real-time node: it gets the
    real-time defaults (:data:`REALTIME_DEFAULTS`) and says once what it got
    (:func:`policy_line`, to ``log``: a callable taking a line, by default the node's logger
    at INFO). Otherwise None when nothing is asked (nothing is touched then). A node on
    simulated time (lockstep: CPU-bound by design) gets no SCHED_FIFO priority and no
    affinity: under SCHED_FIFO a lockstep graph would take the machine; its collector policy
    applies (what is asked: no default)."""
    is_node = node is not None and not isinstance(node, str)
    realtime = is_node and not simulated_time(node)
    try:
        config, warns = config_from_env(env, realtime=realtime)
    except Exception as exc:  # noqa: BLE001
        _warn(f"policy not applied: {exc}")
        return None
    if not realtime and not config.asked and not warns:
        return None
    name = node if isinstance(node, str) or node is None else node.get_name()
    if (config.priority or config.cpus) and is_node and not realtime:
        warns.append("lockstep (simulated time): CSAD_RT_PRIORITY and CSAD_RT_CPUS are for "
                     "real-time runs; not applied")
        config = replace(config, priority=0, cpus="")
    out = apply(config, name=name or "", warnings=warns)
    if realtime:
        env = os.environ if env is None else env
        out.defaults = tuple(f for f in REALTIME_DEFAULTS if not (env.get(ENV[f]) or "").strip()
                             or any(w.startswith(ENV[f] + "=") for w in warns))
        line = policy_line(out)
        try:
            (log or node.get_logger().info)(line)
        except Exception:  # noqa: BLE001 - a node without a logger
            _warn(line)
    return out


def policy_line(applied: Applied) -> str:
    """One line: the scheduler, the collector and the rest a process got (not what was asked:
    a refused SCHED_FIFO reads 'normal scheduler')."""
    c = applied.config
    done = " ".join(applied.done)
    if c.priority and f"SCHED_FIFO {c.priority}" in applied.done:
        sched = f"SCHED_FIFO {c.priority} (CSAD_RT_PRIORITY)"
    elif c.priority:
        sched = f"normal scheduler (SCHED_FIFO {c.priority} asked and refused: see the warning)"
    else:
        sched = "normal scheduler (SCHED_FIFO is opt-in: CSAD_RT_PRIORITY)"
    if c.gc == "freeze" and "gc.freeze" in done:
        coll = "gc.freeze after start-up" + (" (the real-time default; CSAD_RT_GC=off for "
                                             "none)" if "gc" in applied.defaults else "")
    elif c.gc == "freeze":
        coll = "gc.freeze asked, not done (see the warning)"
    else:
        coll = f"Python's collector untouched (CSAD_RT_GC={c.gc})"
    parts = [sched, coll]
    rest = [d for d in applied.done if not d.startswith(("SCHED_FIFO", "gc.freeze"))]
    parts += rest
    return (f"real-time process policy: {'; '.join(parts)}"
            + (f"; {len(applied.warnings)} warning(s) on stderr" if applied.warnings else ""))


def write_report(applied: Applied, path: str | None = None) -> str | None:
    """The process's report (JSON): the policy, what took effect, the warnings, the collector's
    pauses. Returns the file written, or None."""
    d = applied.config.report_dir
    if not d and path is None:
        return None
    mon = _MONITOR
    rep = {"name": applied.name, "pid": os.getpid(), "policy": asdict(applied.config),
           "applied": applied.done, "warnings": applied.warnings,
           "gc": mon.summary() if mon else None,
           "gc_worst": [{"pause_ms": round(p * 1e-6, 3), "generation": g,
                         "monotonic_s": round(t * 1e-9, 6)} for p, g, t in mon.worst]
           if mon else [], "gc_frozen": gc.get_freeze_count()}
    try:
        path = path or os.path.join(d, f"gc-{applied.name or 'node'}-{os.getpid()}.json")
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as fh:
            json.dump(rep, fh, indent=1)
        return path
    except OSError as exc:
        _warn(f"report not written: {exc}")
        return None


# ---------------------------------------------------------------- absolute deadlines
class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


CLOCK_MONOTONIC = getattr(time, "CLOCK_MONOTONIC", 1)
TIMER_ABSTIME = 1


def _load_nanosleep():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        f = libc.clock_nanosleep
        f.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec),
                      ctypes.POINTER(_Timespec)]
        f.restype = ctypes.c_int
        return f
    except (OSError, AttributeError):
        return None


_NANOSLEEP = _load_nanosleep()


def sleep_until_ns(deadline_ns: int) -> None:
    """Sleep until CLOCK_MONOTONIC (``time.monotonic_ns``) reads ``deadline_ns``: an absolute
    wait (``clock_nanosleep(TIMER_ABSTIME)``, the interpreter lock released), so the time spent
    before the call does not shift the wake-up; a relative ``time.sleep`` where libc lacks it."""
    if _NANOSLEEP is not None:
        ts = _Timespec(deadline_ns // 1_000_000_000, deadline_ns % 1_000_000_000)
        while _NANOSLEEP(CLOCK_MONOTONIC, TIMER_ABSTIME, ctypes.byref(ts), None) == 4:
            pass                          # EINTR: a signal; sleep on to the same deadline
        return
    d = deadline_ns - time.monotonic_ns()
    if d > 0:
        time.sleep(d * 1e-9)


PR_SET_TIMERSLACK = 29


def set_timer_slack_ns(slack_ns: int) -> bool:
    """``prctl(PR_SET_TIMERSLACK)`` for the calling thread: how much later than asked the
    kernel may end its sleeps (50 us by default for normal threads); whether it was set."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(int(slack_ns)), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


@dataclass(frozen=True)
class Tick:
    k: int                # the tick's number on the grid t0 + k period
    deadline_ns: int      # when it was due (CLOCK_MONOTONIC)
    woke_ns: int          # when the loop woke for it
    skipped: int          # deadlines missed since the previous tick (not made up for)

    @property
    def late_ns(self) -> int:
        return self.woke_ns - self.deadline_ns


class AbsoluteTicker:
    """Ticks on the grid ``start_ns + k period_ns`` of CLOCK_MONOTONIC: each wait sleeps to the
    next deadline of the grid, so the work of a tick and a late wake-up do not shift the next
    one (no drift). A loop that wakes a period or more late skips the deadlines it missed
    (counted in ``skipped``) instead of running them back to back."""

    def __init__(self, period_ns: int, *, start_ns: int | None = None, now=time.monotonic_ns,
                 sleep_until=sleep_until_ns):
        if period_ns <= 0:
            raise ValueError(f"period {period_ns} ns: expected > 0")
        self.period_ns = int(period_ns)
        self._now = now
        self._sleep_until = sleep_until
        self.start_ns = now() if start_ns is None else int(start_ns)
        self.k = -1
        self.skipped = 0

    def wait(self) -> Tick:
        k = self.k + 1
        deadline = self.start_ns + k * self.period_ns
        if self._now() < deadline:
            self._sleep_until(deadline)
        woke = self._now()
        behind = (woke - deadline) // self.period_ns   # whole periods missed
        skipped = 0
        if behind > 0:
            skipped = int(behind)
            k += skipped
            deadline += skipped * self.period_ns
            self.skipped += skipped
        self.k = k
        return Tick(k, deadline, woke, skipped)


# ---------------------------------------------------------------- whole-run statistics
class RunStats:
    """A timing (s) over a whole run in constant memory: count, mean, standard deviation and
    maximum exact; percentiles from a histogram of bins ``rel`` wide (relative: 1 % by
    default) between ``lo_s`` and ``hi_s``, reported as the upper edge of the bin (never
    below the true percentile by more than the bin's width, never above the maximum)."""

    def __init__(self, lo_s: float = 1e-6, hi_s: float = 1e3, rel: float = 0.01,
                 thresholds_s: tuple = ()):
        self.lo, self.hi = float(lo_s), float(hi_s)
        self._lg = math.log1p(rel)
        self.nbins = int(math.ceil(math.log(self.hi / self.lo) / self._lg)) + 2
        self.bins = [0] * self.nbins
        self.n = 0
        self.mean = 0.0
        self._m2 = 0.0
        self.max = -math.inf
        self.max_at_s: float | None = None
        self.min = math.inf
        self.thresholds = tuple(thresholds_s)
        self.over = [0] * len(self.thresholds)

    def add(self, x: float, at_s: float | None = None) -> None:
        """One value; ``at_s`` (optional): when, kept for the maximum (``max_at_s``)."""
        if not math.isfinite(x):
            return
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self._m2 += d * (x - self.mean)
        if x > self.max:
            self.max = x
            self.max_at_s = at_s
        self.min = min(self.min, x)
        for i, t in enumerate(self.thresholds):
            if x > t:
                self.over[i] += 1
        if x <= self.lo:
            i = 0
        elif x >= self.hi:
            i = self.nbins - 1
        else:
            i = 1 + int(math.log(x / self.lo) / self._lg)
        self.bins[min(i, self.nbins - 1)] += 1

    def _edge(self, i: int) -> float:
        if i == 0:
            return self.lo
        return self.lo * math.exp(i * self._lg)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0-100, nearest rank); NaN when empty."""
        if not self.n:
            return float("nan")
        rank = min(self.n, max(1, math.ceil(q / 100.0 * self.n)))
        acc = 0
        for i, c in enumerate(self.bins):
            acc += c
            if acc >= rank:
                if i == self.nbins - 1:
                    return self.max           # the overflow bin: beyond hi_s
                return min(self._edge(i), self.max)
        return self.max

    def std(self) -> float:
        return math.sqrt(self._m2 / (self.n - 1)) if self.n > 1 else float("nan")

    def summary_ms(self, prefix: str) -> dict:
        """``{prefix}_p50_ms``, ``_p99_ms``, ``_p999_ms``, ``_max_ms``, ``_std_ms``, ``_n`` and
        ``_over_<t>ms`` per threshold; empty before the first value."""
        if not self.n:
            return {}
        out = {f"{prefix}_p50_ms": 1e3 * self.percentile(50.0),
               f"{prefix}_p99_ms": 1e3 * self.percentile(99.0),
               f"{prefix}_p999_ms": 1e3 * self.percentile(99.9),
               f"{prefix}_max_ms": 1e3 * self.max,
               f"{prefix}_std_ms": 1e3 * self.std() if self.n > 1 else 0.0,
               f"{prefix}_n": self.n}
        for t, c in zip(self.thresholds, self.over):
            out[f"{prefix}_over_{1e3 * t:g}ms"] = c
        if self.max_at_s is not None:
            out[f"{prefix}_max_at_s"] = round(self.max_at_s, 3)
        return out


    def merged(self, other: "RunStats") -> "RunStats":
        """The statistics of both (same bins): counts and histograms added, the moments
        combined (Chan et al.)."""
        out = RunStats.__new__(RunStats)
        out.__dict__.update(self.__dict__)
        out.bins = [a + b for a, b in zip(self.bins, other.bins)]
        out.over = [a + b for a, b in zip(self.over, other.over)]
        n = self.n + other.n
        out.n = n
        if n:
            d = other.mean - self.mean
            out.mean = self.mean + d * other.n / n
            out._m2 = self._m2 + other._m2 + d * d * self.n * other.n / n
        out.max = max(self.max, other.max)
        out.max_at_s = self.max_at_s if self.max >= other.max else other.max_at_s
        out.min = min(self.min, other.min)
        return out


class WindowStats:
    """A timing over the recent values in constant time per report: the values of the window
    being filled and of the last full one (``n`` values each: between ``n`` and ``2 n`` in
    all), as :class:`RunStats` histograms. ``summary_ms`` gives p50, p99, max, std and n (all
    values ever) with no sort of the window per report (the sorted window it replaced, the
    former ``csad_common.stats.RollingStats`` removed in 8adb7cb, sorted 6000 values three
    times per report: about 6 ms with the interpreter lock held, measured)."""

    def __init__(self, n: int = 6000, **kw):
        self.n_window = int(n)
        self._kw = kw
        self.cur = RunStats(**kw)
        self.prev: RunStats | None = None
        self.count = 0

    def add(self, x: float) -> None:
        if not math.isfinite(x):
            return
        self.cur.add(x)
        self.count += 1
        if self.cur.n >= self.n_window:
            self.prev, self.cur = self.cur, RunStats(**self._kw)

    def summary_ms(self, prefix: str) -> dict:
        s = self.cur if self.prev is None else self.cur.merged(self.prev)
        if not s.n:
            return {}
        return {f"{prefix}_p50_ms": 1e3 * s.percentile(50.0),
                f"{prefix}_p99_ms": 1e3 * s.percentile(99.0),
                f"{prefix}_max_ms": 1e3 * s.max,
                f"{prefix}_std_ms": 1e3 * s.std() if s.n > 1 else 0.0,
                f"{prefix}_n": self.count}


# ---------------------------------------------------------------- every sample accounted for
FRESH = "fresh"        # answers a sample in time: apply it
STALE = "stale"        # older than the age limit: never applied
OTHER = "other"        # a force that answers no sample the ledger holds (a watchdog's, a
#                        second answer): applied when it is fresh


class SampleLedger:
    """The samples a real-time plant published and what became of each: answered in time
    (``answered``), or not answered within ``max_age_ns`` (``lost``; a late answer to it is
    refused as ``stale``). ``published = answered + lost + pending`` at every moment.

    Clocks are integer nanoseconds of the plant's clock; a force's stamp is the stamp of the
    sample it answers (docs/CONTRACT.md)."""

    def __init__(self, max_age_ns: int, capacity: int = 100_000):
        self.max_age_ns = int(max_age_ns)
        self.capacity = int(capacity)
        self.pending: OrderedDict = OrderedDict()
        self.published = self.answered = self.lost = self.stale = self.other = 0
        self.stale_max_age_ns = 0
        self.expired_ns = None       # the newest stamp counted lost: an answer to it is stale

    def publish(self, stamp_ns: int) -> None:
        stamp_ns = int(stamp_ns)
        if stamp_ns in self.pending:
            # the same stamp again (the clock repeated or stepped back): the earlier sample
            # can no longer be told from this one; it counts as lost, so the sum holds
            self.lost += 1
        self.pending[stamp_ns] = True
        self.published += 1
        while len(self.pending) > self.capacity:
            stamp, _ = self.pending.popitem(last=False)
            self.expired_ns = stamp if self.expired_ns is None else max(self.expired_ns, stamp)
            self.lost += 1

    def expire(self, now_ns: int) -> int:
        """Samples older than the limit and still unanswered become ``lost``; how many now."""
        n = 0
        while self.pending:
            stamp = next(iter(self.pending))
            if now_ns - stamp <= self.max_age_ns:
                break
            self.pending.popitem(last=False)
            self.expired_ns = stamp if self.expired_ns is None else max(self.expired_ns, stamp)
            n += 1
        self.lost += n
        return n

    def answer(self, stamp_ns: int, now_ns: int) -> str:
        """The verdict on a force stamped ``stamp_ns`` arriving at ``now_ns``: STALE (older than
        the limit: refuse it), FRESH (the answer to a pending sample) or OTHER (fresh, but no
        pending sample has this stamp)."""
        age = now_ns - stamp_ns
        stamp_ns = int(stamp_ns)
        # a sample already counted lost is stale whatever the clock read when its answer came
        # (the loop thread may expire it between the answer's arrival and this verdict)
        expired = (self.expired_ns is not None and stamp_ns <= self.expired_ns
                   and stamp_ns not in self.pending)
        if age > self.max_age_ns or expired:
            self.stale += 1
            self.stale_max_age_ns = max(self.stale_max_age_ns, age)
            return STALE
        if self.pending.pop(int(stamp_ns), None) is not None:
            self.answered += 1
            return FRESH
        self.other += 1
        return OTHER

    def summary(self) -> dict:
        return {"samples_published": self.published, "samples_answered": self.answered,
                "samples_lost": self.lost, "samples_pending": len(self.pending),
                "forces_stale_refused": self.stale, "forces_other": self.other,
                "stale_max_age_ms": round(self.stale_max_age_ns * 1e-6, 3)}


class LoopThread:
    """``step(tick)`` on an :class:`AbsoluteTicker` in a daemon thread until :meth:`stop`. An
    exception in ``step`` ends the loop and is kept in ``error`` (``on_error`` is called)."""

    def __init__(self, period_ns: int, step, *, name: str = "csad-rt-loop", on_error=None):
        self.ticker = AbsoluteTicker(period_ns)
        self._step = step
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._on_error = on_error
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> "LoopThread":
        self.thread.start()
        return self

    def _run(self):
        set_timer_slack_ns(1)           # wake at the deadline, not up to 50 us after it
        while not self._stop.is_set():
            tick = self.ticker.wait()
            if self._stop.is_set():
                break
            try:
                self._step(tick)
            except BaseException as exc:  # noqa: BLE001 - reported, the loop ends
                self.error = exc
                if self._on_error is not None:
                    try:
                        self._on_error(exc)
                    except Exception:  # noqa: BLE001
                        pass
                return

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self.thread.is_alive() and threading.current_thread() is not self.thread:
            self.thread.join(timeout_s)

    @property
    def running(self) -> bool:
        return self.thread.is_alive() and not self._stop.is_set()
