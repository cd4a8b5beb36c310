"""The plant's lockstep protocol as pure state machines (docs/LOCKSTEP.md): no rclpy, no clock.

Every time is an ``int`` of nanoseconds passed in by the caller (the node passes
``time.monotonic_ns()`` for wall-clock deadlines and the sample time ``k * dt_ns`` for stamps);
every decision comes back as a value: how long to spin the executor before asking again
(``int`` ns, ``0`` = spin once without blocking) or ``None`` = stop waiting. So the node is a
loop of "ask, spin, ask", and each rule lives here once, with its test in tests/plant.

Three machines and two small rules:

- :class:`StartBarrier`: before step 0, wait for an answerer, the recorder's subscriptions, the
  ready announcements and the plant's own links, all under one deadline, then settle.
- :class:`SampleHandshake`: per sample, which incoming command is *the* answer, which is late
  (taken only when it is the newest command) and how long to wait for the answer.
- :class:`RecorderWindow`: the recorder back-pressure (wait while the recorder is more than a
  window behind, give up after a wall-time limit).
- :func:`timeout_logged` (which timeouts are logged) and :func:`progress_due` (the periodic
  progress line).
- :func:`clock_due`: which samples publish ``/clock`` (``node.clock_period_s``), and
  :func:`recorder_window_ns`: the back-pressure window such a clock allows.
"""
from __future__ import annotations

from dataclasses import dataclass

#: How long one executor spin may block while the barrier waits (ns): short, so a condition that
#: becomes true is seen within 20 ms (a responsiveness choice, no effect on any number of a run).
BARRIER_SPIN_NS = 20_000_000
#: The longest single spin while a sample waits for its answer (ns): the loop re-checks its
#: deadline (and ``rclpy.ok()``) at least this often.
ANSWER_SPIN_NS = 100_000_000
#: One spin while the recorder is behind (ns).
RECORDER_SPIN_NS = 50_000_000
#: The timeouts (1st, 10th, ...) that are logged; all are counted and on /diagnostics.
LOGGED_TIMEOUTS = (1, 10, 100, 1000)

# ---------------------------------------------------------------------- the start barrier
#: The barrier's states, in order (docs/LOCKSTEP.md, "Start barrier").
ANSWERER = "answerer"                  # a command publisher and a subscriber of the samples
RECORDER = "recorder"                  # decision: is a recorder on the graph?
RECORDER_TOPICS = "recorder_topics"    # its list of recorded topics has arrived
RECORDED = "recorded"                  # it subscribes every recorded topic that has a publisher
READY = "ready"                        # the awaited nodes announced, the plant's links matched
SETTLE = "settle"                      # a fixed moment for links the plant cannot see
DONE = "done"
BARRIER_STATES = (ANSWERER, RECORDER, RECORDER_TOPICS, RECORDED, READY, SETTLE, DONE)
#: The states that wait for their condition until the common deadline.
_WAITING = (ANSWERER, RECORDER_TOPICS, RECORDED, READY)


@dataclass
class StartBarrier:
    """The start barrier of a lockstep run (csad_common.ready): one deadline for all waits.

    Use: ``b = StartBarrier.start(now_ns, timeout_ns, settle_ns)``; then repeatedly
    ``spin_ns = b.step(now_ns, met)`` with ``met`` whether the condition of ``b.state`` holds
    now, spinning ``spin_ns`` before the next call, until it returns ``None``. ``outcome`` is
    set when the READY wait ends: ``"ready"`` or ``"timed_out"`` (the node then warns and names
    who is missing). After the deadline every remaining wait fails at once (no condition is
    waited for), the settle still runs.
    """

    deadline_ns: int
    settle_ns: int
    state: str = ANSWERER
    settle_end_ns: int | None = None
    outcome: str | None = None

    @classmethod
    def start(cls, now_ns: int, timeout_ns: int, settle_ns: int) -> "StartBarrier":
        if timeout_ns < 0 or settle_ns < 0:
            raise ValueError(f"barrier timeout ({timeout_ns} ns) and settle ({settle_ns} ns) "
                             "must not be negative")
        return cls(deadline_ns=int(now_ns) + int(timeout_ns), settle_ns=int(settle_ns))

    def _settle(self, now_ns: int, outcome: str) -> int:
        self.outcome = outcome
        self.state = SETTLE
        self.settle_end_ns = now_ns + self.settle_ns
        return 0

    def step(self, now_ns: int, met: bool) -> int | None:
        """Advance with ``met`` (the present state's condition, now); returns the ns to spin
        before the next call (0: call again at once, a new state), or None: passed."""
        s = self.state
        if s == DONE:
            return None
        if s == SETTLE:
            if now_ns < self.settle_end_ns:
                return BARRIER_SPIN_NS
            self.state = DONE
            return None
        if s == RECORDER:
            # no recorder: nothing of it to wait for
            self.state = RECORDER_TOPICS if met else READY
            return 0
        if now_ns >= self.deadline_ns:
            return self._settle(now_ns, "timed_out")
        if not met:
            return BARRIER_SPIN_NS
        if s == READY:
            return self._settle(now_ns, "ready")
        self.state = {ANSWERER: RECORDER, RECORDER_TOPICS: RECORDED, RECORDED: READY}[s]
        return 0


# ---------------------------------------------------------------------- one sample
#: What :meth:`SampleHandshake.offer` decides about an incoming command.
ANSWER = "answer"              # the answer to the awaited sample: apply it, the wait is over
LATE_TAKEN = "late_taken"      # for another sample but the newest command seen: apply it
LATE_IGNORED = "late_ignored"  # for another sample and older than the newest: drop it
REPEAT = "repeat"              # a second answer to the awaited sample: drop it


@dataclass
class SampleHandshake:
    """Per sample k (stamp t_k): publish, wait for the command stamped exactly t_k, go on.

    ``begin(t_ns)`` before the sample is published (from then on a command stamped t_k is the
    answer), ``expect(now_ns, timeout_ns, wait)`` after (``wait``: whether this sample awaits an
    answer at all: a measurement was published, or ``lockstep_wait: every_step``), ``wait(now_ns)``
    in the spin loop, ``end(t_ns)`` before integrating. Commands arrive through
    ``offer(stamp_ns)``. Counts are the caller's; ``timed_out`` says whether this sample's wait
    gave up.
    """

    awaited_ns: int | None = None
    answered: bool = False
    last_cmd_ns: int = -1          # the newest sample a command was taken for (or ended)
    newest_taken_ns: int = -1      # the newest stamp of a command actually applied
    deadline_ns: int | None = None
    timed_out: bool = False
    _expecting: bool = False
    _spun: bool = False

    def reset(self):
        """A plant reset: the run starts again at t = 0, every stamp is new."""
        self.awaited_ns, self.answered, self.last_cmd_ns = None, False, -1
        self.newest_taken_ns = -1
        self.deadline_ns, self.timed_out = None, False

    def begin(self, t_ns: int):
        self.awaited_ns, self.answered, self.timed_out = int(t_ns), False, False
        self.deadline_ns = None

    def expect(self, now_ns: int, timeout_ns: int, wait: bool):
        self._expecting, self._spun = bool(wait), False
        self.deadline_ns = int(now_ns) + int(timeout_ns) if wait else None

    def offer(self, stamp_ns: int) -> str:
        """The decision for a command stamped ``stamp_ns`` (a stamp the stamp policy accepted).

        Between samples (none awaited) a command is taken (LATE_TAKEN) only when it is newer
        than every command applied so far: a late answer to a sample that timed out, arriving
        after a later sample was answered, would put an older force back on the ship. While a
        sample is awaited, a command for another sample is taken only when its stamp is newer
        than every command taken so far and every sample ended.
        """
        aw = self.awaited_ns
        if aw is not None and stamp_ns == aw:
            if self.answered:
                return REPEAT
            self.answered = True
            self.newest_taken_ns = max(self.newest_taken_ns, stamp_ns)
            return ANSWER
        if (aw is None and stamp_ns > self.newest_taken_ns) or (
                aw is not None and stamp_ns > self.last_cmd_ns):
            self.last_cmd_ns = max(self.last_cmd_ns, stamp_ns)
            self.newest_taken_ns = stamp_ns
            return LATE_TAKEN
        return LATE_IGNORED

    def wait(self, now_ns: int) -> int | None:
        """How long to spin before asking again (ns), or None: the wait is over (answered, gave
        up: ``timed_out``, or nothing to wait for after one non-blocking spin)."""
        if not self._expecting:
            if self._spun:
                return None
            self._spun = True
            return 0
        if self.answered or self.timed_out:
            return None
        left = self.deadline_ns - now_ns
        if left <= 0:
            self.timed_out = True
            return None
        return min(left, ANSWER_SPIN_NS)

    def end(self, t_ns: int):
        """The sample is over: a later command for it (or an older one) is late."""
        self.last_cmd_ns = max(self.last_cmd_ns, int(t_ns))
        self.awaited_ns = None
        self._expecting = False


def timeout_logged(n_timeouts: int) -> bool:
    """Whether the n-th timeout is logged (each is counted and reported on /diagnostics)."""
    return n_timeouts in LOGGED_TIMEOUTS


# ---------------------------------------------------------------------- recorder back-pressure
@dataclass
class RecorderWindow:
    """Wait before publishing sample t while a recorder is more than ``window_ns`` (simulated)
    behind, at most ``give_up_ns`` of wall time per sample. ``window_ns == 0``: never wait; no
    progress heard from a recorder: nothing to wait for."""

    window_ns: int
    give_up_ns: int
    deadline_ns: int | None = None
    gave_up: bool = False

    def start(self, now_ns: int):
        self.deadline_ns, self.gave_up = int(now_ns) + self.give_up_ns, False

    def behind(self, t_ns: int, recorder_ns: int | None) -> bool:
        return bool(self.window_ns) and recorder_ns is not None and \
            t_ns - recorder_ns > self.window_ns

    def wait(self, now_ns: int, t_ns: int, recorder_ns: int | None) -> int | None:
        """The ns to spin while the recorder is behind, or None: go on (caught up, no recorder,
        or ``gave_up`` after ``give_up_ns``). Call ``start`` first."""
        if not self.behind(t_ns, recorder_ns):
            return None
        if now_ns >= self.deadline_ns:
            self.gave_up = True
            return None
        return RECORDER_SPIN_NS


# ---------------------------------------------------------------------- small rules
def progress_due(t_ns: int, period_ns: int, dt_ns: int) -> bool:
    """Whether sample t_ns is the first at or after a multiple of ``period_ns`` (t > 0)."""
    return bool(period_ns) and t_ns > 0 and t_ns % period_ns < dt_ns


def clock_due(t_ns: int, last_clock_ns: int | None, period_ns: int, dt_ns: int,
              last_sample: bool = False) -> bool:
    """Whether sample ``t_ns`` publishes ``/clock`` (``node.clock_period_s``, docs/LOCKSTEP.md).

    ``last_clock_ns``: the newest ``/clock`` published since the start or the last reset (None:
    none yet, so this sample, t = 0, publishes). With ``period_ns <= dt_ns`` every sample
    publishes; else the first sample at or after each multiple of ``period_ns`` does, and the
    last sample of the run (``last_sample``: ``node.run_time_s`` ends after it). The clock is
    always a sample time: never ahead of the samples published, never backwards (a sample not
    after ``last_clock_ns`` never publishes; a reset passes None)."""
    if last_clock_ns is None:
        return True
    if t_ns <= last_clock_ns:
        return False
    if period_ns <= dt_ns or last_sample:
        return True
    return t_ns // period_ns > last_clock_ns // period_ns


def recorder_window_ns(window_ns: int, clock_period_ns: int) -> int:
    """The recorder window the plant applies: ``node.max_recorder_lag_s``, at least the clock
    period (a recorder's progress can be as old as the newest ``/clock``: a narrower window
    would wait at every sample between two clocks until ``recorder_wait_max_s``); 0 stays 0
    (never wait)."""
    return max(int(window_ns), int(clock_period_ns)) if window_ns else 0


def samples_in(duration_ns: int, dt_ns: int) -> int:
    """The number of samples of period dt_ns in duration_ns (rounded): 1 s at 100 Hz is 100."""
    return int(round(duration_ns / dt_ns))


__all__ = ["ANSWER", "BARRIER_STATES", "LATE_IGNORED", "LATE_TAKEN", "REPEAT",
           "RecorderWindow", "SampleHandshake", "StartBarrier", "clock_due", "progress_due",
           "recorder_window_ns", "samples_in", "timeout_logged"]
