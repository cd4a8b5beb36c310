"""Frozen-signal-aware velocity estimation from a mocap pose stream (Section 4.3.1).

No rclpy, no clock: time is an argument (seconds, made from the stamp's integer nanoseconds by
``csad_model.timebase.ns_to_s`` at the boundary). Three kinds behind one interface
(:class:`Estimator`: ``step`` / ``step_pose`` / ``tick`` / ``set_applied_force`` /
``diagnostics`` / ``reset``), made by :func:`make_estimator` from ``EstimatorConfig.kind``:

* ``thesis`` (:class:`DerivativeFilter`): the fault-tolerant estimator of Section 4.3.1 - the
  freeze test, the per-sample acceleration limits of Table 4.3, dead reckoning while frozen
  (4.8)-(4.9) and re-initialisation on recovery (4.10)-(4.11, with the NED derivative
  R(psi^) nu^ as ERRATA corrects) - around one of two derivative filters
  (``EstimatorConfig.derivative``, the mathematics in :mod:`.filters`):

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

* ``observer`` (:class:`ModelObserver`): a model-based nonlinear observer (the thesis' future
  work, Section 5.1) that predicts with the vessel model and the applied force and corrects
  with the pose;
* ``plain`` (:class:`PlainFilter`): the lab's original derivative filter, eqs. (4.4)-(4.7)
  with no limits, no freeze test, no jump test, for comparison (stamps, content checks and
  silence are handled as for the others).

The frame (:class:`PoseEstimator`) applies the position-reference checks of industrial DP
systems, each in :mod:`.checks` with its counter: non-finite values, the basin, the quaternion,
the stamps, the freeze test (identical samples in a row, threshold from the capture rate), the
jump/prediction test and the variance test; silence (no message) and dead reckoning with a
stated limit, after which the estimate is reported lost. A refused sample never changes the
state (the heading unwrapping included).

The capture rate behind the stream is learned from it (:mod:`.capture`) unless configured; the
freeze threshold and the derivative filter follow the rate in use.

Modes (:data:`MODE_TABLE`; ``Estimate.mode`` and the ``mode`` of ``/diagnostics``):

==============  ======================  ====================  ==============  ================
mode            a new sample            an identical sample   a silence       leaves to
==============  ======================  ====================  ==============  ================
init            starts the filter       starts the filter     --              normal
normal          update, jump test       hold: predict, the    dead_reckoning  frozen,
                                        freeze test counts                    dead_reckoning
recovering      update, jump test; the  hold: predict, the    dead_reckoning  normal (caught
                velocity slews at       freeze test counts                    up), frozen,
                recovery_accel_factor                                         dead_reckoning
frozen          recovery (4.10)-(4.11)  dead reckoning        stays           recovering, lost
dead_reckoning  recovery (4.10)-(4.11)  hold: predict, the    stays           recovering,
                                        freeze test counts                    frozen, lost
lost            recovery (4.10)-(4.11)  dead reckoning        stays           recovering
==============  ======================  ====================  ==============  ================

- freeze: ``freeze_run`` identical samples in a row rewind the state to the first of them
  and dead-reckon from there (``frozen``); kind plain has no freeze test;
- a new sample after a gap longer than ``silence_s`` recovers as from dead reckoning;
- a sample stamped more than ``max_stamp_jump_s`` after the last accepted one (a stream
  resuming after a long drop-out, or a single future stamp: only the next sample tells) is
  taken provisionally: used, and answered, as after any silence; when the next sample
  continues the old timeline (further than ``max_stamp_jump_s`` behind it, after the last
  sample before it) it was a single future stamp: the estimator goes back to its state
  before it, counts it ``refused_stamp_jump`` (a sample refused for its content there: its
  own counter only) and goes on; else the resume is confirmed and counted
  (``resumed_after_gap``, and what the sample counted: the counters never go down). A next
  sample that says nothing of the timeline (its stamp non-finite or not after the horizon
  before the provisional one) leaves it pending;
- dead reckoning (frozen, dead_reckoning) longer than ``dead_reckoning_limit_s``: ``lost``;
- ``learning`` is reported instead of ``normal`` and ``recovering`` while the capture rate is
  not known yet (auto, too few holds seen); the freeze test then assumes a slow (conservative)
  rate, ``learning_capture_rate_hz``;
- a sample refused for its content (non-finite, outside the basin, a bad quaternion) with a
  valid new stamp is answered with the dead-reckoned estimate at its stamp (silence when it
  lasts longer than ``silence_s``); a sample refused for its stamp is not answered;
- an estimate that is not plausible (non-finite, outside the basin, faster than
  ``max_speed``) is never published: the estimator starts again (``init``).

Call ``step(t_s, eta_ned)`` (or ``step_pose`` with a quaternion) for every message and
``tick(t_s)`` from a watchdog when no message came; both return an :class:`Estimate`.
``Estimate.answered`` says whether to publish it (the one rule of the node, the twin and the
replay), ``Estimate.lost`` whether it is lost, and :meth:`PoseEstimator.variances` how far to
trust it (the node's pose and twist covariance).
"""
from __future__ import annotations

import abc
import copy
import math
from dataclasses import dataclass

import csad_model
from csad_model import ssa
from csad_model.frames import body_to_ned, ned_to_body, quat_to_yaw

from . import checks
from .capture import CaptureRateLearner
from .checks import Counters
from .config import EstimatorConfig
from .filters import (decay_offset, deta_from_nu, slew, smoothing_update, tracking_gains,
                      tracking_update)

__all__ = ["Estimate", "Estimator", "PoseEstimator", "DerivativeFilter", "PlainFilter",
           "ModelObserver", "make_estimator", "Counters", "MODE_TABLE", "MODES", "SEVERITY",
           "KIND_CLASSES"]

NORMAL, FROZEN, DEAD_RECKONING, RECOVERING, LOST, INIT, LEARNING = (
    "normal", "frozen", "dead_reckoning", "recovering", "lost", "init", "learning")
MODES = (NORMAL, FROZEN, DEAD_RECKONING, RECOVERING, LOST, INIT, LEARNING)


@dataclass(frozen=True)
class Mode:
    """What a mode does (one row of the table in the module docstring)."""
    name: str
    severity: str         # its level on /diagnostics: ok, warn, error or stale
    reckoning: bool       # the state is dead-reckoned: a new sample (or any after a silence)
    #                       recovers (4.10)-(4.11); the time counts toward lost
    repeat_reckons: bool  # an identical sample dead-reckons (True) or is a hold: predict and
    #                       let the freeze test count (False)
    shown_learning: bool  # reported as "learning" while the capture rate is unknown
    on_silence: str       # the mode after a silence

    @property
    def freeze_test(self) -> bool:
        """Identical samples may declare a freeze (not in a mode already dead-reckoning them)."""
        return not self.repeat_reckons


MODE_TABLE = {m.name: m for m in (
    Mode(INIT, "stale", reckoning=False, repeat_reckons=False, shown_learning=False,
         on_silence=INIT),
    Mode(NORMAL, "ok", reckoning=False, repeat_reckons=False, shown_learning=True,
         on_silence=DEAD_RECKONING),
    Mode(RECOVERING, "ok", reckoning=False, repeat_reckons=False, shown_learning=True,
         on_silence=DEAD_RECKONING),
    Mode(FROZEN, "warn", reckoning=True, repeat_reckons=True, shown_learning=False,
         on_silence=FROZEN),
    Mode(DEAD_RECKONING, "warn", reckoning=True, repeat_reckons=False, shown_learning=False,
         on_silence=DEAD_RECKONING),
    Mode(LOST, "error", reckoning=True, repeat_reckons=True, shown_learning=False,
         on_silence=LOST),
)}
#: the level on /diagnostics of each reported mode (learning: the capture rate is not known)
SEVERITY = {**{n: m.severity for n, m in MODE_TABLE.items()}, LEARNING: "warn"}


@dataclass(slots=True)
class Estimate:
    """One answer of the estimator: the pose and velocity at ``t_s`` and how it was made."""
    t_s: float
    eta_ned: tuple            # heading wrapped to [-pi, pi)
    nu_body: tuple
    mode: str
    accepted: bool = True     # the input sample was used
    reason: str = ""          # why it was refused, when it was
    dead_reckoning_s: float = 0.0
    answered: bool = True     # the estimate is for this sample's stamp: publish it (a sample
    #                           refused for its content, or a refused jump, is answered
    #                           dead-reckoned; one refused for its stamp is not answered)

    @property
    def lost(self) -> bool:
        return self.mode == LOST

    @property
    def flagged(self) -> bool:
        """Dead-reckoned (frozen, dead_reckoning, lost: the modes of the table that reckon)."""
        m = MODE_TABLE.get(self.mode)
        return m is not None and m.reckoning


class Estimator(abc.ABC):
    """The interface of every estimator kind (what the node, the twin and the replay call)."""

    config: EstimatorConfig
    counters: Counters

    @abc.abstractmethod
    def step(self, t_s: float, eta_ned) -> Estimate:
        """One pose message (NED, heading in rad) stamped ``t_s``."""

    @abc.abstractmethod
    def step_pose(self, t_s: float, x: float, y: float, qx: float, qy: float, qz: float,
                  qw: float) -> Estimate:
        """One pose message with its orientation quaternion."""

    @abc.abstractmethod
    def tick(self, t_s: float) -> Estimate | None:
        """The watchdog at ``t_s``: no message came (None when not silent yet)."""

    @abc.abstractmethod
    def set_applied_force(self, tau_body) -> None:
        """The force the thrusters apply now (N, N, N m)."""

    @abc.abstractmethod
    def diagnostics(self) -> dict:
        """The mode, the counters and the capture rate (the values of ``/diagnostics``)."""

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the run (a backward clock jump, or a new run)."""

    def variances(self, est: Estimate, lost_variance: float) -> tuple[tuple, tuple]:
        """Pose and twist variances that say how far to trust ``est``: lost, all are
        ``lost_variance`` (the contract's csad_common.msgs.LOST_VARIANCE, passed in so that the
        core needs no message package); else the pose variance is ``pose_variance_m2`` plus
        (``dead_reckoning_drift_m_s`` x the time dead-reckoned)^2 (the heading's
        ``heading_variance_ratio`` times it) and the twist variance ``twist_variance``."""
        if est.lost:
            return (lost_variance,) * 3, (lost_variance,) * 3
        cfg = self.config
        base = cfg.pose_variance_m2 + (cfg.dead_reckoning_drift_m_s * est.dead_reckoning_s) ** 2
        tv = cfg.twist_variance
        return (base, base, base * cfg.heading_variance_ratio), (tv, tv, tv)


class PoseEstimator(Estimator):
    """The frame: stamps, heading unwrapping, checks, silence, dead reckoning, lost, the mode
    table. A filter subclasses it with ``_init_state``, ``_start(eta_u)``, ``_update(dt,
    eta_u, new_capture)``, ``_predict(dt)``, ``_reinit()``, ``_reinit_at(eta_u)``,
    ``_get_state()`` / ``_set_state(s)`` and the attributes ``eta_hat_u`` (unwrapped heading)
    and ``nu_hat``; the class attributes below switch the frame's policies."""

    #: identical samples in a row may mean a freeze (kind plain: no)
    uses_freeze_test = True
    #: the jump/prediction test (with config.jump_test; kind plain: no)
    uses_jump_test = True
    #: the published velocity changes at most by Table 4.3's limits (kind plain: no)
    slews_published = True

    def __init__(self, config: EstimatorConfig, model=None):
        self.config = config
        self.model = model
        self.counters = Counters()
        self.learner = CaptureRateLearner(
            config.rate_hz, window=config.capture_window_holds,
            min_holds=config.capture_min_holds, max_hold=config.capture_max_hold_samples,
            gap_samples=config.capture_gap_samples,
            change_fraction=config.capture_change_fraction)
        self.capture_configured = None if config.capture_auto else float(config.capture_rate_hz)
        self.rate_warning = ""
        self._quaternion = checks.Quaternion(config, self.counters)
        self._force = checks.Force(config, self.counters)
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
        self._confirm()                           # a provisional sample was taken: counted
        cfg, c = self.config, self.counters
        self.mode = INIT
        self.stamps = checks.StampGate(cfg, c)
        self.freeze = checks.FreezeTest()
        self.jump = checks.JumpTest(cfg, c)
        self.t_state: float | None = None         # time the state refers to
        self.last_sample: tuple | None = None     # the raw last sample (repeats of any value)
        self.psi_unwrapped = 0.0                  # unwrapped heading of the last accepted
        self._psi_ref = 0.0                       # ... and the same heading as it came in
        self.last_distinct: tuple | None = None   # unwrapped
        self.t_distinct: float | None = None
        self.dr_since: float | None = None        # dead reckoning since (s)
        self.recover_left = 0
        self.tau_body = (0.0, 0.0, 0.0)
        self._nu_out = None                       # the last published velocity ...
        self._t_out = None                        # ... and its time
        self._provisional = None                  # a sample far ahead taken provisionally:
        #                                           (state before it, horizon before it, its
        #                                           stamp, refused for its content, what it
        #                                           counted: held aside until confirmed)
        self.learner.restart()
        self._init_state()

    @property
    def t_last(self) -> float | None:
        """The last accepted stamp (s)."""
        return self.stamps.t_last

    @property
    def variance(self) -> checks.Variance:
        """The variance test (its ``ema`` and ``failed``)."""
        return self.jump.variance

    def set_applied_force(self, tau_body):
        """The force the thrusters apply now (used by the model-based observer): non-finite is
        refused, beyond ``max_force`` clamped (both counted, :class:`checks.Force`)."""
        tau = self._force.check(tau_body)
        if tau is not None:
            self.tau_body = tau

    # ---------------------------------------------------------------- public steps
    def step_pose(self, t_s: float, x: float, y: float, qx: float, qy: float, qz: float,
                  qw: float) -> Estimate:
        """One pose message with its orientation quaternion (:class:`checks.Quaternion`), then
        :meth:`step` with its yaw."""
        if self._provisional is not None:
            self._settle(t_s)
        if not checks.each_finite(t_s, x, y, qx, qy, qz, qw):
            self.counters.refused_nonfinite += 1
            return self._refused_content(t_s, "non-finite")
        q, reason = self._quaternion.check(qx, qy, qz, qw)
        if q is None:
            return self._refused_content(t_s, reason)
        return self.step(t_s, (x, y, quat_to_yaw(*q)))

    def step(self, t_s: float, eta_ned) -> Estimate:
        """Process one pose message stamped ``t_s``: the content and stamp checks, then the
        mode table's rule for a new or an identical sample."""
        if self._provisional is not None:
            self._settle(t_s)
        c, cfg = self.counters, self.config
        eta_ned = (float(eta_ned[0]), float(eta_ned[1]), float(eta_ned[2]))
        if not checks.finite(eta_ned[0], eta_ned[1], eta_ned[2], t_s):
            c.refused_nonfinite += 1
            return self._refused_content(t_s, "non-finite")
        if not checks.in_basin(eta_ned, cfg.max_position_m):
            c.refused_implausible += 1
            return self._refused_content(
                t_s, f"position outside the basin (|x|, |y| > {cfg.max_position_m:g} m)")
        if self._provisional is not None and \
                t_s == self._provisional[0]["stamps"].t_last:
            # a duplicate of the last settled sample while one far ahead is pending: judged
            # against the settled timeline (the gate's last stamp is the provisional one)
            c.refused_duplicate_stamp += 1
            return self._refused(t_s, "duplicate stamp")
        verdict, reason = self.stamps.judge(t_s)
        if verdict == checks.CLOCK_BACK:
            self.reset()
            c.resets += 1
            c.clock_jumps_back += 1
            return self.step(t_s, eta_ned)
        if verdict != checks.ACCEPT:
            if verdict == checks.AHEAD:
                return self._take_ahead(t_s, eta_ned)
            return self._refused(t_s, reason)
        c.samples += 1
        ls, tol = self.last_sample, cfg.identical_tol
        identical = ls is not None and (
            abs(eta_ned[0] - ls[0]) <= tol and abs(eta_ned[1] - ls[1]) <= tol
            and abs(eta_ned[2] - ls[2]) <= tol)
        if self.learner.observe(t_s, not identical):
            self._apply_rate()
        self.last_sample = eta_ned
        gap = self.stamps.accept(t_s)
        if self.mode == INIT or self.t_state is None:
            return self._first(t_s, eta_ned)
        dt = t_s - self.t_state
        # heading unwrapping against the last accepted sample (a refused one changes nothing)
        psi_u = self.psi_unwrapped + ssa(eta_ned[2] - self._psi_ref)
        sample_u = (eta_ned[0], eta_ned[1], psi_u)
        rule = MODE_TABLE[self.mode]
        if self.uses_freeze_test and identical:
            return self._on_repeat(t_s, dt, sample_u)
        self.freeze.new_value()
        if rule.reckoning or gap > cfg.silence_s:
            return self._recover(t_s, eta_ned[2], sample_u, silent=not rule.reckoning)
        return self._on_new(t_s, dt, eta_ned[2], sample_u)

    def tick(self, t_s: float) -> Estimate | None:
        """Watchdog: no message came. Dead-reckons when silent; None when not silent yet."""
        if self.t_last is None or self.mode == INIT:
            return None
        if t_s < self.t_state:
            return None
        if t_s - self.t_last <= self.config.silence_s:
            return None
        self.stamps.t_seen = max(self.stamps.t_seen, t_s)   # the node's clock vouches for it
        self._confirm()                                     # ... and for a stamp far ahead
        self._silence()
        self._dead_reckon_to(t_s)
        return self._estimate(t_s)

    # ---------------------------------------------------------------- a stamp far ahead
    def _snapshot(self) -> dict:
        """The whole state of the estimator (the configuration, the model and the counters
        shared: a counter never goes down, :meth:`_counted_aside`)."""
        keep = {id(self.config): self.config, id(self.model): self.model,
                id(self.counters): self.counters}
        return copy.deepcopy({k: v for k, v in self.__dict__.items() if k != "_provisional"},
                             keep)

    def _counted_aside(self, before: Counters) -> dict:
        """What the counters counted since ``before`` (a copy of them), taken back out of them:
        a provisional sample counts only once confirmed (:meth:`_confirm`)."""
        c, held = self.counters, {}
        for name, was in before.__dict__.items():
            now = getattr(c, name)
            if now != was:
                held[name] = (now - was) if isinstance(was, (int, float)) else now
                setattr(c, name, copy.copy(was))
        return held

    def _confirm(self):
        """The sample taken provisionally stands: what it counted is counted now (a stream
        resumed after a drop-out: ``resumed_after_gap``)."""
        if getattr(self, "_provisional", None) is None:
            return
        _, _, _, content, held = self._provisional
        self._provisional = None
        c = self.counters
        for name, value in held.items():
            was = getattr(c, name)
            if isinstance(was, (int, float)):
                setattr(c, name, was + value)
            else:                                    # max_dnu_per_sample: a maximum
                setattr(c, name, [max(a, b) for a, b in zip(was, value)])
        if not content:
            c.resumed_after_gap += 1

    def pending_horizon_s(self) -> float | None:
        """While a sample far ahead is provisional (:meth:`_settle`): the horizon of the
        stream before it (s), the settled timeline a caller's own clock-jump check must use;
        else None."""
        return None if self._provisional is None else self._provisional[1]

    def _take_ahead(self, t_s, eta_ned) -> Estimate:
        """A new sample far ahead of the stream (:class:`checks.StampGate`): taken as after a
        silence, provisionally (:meth:`_settle`)."""
        before, horizon = self._snapshot(), self.stamps.horizon()
        counted = copy.deepcopy(self.counters)
        self.stamps.t_seen = t_s                     # vouched for now: the gate lets it pass
        est = self.step(t_s, eta_ned)
        self._provisional = (before, horizon, t_s, False, self._counted_aside(counted))
        return est

    def _settle(self, t_s):
        """The sample after one taken provisionally: when it continues the old timeline (after
        the horizon before, further than max_stamp_jump_s behind the provisional stamp), that
        was a single future stamp: back to the state before it, counted ``refused_stamp_jump``
        (or only its content counter); a sample that says nothing of the timeline (a
        non-finite stamp, or one not after the horizon before: a duplicate, an old one) leaves
        it pending; else it stands (a stream resumed after a drop-out, :meth:`_confirm`)."""
        before, horizon, t_ahead, content, _ = self._provisional
        if not math.isfinite(t_s) or t_s <= horizon:
            return
        if t_s < t_ahead - self.config.max_stamp_jump_s:
            self._provisional = None
            self.__dict__.update(before)
            if not content:
                self.counters.refused_stamp_jump += 1
            return
        self._confirm()

    # ---------------------------------------------------------------- the mode table's rules
    def _first(self, t_s, eta_ned) -> Estimate:
        """init: the first sample starts the filter (normal)."""
        self.t_state = t_s
        self._accept_heading(eta_ned[2], eta_ned[2])
        self.last_distinct = eta_ned
        self.t_distinct = t_s
        self._start(eta_ned)
        self.mode = NORMAL
        return self._estimate(t_s)

    def _on_repeat(self, t_s, dt, sample_u) -> Estimate:
        """An identical sample: the freeze test counts it; a mode that dead-reckons repeats
        (frozen, lost) dead-reckons, the others take it as a hold (predict)."""
        run = self.freeze.repeat(lambda: (self._get_state(), self.t_state, self.mode))
        if run + 1 >= self.freeze_run and MODE_TABLE[self.mode].freeze_test:
            # Freeze test: rewind to the first repeat and dead-reckon from there.
            self.counters.freezes += 1
            state, t_snap, _ = self.freeze.snapshot
            self._set_state(state)
            self.t_state = t_snap
            self.mode = FROZEN
            self.dr_since = t_snap
        if MODE_TABLE[self.mode].repeat_reckons:
            self._dead_reckon_to(t_s)
            return self._estimate(t_s)
        # a repeat inside a normal hold carries no new information: predict
        self._measure(dt, sample_u, t_s, new_capture=False)
        return self._estimate(t_s)

    def _recover(self, t_s, psi_in, sample_u, silent) -> Estimate:
        """Recovery (4.10)-(4.11): a new sample after dead reckoning or a silence continues
        from the dead-reckoned state (no jump test): recovering."""
        if silent:
            self.counters.silences += 1
        self._dead_reckon_to(t_s)
        self._reinit_at(sample_u)
        self.mode = RECOVERING
        self.recover_left = self.config.recovery_samples
        self.dr_since = None
        self.jump.run = 0
        self._accept_heading(psi_in, sample_u[2])
        self._set_distinct(sample_u, t_s)
        return self._estimate(t_s)

    def _on_new(self, t_s, dt, psi_in, sample_u) -> Estimate:
        """A new value in normal or recovering: the jump test, the filter update; recovering
        ends after recovery_samples once the pose has caught up."""
        cfg = self.config
        if self.uses_jump_test and cfg.jump_test and self.last_distinct is not None:
            verdict = self.jump.judge(sample_u, self._predicted_from_distinct(t_s))
            if verdict == checks.JumpTest.ACCEPT_JUMP:
                self._reinit_at(sample_u)
                self._set_distinct(sample_u, t_s)
            elif verdict == checks.JumpTest.REFUSE:
                self._dead_reckon_to(t_s, count=False)
                return self._estimate(t_s, accepted=False, reason="jump")
        self._accept_heading(psi_in, sample_u[2])
        self._measure(dt, sample_u, t_s, new_capture=True)
        self._set_distinct(sample_u, t_s)
        if self.mode == RECOVERING:
            self.recover_left -= 1
            e = self.eta_hat_u
            caught_up = (abs(sample_u[0] - e[0]) < cfg.recovery_caught_up_m
                         and abs(sample_u[1] - e[1]) < cfg.recovery_caught_up_m
                         and abs(sample_u[2] - e[2]) < cfg.recovery_caught_up_rad)
            if self.recover_left <= 0 and caught_up:
                self.mode = NORMAL
        return self._estimate(t_s)

    def _silence(self):
        """Silence (no usable message for silence_s): the mode table's ``on_silence``."""
        rule = MODE_TABLE[self.mode]
        if not rule.reckoning:
            self.counters.silences += 1
            self.mode = rule.on_silence
            self.dr_since = self.t_state

    # ---------------------------------------------------------------- internals
    def _accept_heading(self, psi_in, psi_u):
        self._psi_ref, self.psi_unwrapped = psi_in, psi_u

    def _set_distinct(self, sample_u, t_s):
        self.last_distinct = sample_u
        self.t_distinct = t_s
        self.jump.run = 0

    def _predicted_from_distinct(self, t_s) -> tuple:
        """The last distinct sample moved by nu^ (at the estimated heading) to ``t_s``: the
        prediction of the jump test."""
        ld, dt = self.last_distinct, t_s - self.t_distinct
        u, v, r = self.nu_hat
        vx, vy = body_to_ned(self.eta_hat_u[2], u, v)
        return (ld[0] + dt * vx, ld[1] + dt * vy, ld[2] + dt * r)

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

    def _measure(self, dt, sample_u, t_s, new_capture):
        self._update(dt, sample_u, new_capture)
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
        t_last = self.t_last
        if (self.mode == INIT or self.t_state is None or not math.isfinite(t_s)
                or (t_last is not None and t_s <= t_last) or t_s < self.t_state):
            return self._refused(t_s, reason)
        provisional = None
        if self.stamps.far_ahead(t_s):
            # as a new sample far ahead: answered provisionally (:meth:`_settle`)
            provisional = (self._snapshot(), self.stamps.horizon(), t_s, True)
            counted = copy.deepcopy(self.counters)
        self.stamps.t_seen = t_s
        if t_s - t_last > self.config.silence_s:
            self._silence()
        self._dead_reckon_to(t_s, count=MODE_TABLE[self.mode].reckoning)
        est = self._estimate(t_s, accepted=False, reason=reason)
        if provisional is not None:
            self._provisional = provisional + (self._counted_aside(counted),)
        return est

    def _published_velocity(self, t_s, nu):
        """The published velocity never changes faster than the acceleration limits, also when
        the state is rewound at a freeze or re-initialised at a recovery (half as fast,
        recovery_accel_factor, while recovering)."""
        if self._nu_out is None or self._t_out is None:
            return nu
        if t_s > self._t_out:
            cfg = self.config
            scale = (t_s - self._t_out) * cfg.accel_limit_rate_hz
            if self.mode == RECOVERING:
                scale *= cfg.recovery_accel_factor
            return slew(self._nu_out, nu, cfg.accel_limit, scale)
        return self._nu_out

    def _record_velocity_change(self, t_s, nu):
        """counters.max_dnu_per_sample: the largest change of the published velocity per sample
        of accel_limit_rate_hz (the unit of Table 4.3)."""
        if self._nu_out is not None and self._t_out is not None and t_s > self._t_out:
            k = (1.0 / self.config.accel_limit_rate_hz) / (t_s - self._t_out)
            m = self.counters.max_dnu_per_sample
            o = self._nu_out
            # per DOF, written out (every answer)
            x0, x1, x2 = abs(nu[0] - o[0]) * k, abs(nu[1] - o[1]) * k, abs(nu[2] - o[2]) * k
            if x0 > m[0]:
                m[0] = x0
            if x1 > m[1]:
                m[1] = x1
            if x2 > m[2]:
                m[2] = x2

    def _estimate(self, t_s, accepted=True, reason="", answered=True):
        e = self.eta_hat_u
        dr = 0.0 if self.dr_since is None else max(0.0, t_s - self.dr_since)
        nu = tuple(self.nu_hat)
        if self.slews_published:
            nu = self._published_velocity(t_s, nu)
        self._record_velocity_change(t_s, nu)
        if not checks.plausible(e, nu, self.config):
            # never publish a non-finite or impossible state: start again from the next sample
            self.counters.state_resets += 1
            self.reset()
            return Estimate(t_s, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), INIT, False,
                            "state not plausible: estimator reset", answered=False)
        if self._t_out is None or t_s >= self._t_out:
            self._nu_out, self._t_out = nu, t_s
        return Estimate(t_s, (e[0], e[1], ssa(e[2])), nu, self.reported_mode, accepted, reason,
                        dr, answered)

    @property
    def reported_mode(self) -> str:
        """The mode as published: ``learning`` for normal and recovering while the capture
        rate is not known."""
        if self.capture_hz is None and MODE_TABLE[self.mode].shown_learning:
            return LEARNING
        return self.mode

    def _derivative_name(self) -> str:
        return "-"

    def diagnostics(self) -> dict:
        d = self.counters.as_dict()
        lr = self.learner
        d.update(mode=self.reported_mode, kind=self.config.kind,
                 derivative=self._derivative_name(),
                 freeze_threshold=self.freeze_run,
                 variance_test_failed=self.variance.failed,
                 capture_rate_hz=self.capture_hz if self.capture_hz is not None else "learning",
                 capture_rate_learned_hz=lr.rate_hz if lr.rate_hz is not None else "unknown",
                 capture_rate_configured_hz=(self.capture_configured
                                             if self.capture_configured is not None else "auto"),
                 capture_rate_warning=self.rate_warning, capture_rate_changes=lr.changes,
                 capture_holds=lr.evidence(whole=False))
        return d

    # ---------------------------------------------------------------- the filter's hooks
    @abc.abstractmethod
    def _init_state(self): ...

    @abc.abstractmethod
    def _start(self, eta_u): ...

    @abc.abstractmethod
    def _update(self, dt, m, new_capture): ...

    @abc.abstractmethod
    def _predict(self, dt): ...

    @abc.abstractmethod
    def _reinit(self): ...

    def _reinit_at(self, sample_u):
        """Re-initialise on recovery at the new sample (default: (4.10)-(4.11))."""
        self._reinit()

    @abc.abstractmethod
    def _get_state(self): ...

    @abc.abstractmethod
    def _set_state(self, s): ...


class DerivativeFilter(PoseEstimator):
    """Kind ``thesis``: Section 4.3.1's estimator with the derivative filter named by
    ``config.derivative`` - ``tracking`` (default, :func:`.filters.tracking_update`) or
    ``smoothing`` (the thesis' eqs. (4.4)-(4.7), :func:`.filters.smoothing_update`) - and Table
    4.3's limits. The capture-rate learning, the freeze, jump and variance tests, dead reckoning
    and recovery are the frame's (:class:`PoseEstimator`), the same for both derivatives."""

    def _init_state(self):
        cfg = self.config
        # eqs. (4.4)-(4.7) at every sample (derivative smoothing; kind plain) or per capture
        self._per_sample = cfg.derivative == "smoothing"
        self._limited = True              # Table 4.3's limits
        self.eta_f = (0.0, 0.0, 0.0)      # filtered pose (unwrapped heading)
        self.deta_f = (0.0, 0.0, 0.0)     # filtered NED derivative
        self.nu_hat = (0.0, 0.0, 0.0)
        self.eta_hat_u = (0.0, 0.0, 0.0)
        self._since_capture = 0.0         # time since the last capture the filter used
        self._gains_h, self._gains = None, None
        self._gains_cache = {}            # h -> tracking_gains(h, ...) (the config is fixed)
        self._offset = (0.0, 0.0, 0.0)    # published minus filtered pose after a recovery
        self._acc = (0.0, 0.0, 0.0)       # NED acceleration state (tracking, order 3)

    def _derivative_name(self) -> str:
        return self.config.derivative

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
        """Derivative ``tracking`` (the default): the filter once per capture, h (s) after the
        previous one (:func:`.filters.tracking_update`). Not the thesis' filter (that is
        ``smoothing``).

        The thesis' (4.4)-(4.7) smooth the pose and differentiate it at every 100 Hz sample,
        held repeats included: their bandwidth in time depends on the capture rate (a hold of 5
        samples at 20 Hz is differentiated as a step), and the velocity lags by the time
        constants of the two smoothings (about 0.2 s). Here the filtered pose eta_f, its NED
        derivative d(eta_f) and (``tracking_order`` 3, the default) its NED acceleration form a
        tracking filter (alpha-beta-gamma) updated with each new capture only, all poles at
        q = exp(-omega h), omega = ``bandwidth_rad_s`` per DOF of eta_f (x, y, psi). The poles
        are fixed in continuous time, so the filter is the same at any capture rate; with the
        acceleration state the velocity does not lag behind a constant acceleration (the thesis
        filter lags by about 0.2 s, the order-2 filter by 2 / omega).
        nu^ = R(psi_f)^T d(eta_f) (4.7), limited by Table 4.3 per sample of the stream (h
        rate_hz of them per capture); the published velocity is slewed at the per-sample limit
        in between (``_published_velocity``)."""
        cfg = self.config
        if h <= 0.0:
            return
        if h != self._gains_h:
            # the capture interval h is a sum of sample steps: it takes a few values that
            # differ in the last bits (0.02, 0.020000000000000004, ...), so the gains of each
            # are kept (tracking_gains is a pure function of h and the config)
            self._gains_h = h
            g = self._gains_cache.get(h)
            if g is None:
                if len(self._gains_cache) >= 64:
                    self._gains_cache.clear()
                g = self._gains_cache[h] = tracking_gains(h, cfg.bandwidth_rad_s,
                                                          cfg.tracking_order)
            self._gains = g
        ef, d, self._acc, nu = tracking_update(self.eta_f, self.deta_f, self._acc, self.nu_hat,
                                               m, h, self._gains, cfg.accel_limit,
                                               h * cfg.rate_hz)
        o = self._decay_offset(h)
        self.eta_f, self.deta_f, self.nu_hat = ef, d, nu
        self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])

    def _decay_offset(self, dt):
        """The recovery offset (dead-reckoned minus measured pose at the recovery) moved toward
        zero by at most recovery_rate * dt: the published pose absorbs the dead-reckoning error
        gradually, not in a step that would kick the controller."""
        self._offset = decay_offset(self._offset, self.config.recovery_rate, dt)
        return self._offset

    def _update_per_sample(self, dt, m):
        """Derivative ``smoothing``: the thesis' filter, eqs. (4.4)-(4.7)
        (:func:`.filters.smoothing_update`), at every sample (held repeats included), dt (s)
        after the previous one (h = 0.01 s on a 100 Hz stream), a, b per 100 Hz sample and the
        heading unwrapped. Kind ``thesis`` limits the change of nu^ to Table 4.3's per sample
        of accel_limit_rate_hz (scaled by dt) and keeps the limited value in the filter; kind
        ``plain`` has no limits. After a recovery the published pose carries the decaying
        offset of :meth:`_reinit_at`, as with ``tracking``."""
        cfg = self.config
        if self._limited:
            ef, d, nu = smoothing_update(self.eta_f, self.deta_f, self.nu_hat, m, dt, cfg.a,
                                         cfg.b, cfg.accel_limit, dt * cfg.accel_limit_rate_hz)
        else:
            ef, d, nu = smoothing_update(self.eta_f, self.deta_f, self.nu_hat, m, dt, cfg.a,
                                         cfg.b)
        if d is None:
            o = self._offset
            self.eta_f = ef
            self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])
            return
        o = self._decay_offset(dt)
        self.eta_f, self.deta_f, self.nu_hat = ef, d, nu
        self.eta_hat_u = (ef[0] + o[0], ef[1] + o[1], ef[2] + o[2])

    def _predict(self, dt):
        """Dead reckoning (4.8)-(4.9): eta^ = integral of R(psi^) nu^, nu^ held (both
        derivatives; with ``tracking`` order 3, nu^ follows its fading acceleration state)."""
        x, y, p = self.eta_hat_u
        u, v, r = self.nu_hat
        vx, vy = body_to_ned(p, u, v)
        o0 = self._offset
        o = self._decay_offset(dt)
        self.eta_hat_u = (x + dt * vx + o[0] - o0[0], y + dt * vy + o[1] - o0[1],
                          p + dt * r + o[2] - o0[2])
        self._since_capture += dt
        a = self._acc
        if a[0] or a[1] or a[2]:
            # the velocity follows the estimated acceleration between captures; while dead
            # reckoning that acceleration fades with dr_accel_fade_s (a manoeuvre ends)
            k = dt
            if MODE_TABLE[self.mode].reckoning and self.dr_since is not None:
                k *= math.exp(-max(0.0, self.t_state - self.dr_since)
                              / self.config.dr_accel_fade_s)
            au, av = ned_to_body(p, a[0], a[1])
            self.nu_hat = (u + k * au, v + k * av, r + k * a[2])

    def _reinit(self):
        """(4.10)-(4.11): eta_f(n-1) = eta^(n-1), d(eta_f)(n-1) = R(psi^) nu^(n-1)."""
        self.eta_f = self.eta_hat_u
        self.deta_f = deta_from_nu(self.eta_hat_u[2], self.nu_hat)
        self._since_capture = 0.0
        self._offset = (0.0, 0.0, 0.0)
        self._acc = (0.0, 0.0, 0.0)

    def _reinit_at(self, sample_u):
        """(4.10)-(4.11) with the filter restarted at the measurement: d(eta_f) = R(psi^) nu^
        (the dead-reckoned velocity), eta_f = y, and the difference eta^ - y kept as an offset
        of the published pose that decays at recovery_rate. The filter itself is never pulled
        by the dead-reckoning error (a clipped innovation would bias its velocity). The same for
        both derivatives (kind plain re-initialises as (4.10)-(4.11) print)."""
        e = self.eta_hat_u
        # the heading offset wrapped: a heading that came back through +-pi (a flipped rigid
        # body accepted as a persisting jump, and back) differs by 2 pi in the unwrapped
        # heading, which is no offset at all; unwrapped, it would turn the published
        # heading once round at recovery_rate
        self._offset = (e[0] - sample_u[0], e[1] - sample_u[1], ssa(e[2] - sample_u[2]))
        self.eta_f = tuple(sample_u)
        self.deta_f = deta_from_nu(e[2], self.nu_hat)
        self._since_capture = 0.0


class PlainFilter(DerivativeFilter):
    """Kind ``plain``: the lab's original derivative filter, eqs. (4.4)-(4.7) at every sample
    with no limits, no freeze test, no jump test and no slew of the published velocity; a
    recovery re-initialises as (4.10)-(4.11) print. For comparison with kind ``thesis``."""

    uses_freeze_test = False
    uses_jump_test = False
    slews_published = False

    def _init_state(self):
        super()._init_state()
        self._per_sample = True
        self._limited = False

    def _derivative_name(self) -> str:
        return "-"

    def _reinit_at(self, sample_u):
        self._reinit()


class ModelObserver(PoseEstimator):
    """Model-based nonlinear observer (thesis Section 5.1's future work).

        d(eta^) = R(psi^) nu^ + K1 y~
        d(nu^)  = M^-1 (tau + R^T b^ - C(nu^) nu^ - D(nu^) nu^) + R^T K2 y~
        d(b^)   = K3 y~

    y~ = y - eta^ (heading wrapped), K1 = 2 zeta omega, K2 = omega^2 per DOF, K3 the bias gain;
    b^ is a slowly varying NED force. Corrections are applied only when a new capture arrives
    (held repeats carry no new information), scaled by the time since the last new capture (at
    most ``obs_max_correction_s``). Without a measurement (frozen, silent, refused) it predicts
    with the model and the applied force: dead reckoning that knows the thrust.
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
        bx, by, bn = self.b_hat
        t = self.tau_body
        # tau + R(psi)^T b^ written out (not csad_model.frames.ned_to_body): the sum is taken
        # term by term, (tau_x + c b_x) + s b_y, as the observer's published numbers (and the
        # twin-equality references) were made; the helper's (tau_x + (c b_x + s b_y)) differs
        # in the last bit. tests/estimator/test_structure.py holds the two equal to rounding.
        c, s = math.cos(p), math.sin(p)
        fx = t[0] + c * bx + s * by
        fy = t[1] - s * bx + c * by
        a = self.model.nu_dot_xyz(u, v, r, fx, fy, t[2] + bn)
        vx, vy = body_to_ned(p, u, v)
        self.eta_hat_u = (x + dt * vx, y + dt * vy, p + dt * r)
        self.nu_hat = (u + dt * a[0], v + dt * a[1], r + dt * a[2])
        self._t_since_capture += dt

    def _update(self, dt, m, new_capture):
        if dt > 0.0:
            self._predict(dt)
        if not new_capture:
            return
        cfg = self.config
        h = (min(self._t_since_capture, cfg.obs_max_correction_s) if self._t_since_capture > 0.0
             else dt)
        self._t_since_capture = 0.0
        if h <= 0.0:
            return
        e = self.eta_hat_u
        yt = (m[0] - e[0], m[1] - e[1], ssa(m[2] - e[2]))
        w, z, kb = cfg.obs_omega, cfg.obs_zeta, cfg.obs_bias_gain
        k1 = tuple(2.0 * z[i] * w[i] for i in range(3))
        k2 = tuple(w[i] * w[i] for i in range(3))
        cu, cv = ned_to_body(e[2], k2[0] * yt[0], k2[1] * yt[1])
        cn = k2[2] * yt[2]
        self.eta_hat_u = tuple(e[i] + h * k1[i] * yt[i] for i in range(3))
        u, v, r = self.nu_hat
        self.nu_hat = (u + h * cu, v + h * cv, r + h * cn)
        self.b_hat = tuple(self.b_hat[i] + h * kb[i] * yt[i] for i in range(3))

    def _reinit(self):
        self._t_since_capture = 0.0


#: the class of each ``EstimatorConfig.kind``
KIND_CLASSES = {"thesis": DerivativeFilter, "plain": PlainFilter, "observer": ModelObserver}


def make_estimator(config: EstimatorConfig, model=None) -> PoseEstimator:
    """The estimator named by ``config.kind``."""
    try:
        cls = KIND_CLASSES[config.kind]
    except KeyError:
        raise ValueError(f"unknown estimator kind {config.kind!r}; expected one of "
                         f"{', '.join(KIND_CLASSES)}") from None
    return cls(config, model)
