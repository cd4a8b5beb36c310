"""The position-reference checks of the estimator, each in one place with its counter.

No rclpy, no clock. Every check is a small function or class; the counter it increments is
named in its docstring and is a field of :class:`Counters` (the names are those of the
estimator's ``/diagnostics``). The frame (:class:`csad_estimator.core.PoseEstimator`) calls
them in this order for each message:

==================  ======================================  ===============================
check               refuses                                  counter
==================  ======================================  ===============================
:func:`finite`      a non-finite stamp, position, heading    ``refused_nonfinite``
:func:`in_basin`    a position outside the basin             ``refused_implausible``
:class:`Quaternion` a zero/huge or tilted quaternion         ``refused_quaternion``
                    (one merely off unit norm: normalised)   ``quaternion_normalised``
:class:`StampGate`  a duplicate stamp                        ``refused_duplicate_stamp``
                    a stamp older than the last accepted     ``refused_old_stamp``
                    -- (far ahead: taken, a stream resuming  ``resumed_after_gap``
                    after a drop-out; undone when the next   ``refused_stamp_jump``
                    sample shows a single future stamp)
                    (far behind and confirmed: clock back)   ``clock_jumps_back``
:class:`FreezeTest` -- (identical samples: a freeze)         ``freezes``
:class:`JumpTest`   a single-capture jump from the           ``jumps_refused``
                    prediction (persisting: accepted)        ``jumps_accepted``
:class:`Variance`   -- (innovation std above the limit)      ``variance_failures``
:func:`plausible`   the estimator's own state (reset)        ``state_resets``
:class:`Force`      a non-finite applied force (beyond       ``refused_force``
                    max_force: clamped)                      ``force_clamped``
==================  ======================================  ===============================
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .config import EstimatorConfig
from .filters import clamp


@dataclass
class Counters:
    """Everything the estimator counts (its ``/diagnostics`` values, in this order)."""
    samples: int = 0
    refused_nonfinite: int = 0
    refused_implausible: int = 0
    refused_quaternion: int = 0
    quaternion_normalised: int = 0
    refused_force: int = 0
    force_clamped: int = 0
    state_resets: int = 0
    refused_old_stamp: int = 0
    refused_stamp_jump: int = 0
    clock_jumps_back: int = 0
    refused_duplicate_stamp: int = 0
    freezes: int = 0
    jumps_refused: int = 0
    jumps_accepted: int = 0
    silences: int = 0
    variance_failures: int = 0
    lost: int = 0
    resets: int = 0
    resumed_after_gap: int = 0
    dead_reckoning_s: float = 0.0
    max_dnu_per_sample: list = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def as_dict(self):
        return dict(self.__dict__)

    def refused(self) -> int:
        """Samples refused for their content or their stamp (not the jumps: a refused jump is
        answered dead-reckoned, and counted as such)."""
        return (self.refused_nonfinite + self.refused_implausible + self.refused_quaternion
                + self.refused_old_stamp + self.refused_duplicate_stamp
                + self.refused_stamp_jump)


def finite(*values) -> bool:
    """The sum of the values is finite: none is NaN or infinite, and together they do not
    overflow (counter ``refused_nonfinite`` when not)."""
    total = values[0]
    for v in values[1:]:
        total = total + v
    return math.isfinite(total)


def each_finite(*values) -> bool:
    """Every value is finite (a pose message's fields; counter ``refused_nonfinite``)."""
    return all(math.isfinite(v) for v in values)


def in_basin(eta_ned, max_position_m: float) -> bool:
    """|x| and |y| within max_position_m (counter ``refused_implausible`` when not)."""
    return abs(eta_ned[0]) <= max_position_m and abs(eta_ned[1]) <= max_position_m


def plausible(eta, nu, cfg: EstimatorConfig) -> bool:
    """The estimator's own state is one of the model ship's: finite, in the basin with the
    margin ``state_position_factor`` and slower than ``max_speed`` (counter ``state_resets``
    when not: the estimator starts again from the next sample)."""
    if not math.isfinite(eta[0] + eta[1] + eta[2] + nu[0] + nu[1] + nu[2]):
        return False
    lim = cfg.state_position_factor * cfg.max_position_m
    ms = cfg.max_speed
    return (abs(eta[0]) <= lim and abs(eta[1]) <= lim and abs(nu[0]) <= ms[0]
            and abs(nu[1]) <= ms[1] and abs(nu[2]) <= ms[2])


class Quaternion:
    """A pose quaternion: refused (counter ``refused_quaternion``) when its norm is outside
    ``quaternion_norm_range`` or it is tilted beyond ``max_tilt_rad``; normalised when off unit
    norm by more than ``quaternion_normalise_tol`` (counted, ``quaternion_normalised``, when
    by more than ``quaternion_count_tol``)."""

    def __init__(self, config: EstimatorConfig, counters: Counters):
        self.config, self.counters = config, counters

    def check(self, qx, qy, qz, qw):
        """``(q, "")`` with q the unit quaternion, or ``(None, reason)``."""
        cfg, c = self.config, self.counters
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        lo, hi = cfg.quaternion_norm_range
        if not lo <= n <= hi:
            c.refused_quaternion += 1
            return None, f"quaternion norm {n:.3g} outside [{lo:g}, {hi:g}]"
        if abs(n - 1.0) > cfg.quaternion_normalise_tol:
            if abs(n - 1.0) > cfg.quaternion_count_tol:
                c.quaternion_normalised += 1
            qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        if tilt > cfg.max_tilt_rad:
            c.refused_quaternion += 1
            return None, (f"quaternion tilted {math.degrees(tilt):.1f} deg "
                          f"(limit {math.degrees(cfg.max_tilt_rad):.1f})")
        return (qx, qy, qz, qw), ""


#: verdicts of :meth:`StampGate.judge`
ACCEPT, DUPLICATE, OLD, AHEAD, CLOCK_BACK = "accept", "duplicate", "old", "ahead", "clock_back"


class StampGate:
    """The stamps of the stream: duplicate, old, far-ahead stamps and a clock gone back.

    ``t_last`` is the last accepted stamp, ``t_seen`` the last valid time seen (an answered
    refused sample, or a watchdog tick: the node's clock vouches for it).

    A stamp far ahead of both (more than ``max_stamp_jump_s``) is either a stream resuming
    after a drop-out or a single future stamp; only the next sample tells which. The gate says
    AHEAD and the caller takes the sample provisionally (the frame keeps its state from before
    and undoes the sample when the next one continues the old timeline,
    :meth:`csad_estimator.core.PoseEstimator._settle`): the first sample after a drop-out is
    used, a single future stamp is refused (counted ``refused_stamp_jump`` by the frame)."""

    def __init__(self, config: EstimatorConfig, counters: Counters):
        self.config, self.counters = config, counters
        self.t_last: float | None = None
        self.t_seen = -math.inf
        self._back_candidate: float | None = None    # a stamp far behind, not confirmed yet

    def judge(self, t_s: float):
        """``(verdict, reason)``. DUPLICATE (counter ``refused_duplicate_stamp``), OLD
        (``refused_old_stamp``) are refusals; AHEAD (a stamp far ahead of the stream) is taken
        provisionally by the caller (see the class), which then calls :meth:`accept`; CLOCK_BACK
        (``clock_jumps_back``, counted by the caller, which starts again) is a stamp far behind
        the stream confirmed by the next one continuing from it; ACCEPT clears the candidates
        (:meth:`accept` records the stamp)."""
        c, jump = self.counters, self.config.max_stamp_jump_s
        t_last = self.t_last
        if t_last is not None:
            if t_s == t_last:
                c.refused_duplicate_stamp += 1
                return DUPLICATE, "duplicate stamp"
            if t_s < t_last:
                if t_last - t_s > jump:
                    # Far behind the stream: a single bad stamp, or the stream's own clock gone
                    # back (a restarted run; the stream back on its true time after a burst of
                    # future stamps had been confirmed). The next sample tells which: when it
                    # continues from this one, the clock went back and the estimator starts
                    # again from it (the node does the same on its own clock).
                    cand = self._back_candidate
                    if cand is not None and 0.0 < t_s - cand <= jump:
                        return CLOCK_BACK, "clock gone back"
                    self._back_candidate = t_s
                c.refused_old_stamp += 1
                return OLD, "stamp older than the last accepted"
            if t_s - max(t_last, self.t_seen) > jump:
                # a stream resuming after a long drop-out, or a single future stamp (which,
                # kept, would make every true sample after it look old): the caller takes it
                # provisionally
                self._back_candidate = None
                return AHEAD, ""
        self._back_candidate = None
        return ACCEPT, ""

    def accept(self, t_s: float) -> float | None:
        """Record an accepted stamp; the gap (s) since the previous one (None: the first)."""
        gap = None if self.t_last is None else t_s - self.t_last
        self.t_last = t_s
        return gap

    def horizon(self) -> float:
        """The latest time the stream vouches for: the last accepted stamp or a later valid
        time seen (s)."""
        return self.t_seen if self.t_last is None else max(self.t_last, self.t_seen)

    def far_ahead(self, t_s: float) -> bool:
        """``t_s`` is more than ``max_stamp_jump_s`` ahead of :meth:`horizon` (a sample refused
        for its content there is answered provisionally, as a new sample is taken)."""
        return t_s - self.horizon() > self.config.max_stamp_jump_s


class FreezeTest:
    """Identical samples in a row: after ``threshold`` of them (the freeze threshold of the
    capture rate in use) the signal is frozen (counter ``freezes``, by the caller: a freeze is
    declared once per hold, and not in a mode that is already dead-reckoning)."""

    def __init__(self):
        self.run = 0                # identical samples in a row
        self.snapshot = None        # the state before the first repeat

    def repeat(self, snapshot_of) -> int:
        """One more identical sample; ``snapshot_of()`` gives the state at the first repeat.
        Returns the length of the run."""
        self.run += 1
        if self.run == 1:
            self.snapshot = snapshot_of()
        return self.run

    def new_value(self):
        self.run = 0
        self.snapshot = None


class Variance:
    """The variance test on the innovation: an exponential average over ``variance_window``
    samples of the squared position innovation, clipped at jump_m^2 (an outlier of metres must
    not widen the jump threshold so that the next outliers pass); failed while its root is
    above ``variance_limit_m`` (counter ``variance_failures``, once per failure)."""

    def __init__(self, config: EstimatorConfig, counters: Counters):
        self.config, self.counters = config, counters
        self.ema = 0.0
        self.failed = False

    def update(self, d2_m2: float) -> float:
        """Add a squared innovation (m^2); returns the innovation std (m)."""
        cfg = self.config
        self.ema += (min(d2_m2, cfg.jump_m * cfg.jump_m) - self.ema) / cfg.variance_window
        std = math.sqrt(self.ema)
        failed = std > cfg.variance_limit_m
        if failed and not self.failed:
            self.counters.variance_failures += 1
        self.failed = failed
        return std


class JumpTest:
    """The prediction (jump) test: a new sample further than max(jump_m, jump_sigma x the
    innovation std) or jump_rad from the last distinct sample moved by nu^ is refused (counter
    ``jumps_refused``); the same new position ``jump_accept_after`` times in a row is accepted
    (counter ``jumps_accepted``): outliers that disagree with each other start the count
    again."""

    REFUSE, ACCEPT_JUMP, PASS = "refuse", "accept", "pass"

    def __init__(self, config: EstimatorConfig, counters: Counters):
        self.config, self.counters = config, counters
        self.variance = Variance(config, counters)
        self.run = 0
        self._candidate = None

    def judge(self, sample_u, predicted_u) -> str:
        """PASS, REFUSE or ACCEPT_JUMP for ``sample_u`` against ``predicted_u`` (both NED, the
        heading unwrapped)."""
        cfg, c = self.config, self.counters
        ix, iy = sample_u[0] - predicted_u[0], sample_u[1] - predicted_u[1]
        ip = sample_u[2] - predicted_u[2]
        d2 = ix * ix + iy * iy
        std = self.variance.update(d2)
        thr = max(cfg.jump_m, cfg.jump_sigma * std)
        if not (math.sqrt(d2) > thr or abs(ip) > cfg.jump_rad):
            return self.PASS
        # a persisting jump is the same new position again and again
        cand = self._candidate
        if cand is None or self.run == 0 or math.hypot(
                sample_u[0] - cand[0], sample_u[1] - cand[1]) > thr or abs(
                sample_u[2] - cand[2]) > cfg.jump_rad:
            self.run = 0
        self._candidate = sample_u
        self.run += 1
        if self.run >= cfg.jump_accept_after:
            c.jumps_accepted += 1
            return self.ACCEPT_JUMP
        c.jumps_refused += 1
        return self.REFUSE


class Force:
    """The applied force (the observer's input): non-finite refused (counter
    ``refused_force``), beyond ``max_force`` clamped (counter ``force_clamped``)."""

    def __init__(self, config: EstimatorConfig, counters: Counters):
        self.config, self.counters = config, counters

    def check(self, tau_body):
        """The force to use (N, N, N m), or None when refused."""
        t0, t1, t2 = float(tau_body[0]), float(tau_body[1]), float(tau_body[2])
        if not math.isfinite(t0 + t1 + t2):
            self.counters.refused_force += 1
            return None
        l0, l1, l2 = self.config.max_force
        c0, c1, c2 = clamp(t0, l0), clamp(t1, l1), clamp(t2, l2)
        if c0 != t0 or c1 != t1 or c2 != t2:
            self.counters.force_clamped += 1
        return (c0, c1, c2)
