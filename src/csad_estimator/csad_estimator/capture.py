"""The capture rate behind a sample-and-hold pose stream, learned from the stream itself.

No rclpy. Qualisys captures at f_c (20 Hz in the thesis' lab 1, about 50 Hz in the 2017 logs, 100
or 200 Hz when reconfigured) and the vessel computer publishes at f_s = 100 Hz, so every capture
is held for f_s / f_c samples: a *hold* is the time from one new value to the next. The learner
keeps the durations of the last ``window`` holds, in samples of the publication rate (a histogram
of run lengths), and reads the rate off them:

- the median hold length m is about the capture period, robust to freezes (a freeze is a hold
  of several capture periods, rare against the normal ones) and to single-sample jumps (a
  jumped capture is held as long as any other);
- the capture period is the mean of the holds between m / 2 and 1.5 m + 1 samples: a capture
  period that is not a whole number of samples alternates between two lengths (30 Hz: 3, 3,
  4), and timing jitter moves a capture by a sample (the 2017 logs at 50 Hz hold 2 samples,
  at times 1 and then 3); f_c = f_s / that mean;
- holds that span a gap in the stream (a drop-out: no message for more than ``gap_samples``,
  1.5, samples) or that last longer than ``max_hold`` (``MAX_HOLD``, 50) samples say nothing
  about the rate and are left out; a stream
  that never changes (noise-free data of a ship at rest) gives no evidence, and the rate stays
  unknown;
- the rate is known once ``min_holds`` holds are in the window and the counted ones are at least
  half of it. Every sample new (holds of 1) means f_c >= f_s: reported as f_s.

A change of capture rate (Qualisys reconfigured) moves the median once the new hold length fills
half the window: after about ``window / 2`` holds of the new rate (``follow_holds``;
with the default window of 48, 24 holds: 1.2 s at 20 Hz, 0.5 s at 50 Hz, 0.24 s at 100 Hz).
"""
from __future__ import annotations

import math
from collections import deque

#: A hold longer than this many samples is not a capture period (a freeze, a ship at rest);
#: the default of EstimatorConfig.capture_max_hold_samples.
MAX_HOLD = 50


class CaptureRateLearner:
    """Online capture-rate estimate from the times at which the stream's value changes.

    Call :meth:`observe` for every sample (its stamp ``t_s`` and whether its value differs from
    the previous sample's); :attr:`rate_hz` is the learned rate or None while unknown.
    """

    def __init__(self, rate_hz: float = 100.0, *, window: int = 48, min_holds: int = 12,
                 max_hold: int = MAX_HOLD, gap_samples: float = 1.5,
                 change_fraction: float = 0.1):
        self.fs = float(rate_hz)
        self.window = int(window)
        self.min_holds = int(min_holds)
        self.max_hold = int(max_hold)           # longer holds are not a capture period
        self.gap_samples = float(gap_samples)   # no message for longer: a gap in the stream
        self.change_fraction = float(change_fraction)  # the learned rate moves beyond this
        self.holds: deque = deque(maxlen=self.window)
        self.counts: dict[int, int] = {}
        self._last_rate: float | None = None  # _evaluate() of the histogram as it is now
        self._evaluated = False
        self.total_holds = 0
        self.all_counts: dict[int, int] = {}  # every hold of the stream (longer: max_hold + 1)
        self.rate_hz: float | None = None
        self.changes = 0                      # times the learned rate moved (after known)
        self._t_change: float | None = None   # stamp of the last new value
        self._t_prev: float | None = None     # stamp of the last sample
        self._gap = False                     # the current hold spans a gap in the stream

    @property
    def follow_holds(self) -> int:
        """Holds of a new rate after which the learned rate has moved to it."""
        return self.window // 2

    def restart(self):
        """The stream restarts (a clock jump): forget the timing, keep what was learned."""
        self._t_change = self._t_prev = None
        self._gap = False

    def observe(self, t_s: float, changed: bool) -> bool:
        """One sample; True when the learned rate changed (became known or moved)."""
        prev = self._t_prev
        self._t_prev = t_s
        if prev is not None and (t_s - prev) * self.fs > self.gap_samples:
            self._gap = True
        if not changed:
            return False
        moved = False
        if self._t_change is not None and not self._gap:
            n = int(round((t_s - self._t_change) * self.fs))
            k = min(n, self.max_hold + 1)
            self.all_counts[k] = self.all_counts.get(k, 0) + 1
            if 1 <= n <= self.max_hold:
                moved = self._add(n)
        self._t_change = t_s
        self._gap = False
        return moved

    def _add(self, n: int) -> bool:
        h, c = self.holds, self.counts
        old = None
        if len(h) == h.maxlen:
            old = h[0]
            c[old] -= 1
            if not c[old]:
                del c[old]
        h.append(n)
        c[n] = c.get(n, 0) + 1
        self.total_holds += 1
        if old == n and self._evaluated:
            # a full window that lost a hold of the length it gained: the histogram is the
            # one evaluated last time (the common case: every hold of a steady stream alike)
            new = self._last_rate
        else:
            new = self._last_rate = self._evaluate()
            self._evaluated = True
        if new is None:
            return False
        if self.rate_hz is None or abs(new - self.rate_hz) > self.change_fraction * self.rate_hz:
            if self.rate_hz is not None:
                self.changes += 1
            self.rate_hz = new
            return True
        return False

    def _evaluate(self) -> float | None:
        if len(self.holds) < self.min_holds:
            return None
        return rate_of(self.counts, self.fs)

    @property
    def stream_rate_hz(self) -> float | None:
        """The rate read off every hold of the stream so far (the replay's summary)."""
        c = {k: v for k, v in self.all_counts.items() if k <= self.max_hold}
        if sum(c.values()) < self.min_holds:
            return None
        return rate_of(c, self.fs)

    def histogram(self) -> dict[int, int]:
        """Hold lengths (samples) -> how many of the last ``window`` holds had that length."""
        return dict(sorted(self.counts.items()))

    def evidence(self, whole: bool = True) -> str:
        """One line: the histogram of hold lengths (of the whole stream, or of the window
        behind the learned rate)."""
        counts = self.all_counts if whole else self.counts
        if not counts:
            return "no holds seen (the stream never changed value)"
        hist = ", ".join((f">{self.max_hold}" if k > self.max_hold else str(k)) + f": {v}"
                         for k, v in sorted(counts.items()))
        what = "the whole stream" if whole else f"the last {len(self.holds)} holds"
        return f"hold lengths in samples at {self.fs:g} Hz over {what}: {hist}"


def rate_of(counts: dict, fs_hz: float) -> float | None:
    """The capture rate from a histogram of hold lengths (samples -> count): the mean of the
    holds between m / 2 and 1.5 m + 1 samples, m the median; None when those are fewer than
    half of all holds."""
    n_all = sum(counts.values())
    if not n_all:
        return None
    half, acc, med = n_all / 2.0, 0, 1
    for k in sorted(counts):
        acc += counts[k]
        if acc >= half:
            med = k
            break
    lo, hi = max(1, math.ceil(med / 2.0)), math.floor(1.5 * med) + 1
    num = den = 0
    for k, ck in counts.items():
        if lo <= k <= hi:
            num += k * ck
            den += ck
    if 2 * den < n_all:
        return None
    return fs_hz * den / num
