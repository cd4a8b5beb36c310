"""Frozen-signal-aware velocity estimation from a mocap pose stream (Section 4.3.1).

No rclpy. Three estimators share one fault-handling frame (:class:`PoseEstimator`):

* ``thesis`` (:class:`DerivativeFilter`): the fault-tolerant estimator of Section 4.3.1 - the
  freeze test, the per-sample acceleration limits of Table 4.3, dead reckoning while frozen
  (4.8)-(4.9) and re-initialisation on recovery (4.10)-(4.11, with the NED derivative
  R(psi^) nu^ as ERRATA corrects) - around one of two derivative filters
  (``EstimatorConfig.derivative``):

  - ``tracking`` (the default): a per-capture alpha-beta-gamma tracking filter of the pose,
    this project's, not the thesis'; its poles are fixed in continuous time, so it behaves the
    same at any capture rate. It is the default because it meets issue 11's aim (worst velocity
    error at most 12 mm/s, 12 mrad/s at 20-200 Hz capture with every fault, no flags), which
    ``smoothing`` does not: ``python benchmarks/estimator_rates.py --seeds 1`` gives a worst
    error of 8.4, 9.4 mm/s, 5.0 mrad/s (surge, sway, yaw) for ``tracking`` and 17.7, 19.7 mm/s,
    10.8 mrad/s for ``smoothing`` (its worst at 20 Hz capture);
  - ``smoothing``: the thesis' own derivative filter, eqs. (4.4)-(4.7) - exponential smoothing
    of the position (a), the difference over the sample time h, smoothing of the derivative
    (b), rotation to the body frame - at every 100 Hz sample, held repeats included, with
    Table 4.3's limits;

* ``observer``: a model-based nonlinear observer (the thesis' future work, Section 5.1) that
  predicts with the vessel model and the applied force and corrects with the pose;
* ``plain``: the lab's original derivative filter, eqs. (4.4)-(4.7) with no limits and no
  freeze handling, for comparison.

The frame applies the position-reference checks of industrial DP systems, each named and
counted: the freeze test (identical samples in a row, threshold from the capture rate), the
jump/prediction test, the variance test; silence (no message) and dead reckoning with a stated
limit, after which the estimate is reported lost.

The capture rate behind the stream is learned from it (:mod:`.capture`) unless configured; the
freeze threshold and the derivative filter follow the rate in use. Until it is known the
estimate's mode is ``learning`` and the freeze test assumes a slow (conservative) rate.

Call ``step(t_s, eta_ned)`` (or ``step_pose`` with a quaternion) for every message and
``tick(t_s)`` from a watchdog when no message came; both return an :class:`Estimate`. A sample
is refused (counted, with the reason) when it is non-finite, outside the basin, an impossible
quaternion, stamped at or before the last one, or a single-capture jump; a refused sample never
changes the state (the heading unwrapping included).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import csad_model
from csad_model import ssa
from csad_model.frames import quat_to_yaw

from .capture import CaptureRateLearner
from .config import EstimatorConfig

NORMAL, FROZEN, DEAD_RECKONING, RECOVERING, LOST, INIT, LEARNING = (
    "normal", "frozen", "dead_reckoning", "recovering", "lost", "init", "learning")
MODES = (NORMAL, FROZEN, DEAD_RECKONING, RECOVERING, LOST, INIT, LEARNING)
#: A velocity beyond this (m/s, m/s, rad/s) is not the model ship's: the state is reset.
MAX_SPEED = (5.0, 5.0, 5.0)


def _clamp(x: float, lim: float) -> float:
    """x limited to [-lim, lim] (NaN stays NaN)."""
    return -lim if x < -lim else (lim if x > lim else x)


def _plausible(eta, nu, max_position_m) -> bool:
    """Finite, in the basin (with a margin of 10 %) and slower than MAX_SPEED."""
    if not math.isfinite(eta[0] + eta[1] + eta[2] + nu[0] + nu[1] + nu[2]):
        return False
    lim = 1.1 * max_position_m
    return (abs(eta[0]) <= lim and abs(eta[1]) <= lim and abs(nu[0]) <= MAX_SPEED[0]
            and abs(nu[1]) <= MAX_SPEED[1] and abs(nu[2]) <= MAX_SPEED[2])


@dataclass(slots=True)
class Estimate:
    t_s: float
    eta_ned: tuple            # heading wrapped to [-pi, pi)
    nu_body: tuple
    mode: str
    accepted: bool = True     # the input sample was used
    reason: str = ""          # why it was refused, when it was
    dead_reckoning_s: float = 0.0
    answered: bool = True     # the estimate is for this sample's stamp: publish it (a sample
    #                           refused for its content is answered dead-reckoned; one refused
    #                           for its stamp is not answered)

    @property
    def lost(self) -> bool:
        return self.mode == LOST

    @property
    def flagged(self) -> bool:
        return self.mode in (FROZEN, DEAD_RECKONING, LOST)


@dataclass
class Counters:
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
    dead_reckoning_s: float = 0.0
    max_dnu_per_sample: list = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def as_dict(self):
        return dict(self.__dict__)


class PoseEstimator:
    """The frame: stamps, heading unwrapping, checks, silence, dead reckoning, lost."""

    def __init__(self, config: EstimatorConfig, model=None):
        self.config = config
        self.model = model
        self.counters = Counters()
        self.learner = CaptureRateLearner(config.rate_hz)
        self.capture_configured = None if config.capture_auto else float(config.capture_rate_hz)
        self.rate_warning = ""
        self._apply_rate()
        self.reset()

    # ---------------------------------------------------------------- the capture rate
    def _apply_rate(self):
        """The capture rate in use: the configured one unless the stream disagrees by more
        than capture_rate_margin (and it is not locked), else the learned one (None while
        learning); the freeze threshold follows it."""
        cfg, learned, conf = self.config, self.learner.rate_hz, self.capture_configured
        self.rate_warning = ""
        use = learned
        if conf is not None:
            use = conf
            if learned is not None:
                fs = cfg.rate_hz      # every sample new: the capture is at fs or faster
                a, b = min(conf, fs), min(learned, fs)
                if abs(a - b) > cfg.capture_rate_margin * a:
                    used = "configured" if cfg.capture_rate_lock else "learned"
                    self.rate_warning = (
                        f"configured capture rate {conf:g} Hz disagrees with the stream's "
                        f"{learned:.1f} Hz; the {used} one is used")
                    if not cfg.capture_rate_lock:
                        use = learned
        self.capture_hz = use
        self.freeze_run = cfg.freeze_run(use)

    @property
    def learning(self) -> bool:
        """The capture rate is not known yet (auto, too few holds seen)."""
        return self.capture_hz is None

    # ---------------------------------------------------------------- state handling
    def reset(self):
        """Forget the run (a backward clock jump, or a new run)."""
        self.mode = INIT
        self.t_last: float | None = None          # last accepted message stamp
        self._stamp_candidate: float | None = None  # a stamp far ahead, not confirmed yet
        self._back_candidate: float | None = None   # a stamp far behind, not confirmed yet
        self._t_seen = -math.inf                  # last valid stamp seen (answered or a tick)
        self.t_state: float | None = None         # time the state refers to
        self.last_sample: tuple | None = None
        self.run = 0                              # identical samples in a row
        self._snapshot = None
        self.psi_unwrapped = 0.0                  # unwrapped heading of the last accepted
        self._psi_ref = 0.0                       # ... and the same heading as it came in
        self.last_distinct: tuple | None = None   # unwrapped
        self.t_distinct: float | None = None
        self.jump_run = 0
        self._jump_candidate = None
        self.var_ema = 0.0
        self.var_failed = False
        self.dr_since: float | None = None
        self.recover_left = 0
        self.tau_body = (0.0, 0.0, 0.0)
        self._nu_out = None
        self._t_out = None
        self.learner.restart()
        self._init_state()

    def _reinit_at(self, sample_u):
        """Re-initialise on recovery at the new sample (default: (4.10)-(4.11))."""
        self._reinit()

    def set_applied_force(self, tau_body):
        """The force the thrusters apply now (used by the model-based observer): non-finite is
        refused, beyond ``max_force`` clamped (both counted)."""
        t = (float(tau_body[0]), float(tau_body[1]), float(tau_body[2]))
        if not math.isfinite(t[0] + t[1] + t[2]):
            self.counters.refused_force += 1
            return
        lim = self.config.max_force
        c = tuple(_clamp(t[i], lim[i]) for i in range(3))
        if c != t:
            self.counters.force_clamped += 1
        self.tau_body = c

    def step_pose(self, t_s: float, x: float, y: float, qx: float, qy: float, qz: float,
                  qw: float) -> Estimate:
        """One pose message with its orientation quaternion: a quaternion with a norm outside
        ``quaternion_norm_range`` (a zero one) or tilted beyond ``max_tilt_rad`` is refused; one
        merely off unit norm is normalised (counted). Then :meth:`step`."""
        c, cfg = self.counters, self.config
        if not all(math.isfinite(v) for v in (t_s, x, y, qx, qy, qz, qw)):
            c.refused_nonfinite += 1
            return self._refused_content(t_s, "non-finite")
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        lo, hi = cfg.quaternion_norm_range
        if not lo <= n <= hi:
            c.refused_quaternion += 1
            return self._refused_content(t_s, f"quaternion norm {n:.3g} outside [{lo:g}, {hi:g}]")
        if abs(n - 1.0) > 1e-6:
            if abs(n - 1.0) > 1e-3:
                c.quaternion_normalised += 1
            qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
        if tilt > cfg.max_tilt_rad:
            c.refused_quaternion += 1
            return self._refused_content(t_s, f"quaternion tilted {math.degrees(tilt):.1f} deg "
                                 f"(limit {math.degrees(cfg.max_tilt_rad):.1f})")
        return self.step(t_s, (x, y, quat_to_yaw(qx, qy, qz, qw)))

    # subclasses: _init_state, _start(eta_u), _update(dt, eta_u), _predict(dt), _reinit(),
    #             _get_state(), _set_state(s), eta_hat_u (unwrapped), nu_hat

    # ---------------------------------------------------------------- public steps
    def step(self, t_s: float, eta_ned) -> Estimate:
        """Process one pose message stamped ``t_s``."""
        c, cfg = self.counters, self.config
        eta_ned = (float(eta_ned[0]), float(eta_ned[1]), float(eta_ned[2]))
        if not math.isfinite(eta_ned[0] + eta_ned[1] + eta_ned[2] + t_s):
            c.refused_nonfinite += 1
            return self._refused_content(t_s, "non-finite")
        lim = cfg.max_position_m
        if not (abs(eta_ned[0]) <= lim and abs(eta_ned[1]) <= lim):
            c.refused_implausible += 1
            return self._refused_content(t_s, f"position outside the basin (|x|, |y| > {lim:g} m)")
        if self.t_last is not None:
            if t_s == self.t_last:
                c.refused_duplicate_stamp += 1
                return self._refused(t_s, "duplicate stamp")
            if t_s < self.t_last:
                if self.t_last - t_s > cfg.max_stamp_jump_s:
                    # Far behind the stream: a single bad stamp, or the stream's own clock gone
                    # back (a restarted run; the stream back on its true time after a burst of
                    # future stamps had been confirmed). The next sample tells which: when it
                    # continues from this one, the clock went back and the estimator starts
                    # again from it (the node does the same on its own clock).
                    cand = self._back_candidate
                    if cand is not None and 0.0 < t_s - cand <= cfg.max_stamp_jump_s:
                        self.reset()
                        c.resets += 1
                        c.clock_jumps_back += 1
                        return self.step(t_s, eta_ned)
                    self._back_candidate = t_s
                c.refused_old_stamp += 1
                return self._refused(t_s, "stamp older than the last accepted")
            ahead = t_s - max(self.t_last, self._t_seen)
            if ahead > cfg.max_stamp_jump_s:
                # A stamp far ahead of the stream is taken only when the next sample confirms
                # it (a stream that resumes after a long drop-out); a single future stamp would
                # otherwise make every true sample after it look old.
                cand = self._stamp_candidate
                if cand is None or not 0.0 < t_s - cand <= cfg.max_stamp_jump_s:
                    self._stamp_candidate = t_s
                    c.refused_stamp_jump += 1
                    return self._refused(t_s, f"stamp {ahead:.3g} s ahead of the stream "
                                         "(refused until the next sample confirms it)")
        self._stamp_candidate = None
        self._back_candidate = None
        c.samples += 1
        ls, tol = self.last_sample, cfg.identical_tol
        identical = ls is not None and (
            abs(eta_ned[0] - ls[0]) <= tol and abs(eta_ned[1] - ls[1]) <= tol
            and abs(eta_ned[2] - ls[2]) <= tol)
        if self.learner.observe(t_s, not identical):
            self._apply_rate()
        # the raw last sample: repeats of any value (a refused jump's too) are repeats
        self.last_sample = eta_ned
        if self.mode == INIT or self.t_state is None:
            self.t_last = self.t_state = t_s
            self._accept_heading(eta_ned[2], eta_ned[2])
            self.last_distinct = eta_ned
            self.t_distinct = t_s
            self._start(eta_ned)
            self.mode = NORMAL
            return self._estimate(t_s)
        dt = t_s - self.t_state
        gap = t_s - self.t_last
        self.t_last = t_s
        # heading unwrapping against the last accepted sample (a refused one changes nothing)
        psi_u = self.psi_unwrapped + ssa(eta_ned[2] - self._psi_ref)
        sample_u = (eta_ned[0], eta_ned[1], psi_u)
        was_silent = gap > cfg.silence_s or self.mode in (DEAD_RECKONING, LOST) and not identical

        if cfg.kind != "plain" and identical:
            self.run += 1
            if self.run == 1:
                self._snapshot = (self._get_state(), self.t_state, self.mode)
            if self.run + 1 >= self.freeze_run and self.mode != FROZEN and self.mode != LOST:
                # Freeze test: rewind to the first repeat and dead-reckon from there.
                c.freezes += 1
                state, t_snap, _ = self._snapshot
                self._set_state(state)
                self.t_state = t_snap
                self.mode = FROZEN
                self.dr_since = t_snap
            if self.mode in (FROZEN, LOST):
                self._dead_reckon_to(t_s)
                return self._estimate(t_s)
            # a repeat inside a normal hold carries no new information: predict
            self._measure(dt, sample_u, t_s, new_capture=False)
            return self._estimate(t_s)

        # a new value (or the plain filter)
        self.run = 0
        self._snapshot = None
        if self.mode in (FROZEN, DEAD_RECKONING, LOST) or was_silent:
            # Recovery (4.10)-(4.11): continue from the dead-reckoned state, no jump test.
            if was_silent and self.mode not in (FROZEN, DEAD_RECKONING, LOST):
                c.silences += 1
            self._dead_reckon_to(t_s)
            self._reinit_at(sample_u)
            self.mode = RECOVERING
            self.recover_left = cfg.recovery_samples
            self.dr_since = None
            self.jump_run = 0
            self._accept_heading(eta_ned[2], psi_u)
            self._set_distinct(sample_u, t_s)
            return self._estimate(t_s)

        if cfg.kind != "plain" and cfg.jump_test and self.last_distinct is not None:
            refused = self._jump_test(sample_u, t_s)
            if refused:
                self._dead_reckon_to(t_s, count=False)
                return self._estimate(t_s, accepted=False, reason="jump")
        self._accept_heading(eta_ned[2], psi_u)
        self._measure(dt, sample_u, t_s, new_capture=True)
        self._set_distinct(sample_u, t_s)
        if self.mode == RECOVERING:
            self.recover_left -= 1
            e = self.eta_hat_u
            caught_up = (abs(sample_u[0] - e[0]) < 0.005 and abs(sample_u[1] - e[1]) < 0.005
                         and abs(sample_u[2] - e[2]) < 0.01)
            if self.recover_left <= 0 and caught_up:
                self.mode = NORMAL
        return self._estimate(t_s)

    def _accept_heading(self, psi_in, psi_u):
        self._psi_ref, self.psi_unwrapped = psi_in, psi_u

    def tick(self, t_s: float) -> Estimate | None:
        """Watchdog: no message came. Dead-reckons when silent; None when not silent yet."""
        cfg = self.config
        if self.t_last is None or self.mode == INIT:
            return None
        if t_s < self.t_state:
            return None
        if t_s - self.t_last <= cfg.silence_s:
            return None
        self._t_seen = max(self._t_seen, t_s)     # the node's clock vouches for this time
        if self.mode not in (DEAD_RECKONING, LOST, FROZEN):
            self.counters.silences += 1
            self.mode = DEAD_RECKONING
            self.dr_since = self.t_state
        self._dead_reckon_to(t_s)
        return self._estimate(t_s)

    # ---------------------------------------------------------------- internals
    def _set_distinct(self, sample_u, t_s):
        self.last_distinct = sample_u
        self.t_distinct = t_s
        self.jump_run = 0

    def _jump_test(self, sample_u, t_s) -> bool:
        """Prediction test: the new sample against the last distinct one moved by nu^."""
        cfg, c = self.config, self.counters
        ld, dt = self.last_distinct, t_s - self.t_distinct
        psi = self.eta_hat_u[2]
        cs, sn = math.cos(psi), math.sin(psi)
        u, v, r = self.nu_hat
        px = ld[0] + dt * (cs * u - sn * v)
        py = ld[1] + dt * (sn * u + cs * v)
        pp = ld[2] + dt * r
        ix, iy, ip = sample_u[0] - px, sample_u[1] - py, sample_u[2] - pp
        d2 = ix * ix + iy * iy
        # variance test on the innovation, clipped at the jump threshold: an outlier (a jump
        # of metres) must not widen the threshold so that the next outliers pass
        n = cfg.variance_window
        self.var_ema += (min(d2, cfg.jump_m * cfg.jump_m) - self.var_ema) / n
        failed = math.sqrt(self.var_ema) > cfg.variance_limit_m
        if failed and not self.var_failed:
            c.variance_failures += 1
        self.var_failed = failed
        thr = max(cfg.jump_m, 5.0 * math.sqrt(self.var_ema))
        if math.sqrt(d2) > thr or abs(ip) > cfg.jump_rad:
            # a persisting jump is the same new position again and again; outliers that
            # disagree with each other start the count again
            cand = self._jump_candidate
            if cand is None or self.jump_run == 0 or math.hypot(
                    sample_u[0] - cand[0], sample_u[1] - cand[1]) > thr or abs(
                    sample_u[2] - cand[2]) > cfg.jump_rad:
                self.jump_run = 0
            self._jump_candidate = sample_u
            self.jump_run += 1
            if self.jump_run >= cfg.jump_accept_after:
                c.jumps_accepted += 1
                self._reinit_at(sample_u)
                self._set_distinct(sample_u, t_s)
                return False
            c.jumps_refused += 1
            return True
        return False

    def _dead_reckon_to(self, t_s, count=True):
        dt = t_s - self.t_state
        if dt > 0.0:
            self._predict(dt)
            self.t_state = t_s
            if count:
                self.counters.dead_reckoning_s += dt
        if self.dr_since is not None and self.mode != LOST and \
                t_s - self.dr_since > self.config.dead_reckoning_limit_s:
            self.mode = LOST
            self.counters.lost += 1

    def _measure(self, dt, sample_u, t_s, new_capture, skip_dt=False):
        self._update(0.0 if skip_dt else dt, sample_u, new_capture)
        self.t_state = t_s

    def _refused(self, t_s, reason):
        """A sample refused for its stamp: not answered (the state's estimate, unchanged)."""
        if self.t_state is None:
            return Estimate(t_s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), INIT, False, reason,
                            answered=False)
        return self._estimate(self.t_state, accepted=False, reason=reason, answered=False)

    def _refused_content(self, t_s, reason):
        """A sample refused for its content (non-finite, outside the basin, a bad quaternion)
        with a valid new stamp: answered with the dead-reckoned estimate at its stamp, so that
        bad samples leave no gap in the estimates; when they last longer than silence_s the
        estimate is flagged dead reckoning (and lost after dead_reckoning_limit_s)."""
        if (self.mode == INIT or self.t_state is None or not math.isfinite(t_s)
                or (self.t_last is not None and t_s <= self.t_last) or t_s < self.t_state):
            return self._refused(t_s, reason)
        if t_s - max(self.t_last, self._t_seen) > self.config.max_stamp_jump_s:
            self.counters.refused_stamp_jump += 1
            return self._refused(t_s, reason + "; stamp far ahead of the stream")
        self._t_seen = t_s
        if t_s - self.t_last > self.config.silence_s and self.mode not in (
                DEAD_RECKONING, LOST, FROZEN):
            self.counters.silences += 1
            self.mode = DEAD_RECKONING
            self.dr_since = self.t_state
        self._dead_reckon_to(t_s, count=self.mode in (DEAD_RECKONING, LOST, FROZEN))
        return self._estimate(t_s, accepted=False, reason=reason)

    def _estimate(self, t_s, accepted=True, reason="", answered=True):
        e = self.eta_hat_u
        dr = 0.0 if self.dr_since is None else max(0.0, t_s - self.dr_since)
        nu = tuple(self.nu_hat)
        if self.config.kind != "plain":
            # The published velocity never changes faster than the acceleration limits, also
            # when the state is rewound at a freeze or re-initialised at a recovery.
            if self._nu_out is not None and self._t_out is not None and t_s > self._t_out:
                scale = (t_s - self._t_out) * 100.0
                if self.mode == RECOVERING:
                    scale *= self.config.recovery_accel_factor
                l0, l1, l2 = self.config.accel_limit
                l0, l1, l2 = l0 * scale, l1 * scale, l2 * scale
                o0, o1, o2 = self._nu_out
                nu = (o0 + _clamp(nu[0] - o0, l0), o1 + _clamp(nu[1] - o1, l1),
                      o2 + _clamp(nu[2] - o2, l2))
            elif self._nu_out is not None and self._t_out is not None:
                nu = self._nu_out
        if self._nu_out is not None and self._t_out is not None and t_s > self._t_out:
            # the largest change of the published velocity per 100 Hz sample
            k = 0.01 / (t_s - self._t_out)
            m = self.counters.max_dnu_per_sample
            o = self._nu_out
            x = abs(nu[0] - o[0]) * k
            if x > m[0]:
                m[0] = x
            x = abs(nu[1] - o[1]) * k
            if x > m[1]:
                m[1] = x
            x = abs(nu[2] - o[2]) * k
            if x > m[2]:
                m[2] = x
        if not _plausible(e, nu, self.config.max_position_m):
            # never publish a non-finite or impossible state: start again from the next sample
            self.counters.state_resets += 1
            self.reset()
            return Estimate(t_s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), INIT, False,
                            "state not plausible: estimator reset", answered=False)
        if self._t_out is None or t_s >= self._t_out:
            self._nu_out, self._t_out = nu, t_s
        mode = self.mode
        if self.capture_hz is None and mode in (NORMAL, RECOVERING):
            mode = LEARNING
        return Estimate(t_s, (e[0], e[1], ssa(e[2])), nu, mode, accepted, reason, dr, answered)

    def diagnostics(self) -> dict:
        d = self.counters.as_dict()
        lr = self.learner
        mode = LEARNING if self.learning and self.mode in (NORMAL, RECOVERING) else self.mode
        d.update(mode=mode, kind=self.config.kind,
                 derivative=self.config.derivative if self.config.kind == "thesis" else "-",
                 freeze_threshold=self.freeze_run,
                 variance_test_failed=self.var_failed,
                 capture_rate_hz=self.capture_hz if self.capture_hz is not None else "learning",
                 capture_rate_learned_hz=lr.rate_hz if lr.rate_hz is not None else "unknown",
                 capture_rate_configured_hz=(self.capture_configured
                                             if self.capture_configured is not None else "auto"),
                 capture_rate_warning=self.rate_warning, capture_rate_changes=lr.changes,
                 capture_holds=lr.evidence(whole=False))
        return d


class DerivativeFilter(PoseEstimator):
    """Kind ``thesis``: Section 4.3.1's estimator with the derivative filter named by
    ``config.derivative`` - ``tracking`` (default, :meth:`_update_per_capture`) or
    ``smoothing`` (the thesis' eqs. (4.4)-(4.7), :meth:`_update_per_sample`) - and Table 4.3's
    limits. Kind ``plain``: eqs. (4.4)-(4.7) alone (no limits, no freeze handling). The
    capture-rate learning, the freeze, jump and variance tests, dead reckoning and recovery are
    the frame's (:class:`PoseEstimator`) and this class's, the same for both derivatives."""

    def _init_state(self):
        cfg = self.config
        # eqs. (4.4)-(4.7) at every sample: kind plain, or kind thesis with derivative smoothing
        self._per_sample = cfg.kind == "plain" or cfg.derivative == "smoothing"
        self._limited = cfg.kind != "plain"          # Table 4.3's limits
        self.eta_f = (0.0, 0.0, 0.0)      # filtered pose (unwrapped heading)
        self.deta_f = (0.0, 0.0, 0.0)     # filtered NED derivative
        self.nu_hat = (0.0, 0.0, 0.0)
        self.eta_hat_u = (0.0, 0.0, 0.0)
        self._since_capture = 0.0         # time since the last capture the filter used
        self._gains_h, self._gains = None, None
        self._offset = (0.0, 0.0, 0.0)    # published minus filtered pose after a recovery
        self._acc = (0.0, 0.0, 0.0)       # NED acceleration state (tracking, order 3)

    def _start(self, eta):
        self.eta_f = self.eta_hat_u = (eta[0], eta[1], eta[2])
        self.deta_f = self.nu_hat = (0.0, 0.0, 0.0)
        self._since_capture = 0.0

    def _get_state(self):
        return (self.eta_f, self.deta_f, self.nu_hat, self.eta_hat_u, self._since_capture,
                self._offset, self._acc)

    def _set_state(self, s):
        (self.eta_f, self.deta_f, self.nu_hat, self.eta_hat_u, self._since_capture,
         self._offset, self._acc) = s

    def _update(self, dt, m, new_capture):
        if self._per_sample:
            # derivative smoothing (and plain): every sample, a held repeat as the thesis' filter
            # sees it (its derivative decays toward zero within a hold)
            self._update_per_sample(dt, m)
            return
        if not new_capture:
            # a held repeat: no new information; the pose moves with nu^ until the next capture
            self._predict(dt)
            return
        self._update_per_capture(self._since_capture + dt, m)
        self._since_capture = 0.0

    def _update_per_capture(self, h, m):
        """Derivative ``tracking`` (the default): the filter, once per capture, h (s) after the
        previous one. Not the thesis' filter (that is ``smoothing``, :meth:`_update_per_sample`).

        The thesis' (4.4)-(4.7) smooth the pose and differentiate it at every 100 Hz sample,
        held repeats included: their bandwidth in time depends on the capture rate (a hold of 5
        samples at 20 Hz is differentiated as a step), and the velocity lags by the time
        constants of the two smoothings (about 0.2 s). Here the filtered pose eta_f, its NED
        derivative d(eta_f) and (``tracking_order`` 3, the default) its NED acceleration form a
        tracking filter (alpha-beta-gamma) updated with each new capture only:

            predicted:  eta_f- = eta_f + h d(eta_f) + h^2/2 dd(eta_f),  d(eta_f)- = ...
            innovation: y~ = y - eta_f-            (heading unwrapped)
            eta_f = eta_f- + alpha y~,  d(eta_f) = d(eta_f)- + (beta / h) y~,
            dd(eta_f) = dd(eta_f) + (2 gamma / h^2) y~

        with all poles at q = exp(-omega h): alpha = 1 - q^3, gamma = (1 - q)^3 / 2, beta = 2 -
        3 q + q^3 - gamma (order 2: alpha = 1 - q^2, beta = (1 - q)^2, no acceleration), omega =
        ``bandwidth_rad_s`` per DOF of eta_f (x, y, psi). The poles are fixed in continuous
        time, so the filter is the same at any capture rate; with the acceleration state the
        velocity does not lag behind a constant acceleration (the thesis filter lags by about
        0.2 s, the order-2 filter by 2 / omega).
        nu^ = R(psi_f)^T d(eta_f) (4.7), limited by Table 4.3 per 100 Hz sample (h rate_hz of
        them per capture); the published velocity is slewed at the per-sample limit in between
        (``_estimate``)."""
        cfg = self.config
        if h <= 0.0:
            return
        n = h * cfg.rate_hz
        if h != self._gains_h:
            self._gains_h = h
            gains = []
            for w in cfg.bandwidth_rad_s:
                q = math.exp(-w * h)
                if cfg.tracking_order == 3:
                    g = (1.0 - q) ** 3 / 2.0
                    gains.append((1.0 - q ** 3, (2.0 - 3.0 * q + q ** 3 - g) / h,
                                  2.0 * g / (h * h)))
                else:
                    gains.append((1.0 - q * q, (1.0 - q) * (1.0 - q) / h, 0.0))
            self._gains = gains
        (a0, k0, j0), (a1, k1, j1), (a2, k2, j2) = self._gains
        f0, f1, f2 = self.eta_f
        g0, g1, g2 = self.deta_f
        c0, c1, c2 = self._acc
        hh = 0.5 * h * h
        p = (f0 + h * g0 + hh * c0, f1 + h * g1 + hh * c1, f2 + h * g2 + hh * c2)
        e = (m[0] - p[0], m[1] - p[1], m[2] - p[2])
        ef = (p[0] + a0 * e[0], p[1] + a1 * e[1], p[2] + a2 * e[2])
        d = (g0 + h * c0 + k0 * e[0], g1 + h * c1 + k1 * e[1], g2 + h * c2 + k2 * e[2])
        self._acc = (c0 + j0 * e[0], c1 + j1 * e[1], c2 + j2 * e[2])
        psi = ef[2]
        c, s = math.cos(psi), math.sin(psi)
        nu = (c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2])                   # (4.7)
        l0, l1, l2 = cfg.accel_limit
        n0, n1, n2 = self.nu_hat
        nu = (n0 + _clamp(nu[0] - n0, l0 * n), n1 + _clamp(nu[1] - n1, l1 * n),
              n2 + _clamp(nu[2] - n2, l2 * n))
        d = (c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2])
        o = self._decay_offset(h)
        self.eta_f, self.deta_f, self.nu_hat = ef, d, nu
        self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])

    def _decay_offset(self, dt):
        """The recovery offset (dead-reckoned minus measured pose at the recovery) moved toward
        zero by at most recovery_rate * dt: the published pose absorbs the dead-reckoning error
        gradually, not in a step that would kick the controller."""
        o = self._offset
        if o[0] or o[1] or o[2]:
            lim = self.config.recovery_rate
            o = tuple(min(max(0.0, o[i] - lim[i] * dt), o[i] + lim[i] * dt) if o[i] > 0.0 else
                      max(min(0.0, o[i] + lim[i] * dt), o[i] - lim[i] * dt) for i in range(3))
            self._offset = o
        return o

    def _update_per_sample(self, dt, m):
        """Derivative ``smoothing``: the thesis' filter, eqs. (4.4)-(4.7), at every sample
        (held repeats included), dt (s) after the previous one (h = 0.01 s on a 100 Hz stream):

            eta_f(n)  = a eta_m(n) + (1 - a) eta_f(n-1)                         (4.4)
            d(eta)    = (eta_f(n) - eta_f(n-1)) / h                             (4.5)
            d(eta_f)(n) = b d(eta) + (1 - b) d(eta_f)(n-1)                      (4.6)
            nu^       = R(psi_f)^T d(eta_f)(n)                                  (4.7)

        with a, b per 100 Hz sample (``a``, ``b``) and the heading unwrapped. Kind ``thesis``
        limits the change of nu^ to Table 4.3's per 100 Hz sample (scaled by dt) and keeps the
        limited value in the filter (d(eta_f) = R nu^); kind ``plain`` (the lab's original
        filter) has no limits. After a recovery the published pose carries the decaying offset
        of :meth:`_reinit_at`, as with ``tracking``."""
        cfg = self.config
        a, b = cfg.a, cfg.b
        a1 = 1.0 - a
        f0, f1, f2 = self.eta_f
        ef = (a * m[0] + a1 * f0, a * m[1] + a1 * f1, a * m[2] + a1 * f2)          # (4.4)
        if dt <= 0.0:
            o = self._offset
            self.eta_f = ef
            self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])
            return
        inv = 1.0 / dt
        b1 = 1.0 - b
        g0, g1, g2 = self.deta_f
        d = (b * (ef[0] - f0) * inv + b1 * g0, b * (ef[1] - f1) * inv + b1 * g1,   # (4.5)
             b * (ef[2] - f2) * inv + b1 * g2)                                     # (4.6)
        psi = ef[2]
        c, s = math.cos(psi), math.sin(psi)
        nu = (c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2])                       # (4.7)
        if self._limited:
            # Table 4.3: the largest change per 100 Hz sample, scaled by dt
            scale = dt * 100.0
            l0, l1, l2 = self.config.accel_limit
            n0, n1, n2 = self.nu_hat
            nu = (n0 + _clamp(nu[0] - n0, l0 * scale), n1 + _clamp(nu[1] - n1, l1 * scale),
                  n2 + _clamp(nu[2] - n2, l2 * scale))
            d = (c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2])
        o = self._decay_offset(dt)
        self.eta_f, self.deta_f, self.nu_hat = ef, d, nu
        self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])

    def _predict(self, dt):
        """Dead reckoning (4.8)-(4.9): eta^ = integral of R(psi^) nu^, nu^ held (both
        derivatives; with ``tracking`` order 3, nu^ follows its fading acceleration state)."""
        x, y, p = self.eta_hat_u
        u, v, r = self.nu_hat
        c, s = math.cos(p), math.sin(p)
        o0 = self._offset
        o = self._decay_offset(dt)
        self.eta_hat_u = (x + dt * (c * u - s * v) + o[0] - o0[0],
                          y + dt * (s * u + c * v) + o[1] - o0[1], p + dt * r + o[2] - o0[2])
        self._since_capture += dt
        a = self._acc
        if a[0] or a[1] or a[2]:
            # the velocity follows the estimated acceleration between captures; while dead
            # reckoning that acceleration fades with dr_accel_fade_s (a manoeuvre ends)
            k = dt
            if self.mode in (FROZEN, DEAD_RECKONING, LOST) and self.dr_since is not None:
                k *= math.exp(-max(0.0, self.t_state - self.dr_since)
                              / self.config.dr_accel_fade_s)
            self.nu_hat = (u + k * (c * a[0] + s * a[1]), v + k * (-s * a[0] + c * a[1]),
                           r + k * a[2])

    def _reinit(self):
        """(4.10)-(4.11): eta_f(n-1) = eta^(n-1), d(eta_f)(n-1) = R(psi^) nu^(n-1)."""
        p = self.eta_hat_u[2]
        c, s = math.cos(p), math.sin(p)
        u, v, r = self.nu_hat
        self.eta_f = self.eta_hat_u
        self.deta_f = (c * u - s * v, s * u + c * v, r)
        self._since_capture = 0.0
        self._offset = (0.0, 0.0, 0.0)
        self._acc = (0.0, 0.0, 0.0)

    def _reinit_at(self, sample_u):
        """(4.10)-(4.11) with the filter restarted at the measurement: d(eta_f) = R(psi^) nu^
        (the dead-reckoned velocity), eta_f = y, and the difference eta^ - y kept as an offset
        of the published pose that decays at recovery_rate. The filter itself is never pulled
        by the dead-reckoning error (a clipped innovation would bias its velocity). The same for
        both derivatives; kind plain re-initialises as (4.10)-(4.11) print."""
        if self.config.kind == "plain":
            self._reinit()
            return
        e = self.eta_hat_u
        p = e[2]
        c, s = math.cos(p), math.sin(p)
        u, v, r = self.nu_hat
        # the heading offset wrapped: a heading that came back through +-pi (a flipped rigid
        # body accepted as a persisting jump, and back) differs by 2 pi in the unwrapped
        # heading, which is no offset at all; unwrapped, it would turn the published
        # heading once round at recovery_rate
        self._offset = (e[0] - sample_u[0], e[1] - sample_u[1], ssa(e[2] - sample_u[2]))
        self.eta_f = tuple(sample_u)
        self.deta_f = (c * u - s * v, s * u + c * v, r)
        self._since_capture = 0.0


class ModelObserver(PoseEstimator):
    """Model-based nonlinear observer (thesis Section 5.1's future work).

        d(eta^) = R(psi^) nu^ + K1 y~
        d(nu^)  = M^-1 (tau + R^T b^ - C(nu^) nu^ - D(nu^) nu^) + R^T K2 y~
        d(b^)   = K3 y~

    y~ = y - eta^ (heading wrapped), K1 = 2 zeta omega, K2 = omega^2 per DOF, K3 the bias gain;
    b^ is a slowly varying NED force. Corrections are applied only when a new capture arrives
    (held repeats carry no new information), scaled by the time since the last new capture.
    Without a measurement (frozen, silent, refused) it predicts with the model and the applied
    force: dead reckoning that knows the thrust.
    """

    def _init_state(self):
        self.eta_hat_u = (0.0, 0.0, 0.0)
        self.nu_hat = (0.0, 0.0, 0.0)
        self.b_hat = (0.0, 0.0, 0.0)
        self._t_since_capture = 0.0
        if self.model is None:
            self.model = csad_model.load(self.config.vessel)

    def _start(self, eta):
        self.eta_hat_u = eta
        self.nu_hat = (0.0, 0.0, 0.0)
        self._t_since_capture = 0.0

    def _get_state(self):
        return (self.eta_hat_u, self.nu_hat, self.b_hat, self._t_since_capture)

    def _set_state(self, s):
        self.eta_hat_u, self.nu_hat, self.b_hat, self._t_since_capture = s

    def _predict(self, dt):
        x, y, p = self.eta_hat_u
        u, v, r = self.nu_hat
        c, s = math.cos(p), math.sin(p)
        bx, by, bn = self.b_hat
        t = self.tau_body
        fx = t[0] + c * bx + s * by
        fy = t[1] - s * bx + c * by
        a = self.model.nu_dot_xyz(u, v, r, fx, fy, t[2] + bn)
        self.eta_hat_u = (x + dt * (c * u - s * v), y + dt * (s * u + c * v), p + dt * r)
        self.nu_hat = (u + dt * a[0], v + dt * a[1], r + dt * a[2])
        self._t_since_capture += dt

    def _update(self, dt, m, new_capture):
        if dt > 0.0:
            self._predict(dt)
        if not new_capture:
            return
        cfg = self.config
        h = min(self._t_since_capture, 0.2) if self._t_since_capture > 0.0 else dt
        self._t_since_capture = 0.0
        if h <= 0.0:
            return
        e = self.eta_hat_u
        yt = (m[0] - e[0], m[1] - e[1], ssa(m[2] - e[2]))
        w, z, kb = cfg.obs_omega, cfg.obs_zeta, cfg.obs_bias_gain
        k1 = tuple(2.0 * z[i] * w[i] for i in range(3))
        k2 = tuple(w[i] * w[i] for i in range(3))
        p = e[2]
        c, s = math.cos(p), math.sin(p)
        cx, cy, cn = k2[0] * yt[0], k2[1] * yt[1], k2[2] * yt[2]
        self.eta_hat_u = tuple(e[i] + h * k1[i] * yt[i] for i in range(3))
        u, v, r = self.nu_hat
        self.nu_hat = (u + h * (c * cx + s * cy), v + h * (-s * cx + c * cy), r + h * cn)
        self.b_hat = tuple(self.b_hat[i] + h * kb[i] * yt[i] for i in range(3))

    def _reinit(self):
        self._t_since_capture = 0.0


def make_estimator(config: EstimatorConfig, model=None) -> PoseEstimator:
    """The estimator named by ``config.kind``."""
    if config.kind == "observer":
        return ModelObserver(config, model)
    return DerivativeFilter(config, model)
