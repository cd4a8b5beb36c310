"""The switchable controller core: law + actuator handling, one ``step`` per estimate.

No rclpy: time comes in as an argument, state lives in the object, every field named. The node
(``node.py``) only converts messages and calls :meth:`Controller.step`.

Timing (Sections 2.3.1 and 4.1.3): the core is ticked at the estimate rate (100 Hz). Adaptive
states (L1 predictor, I&I manifold), the command governor and the MRS model advance every tick
with the force actually applied over the last interval; the law's input is sampled and its
output recomputed every ``control_period_s`` (10 Hz) and held in between.

"The force actually applied" (issue 17) is the controller's own output with a generalized-force
plant (``attained.source: applied``), or what the allocator attained for the previous tick after
the thrusters' limits (``attained.source: topic``; :meth:`Controller.set_attained`), so that a
saturated or failed thruster does not wind the adaptation up.

Policies (issue 16) live here, not in the node or the twin: :meth:`Controller.command` takes
the estimate's named state (:class:`EstimateState`); a lost estimate or a refused input
(:class:`ControllerError`) gives a safe step (the force ramps to zero), counted, with its reason
kept for /diagnostics. The core never sees covariances: the node decodes the wire.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import csad_model
from csad_model.frames import body_to_ned, ned_to_body

from .actuators import CommandGovernor, MagnitudeRateSaturation, StepLimiter
from .config import ControlConfig
from .laws import IIAdaptation, L1Adaptation, LowPass, kinematics, nominal_tau

ZERO = (0.0, 0.0, 0.0)

#: How close (s) the stamp of an attained force must be to the previous tick's to answer it
#: (stamps are integer ns; ticks are 10 ms apart).
ATTAINED_STAMP_TOL_S = 1e-6


class EstimateState(enum.Enum):
    """What the estimator says of its estimate, decoded once from the wire by the node
    (``node.estimate_state``: pose variance >= csad_common.msgs.LOST_VARIANCE is ``LOST``)
    or taken from the estimator's mode by the twin (:meth:`from_mode`)."""

    TRACKED = "tracked"     # usable: the laws run on it
    LOST = "lost"           # the estimator has lost the ship: safe step

    @classmethod
    def from_mode(cls, mode: str) -> "EstimateState":
        """The state of an estimator mode name (``csad_estimator``'s ``lost`` is LOST)."""
        return cls.LOST if mode == "lost" else cls.TRACKED


class Demand(NamedTuple):
    """The applied force against ``actuator_limit`` over a diagnostics window."""

    ticks: int                  # ticks in the window
    ticks_over: int             # ticks with |tau_applied| above actuator_limit in some DOF
    peak: tuple                 # peak |tau_applied| per DOF (N, N, N m)


@dataclass(slots=True)
class _DemandWindow:
    ticks: int = 0
    ticks_over: int = 0
    peak: list = field(default_factory=lambda: [0.0, 0.0, 0.0])


class Target(NamedTuple):
    """eta_t and its first two derivatives, NED (m, rad; per s; per s^2). Immutable."""

    eta: tuple = ZERO
    deta: tuple = ZERO
    ddeta: tuple = ZERO


@dataclass(slots=True)
class ControlOutput:
    tau_applied: tuple
    tau_desired: tuple
    reference: tuple | None          # eta_i when the governor is on
    law_updated: bool
    safe: bool = False               # ramping to zero (stale or lost estimate, refused input)
    info: dict = field(default_factory=dict)
    reason: str = ""                 # why a safe step (empty otherwise)


class ControllerError(ValueError):
    """A refused input or configuration (unknown law, non-finite state, time going back)."""


def _finite(*vecs) -> bool:
    # one isfinite on the sum: NaN and +-inf propagate through a sum of floats
    acc = 0.0
    for v in vecs:
        acc += v[0] + v[1] + v[2]
    return math.isfinite(acc)


class Controller:
    """NP-NV / NP-LV / L1 / I&I with none / MRS / CG / MRS+CG, switchable while running."""

    def __init__(self, config: ControlConfig, model=None):
        self.config = config
        self.model = model if model is not None else csad_model.load(config.vessel)
        if not getattr(self.model, "symmetric", True):
            raise ControllerError(f"model '{self.model.params.name}' has a non-symmetric M: "
                                  "allowed for a plant, refused for a controller (the Lyapunov "
                                  "designs need M = M^T)")
        self.me = self.model.m_entries()
        self._set_flags(config)
        self._build_parts(config)
        self.t_prev: float | None = None
        self.t_law: float | None = None
        self.tau_c = ZERO
        self.tau_applied = ZERO
        self.tau_desired = ZERO
        self.limiter = StepLimiter()
        self.switches = 0
        self.resets = 0
        self._safe = False
        self.safe_reason = ""                     # why the last answer was a safe step
        self.lost = 0                             # answers to a lost estimate
        self.law_errors = 0                       # inputs refused by the core (ControllerError)
        self.safe_steps = 0                       # safe steps, for any reason
        self.attained_used = 0                    # ticks integrated with the attained force
        self.attained_missing = 0                 # ... with the applied one: none arrived
        self.attained_refused = 0                 # non-finite attained forces refused
        self._attained = None                     # (tau_body, t_s) of the last attained force
        self.over_limit_ticks = 0                 # applied force above actuator_limit (total)
        self._window = _DemandWindow()

    def _set_flags(self, cfg):
        """The configuration's choices the tick reads, looked up once per configuration (the
        config is frozen; :meth:`reconfigure` calls this again)."""
        self._law = cfg.law
        self._uses_cg = cfg.uses_cg
        self._uses_mrs = cfg.uses_mrs
        self._lp_on = cfg.law == "l1" and cfg.l1.lp_cutoff_hz > 0.0
        self._attained_topic = cfg.attained.source == "topic"

    def _build_parts(self, cfg):
        self.l1 = L1Adaptation(self.model, cfg.l1)
        self.ii = IIAdaptation(self.model, cfg.ii)
        self.mrs = MagnitudeRateSaturation(cfg.mrs, cfg.control_period_s)
        self.cg = CommandGovernor(cfg.cg)
        self.lp = LowPass(cfg.l1.lp_cutoff_hz)

    # ------------------------------------------------------------------ configuration
    def reconfigure(self, config: ControlConfig, eta_ned=None, nu_body=None):
        """Switch law, handling or gains while running, bumplessly.

        Adaptive states of a newly selected law start from the current data (predictor on the
        last measurement, w^ = 0, phi^ nominal); the MRS state starts from the force being
        applied; without MRS the applied force then moves towards the new law's force by at most
        ``switch_step_fraction * sat_m`` per tick.

        ``config`` is valid by construction (``csad_model.config.build`` and the node's
        parameter sets check every choice and range, in one place); nothing is checked here.
        """
        if config.vessel != self.config.vessel:
            self.model = csad_model.load(config.vessel)
            self.me = self.model.m_entries()
        old = self.config
        self.config = config
        self._set_flags(config)
        law_changed = config.law != old.law
        self._build_parts_keep(old, config)
        if law_changed or config.handling != old.handling:
            self.switches += 1
            if eta_ned is not None and nu_body is not None:
                self._start_law(eta_ned, nu_body, law_changed, old)
            self.t_law = None                     # recompute the law on the next tick
            if not config.uses_mrs:
                self.limiter.start(tuple(config.switch_step_fraction * m
                                         for m in config.mrs.sat_m))

    def _build_parts_keep(self, old, new):
        """Rebuild parts whose gains changed, keeping states where it makes sense."""
        if new.l1.lp_cutoff_hz != old.l1.lp_cutoff_hz:
            self.lp = LowPass(new.l1.lp_cutoff_hz)
        if new.l1 != old.l1 or new.vessel != old.vessel:
            st = (self.l1.eta_hat, self.l1.nu_hat, self.l1.w_hat)
            self.l1 = L1Adaptation(self.model, new.l1)
            self.l1.reset(st[0], st[1], st[2])
        if new.ii != old.ii or new.vessel != old.vessel:
            th = self.ii.phi_hat
            self.ii = IIAdaptation(self.model, new.ii)
            self.ii.reset(th)
        if (new.mrs != old.mrs or new.control_period_s != old.control_period_s
                or (new.uses_mrs and not old.uses_mrs)):
            self.mrs = MagnitudeRateSaturation(new.mrs, new.control_period_s)
            self.mrs.reset(self.tau_applied, self.tau_c)
        if new.cg != old.cg:
            eta_i, deta_i = self.cg.eta_i, self.cg.deta_i
            started = self.cg.started
            self.cg = CommandGovernor(new.cg)
            self.cg.eta_i, self.cg.deta_i, self.cg.started = eta_i, deta_i, started

    def _start_law(self, eta_ned, nu_body, law_changed, old):
        cfg = self.config
        if law_changed and cfg.law == "l1":
            self.l1.reset(eta_ned, nu_body)
        if law_changed and cfg.law == "ii":
            self.ii.reset()
        if cfg.uses_cg and not old.uses_cg:
            self.cg.reset(eta_ned)
        if cfg.uses_mrs:
            self.mrs.reset(self.tau_applied, self.tau_applied)

    def reset(self, eta_ned=ZERO, nu_body=ZERO):
        """Forget the run: adaptive states from the data, zero force."""
        self._build_parts(self.config)
        self.l1.reset(eta_ned, nu_body)
        self.cg.reset(eta_ned)
        self.mrs.reset(ZERO)
        self.tau_c = self.tau_applied = self.tau_desired = ZERO
        self.t_prev = self.t_law = None
        self.limiter = StepLimiter()
        self._safe = False
        self.resets += 1

    # ------------------------------------------------------------------ the tick
    def step(self, t_s: float, eta_ned, nu_body, target: Target) -> ControlOutput:
        """One tick at time ``t_s`` (s) with the estimated pose and velocity and the target."""
        eta = (float(eta_ned[0]), float(eta_ned[1]), float(eta_ned[2]))
        nu = (float(nu_body[0]), float(nu_body[1]), float(nu_body[2]))
        if not _finite(eta, nu, target.eta, target.deta, target.ddeta) or not math.isfinite(t_s):
            raise ControllerError("non-finite estimate or target refused")
        cfg = self.config
        law = self._law
        if self.t_prev is None:
            dt = 0.0
            self.l1.reset(eta, nu, self.l1.w_hat)
            if not self.cg.started:
                self.cg.reset(eta)
            self.mrs.reset(self.tau_applied, None)
        else:
            dt = t_s - self.t_prev
            if dt <= 0.0:
                raise ControllerError(f"time went back or stood still: t={t_s:.6f} s after "
                                      f"{self.t_prev:.6f} s")
            if dt > cfg.max_dt_s:
                # A long gap: the predictor and governor integrate from the data again.
                self.l1.reset(eta, nu, self.l1.w_hat)
                self.cg.reset(eta)
                self.resets += 1
                dt = 0.0
        if self._safe:
            # Coming back from a safe stop: adaptive states from the data, bumpless.
            self.l1.reset(eta, nu, (0.0, 0.0, 0.0))
            self.cg.reset(eta)
            self.mrs.reset(self.tau_applied, None)
            self.lp.reset()
            self.t_law = None
            self._safe = False
            if not self._uses_mrs:
                self.limiter.start(tuple(cfg.switch_step_fraction * m for m in cfg.mrs.sat_m))
        t_before = self.t_prev
        self.t_prev = t_s
        applied_before = self.tau_applied
        # the force that acted over the last interval: the attained one when it is the source
        acted = self._acted(applied_before, t_before) if dt > 0.0 else applied_before
        psi = eta[2]

        # -- adaptation over the last interval, with the force that acted
        if dt > 0.0 and law == "l1":
            self.l1.step(dt, eta, nu, acted)

        # -- reference: target, or the governed reference
        uses_cg = self._uses_cg
        if uses_cg:
            if dt > 0.0:
                # the rate of the last tick, held by the governor (zero after its reset)
                self.cg.step(dt, self.cg.deta_i)
            dx, dy = body_to_ned(psi, nu[0], nu[1])
            d_i, dd_i, q, dq = self.cg.rates(eta, (dx, dy, nu[2]),
                                             (target.eta, target.deta, target.ddeta))
            self.cg.deta_i = d_i
            ref, dref, ddref = self.cg.eta_i, d_i, dd_i
        else:
            ref, dref, ddref, q, dq = target.eta, target.deta, target.ddeta, ZERO, ZERO

        due = self.t_law is None or (t_s - self.t_law) >= cfg.control_period_s - 1e-9
        info = {}
        if due or law == "ii":
            z1, alpha, dalpha, _ = kinematics(eta, nu, ref, dref, ddref, cfg.nominal, q, dq)
            z2 = (nu[0] - alpha[0], nu[1] - alpha[1], nu[2] - alpha[2])
            if law == "ii" and dt > 0.0:
                self.ii.step(dt, nu, psi, z2, dalpha, acted)
            if due:
                if law in ("npnv", "nplv"):
                    tau, _ = nominal_tau(self.model, self.me, nu, alpha, dalpha, cfg.nominal,
                                         linear=law == "nplv")
                elif law == "l1":
                    tau, _ = nominal_tau(self.model, self.me, nu, alpha, dalpha, cfg.nominal,
                                         linear=False)
                    # tau - R^T w^ (eq. 2.62: the NED disturbance estimate in the body frame)
                    bwx, bwy = ned_to_body(psi, self.l1.w_hat[0], self.l1.w_hat[1])
                    tau = (tau[0] - bwx, tau[1] - bwy, tau[2] - self.l1.w_hat[2])
                else:
                    tau = self.ii.tau(nu, psi, z2, dalpha, cfg.nominal)
                if not _finite(tau):
                    raise ControllerError("the law produced a non-finite force; states reset")
                self.tau_c = tau
                self.t_law = t_s
            info["z1"] = z1

        # -- the L1 LP variant: the control input low-pass filtered at the tick
        tau_in = self.tau_c
        if self._lp_on:
            if self.lp.y is None:
                self.lp.reset(applied_before)     # bumpless: from the force being applied
            tau_in = self.lp.step(dt, self.tau_c)
        else:
            self.lp.reset()

        # -- actuator handling
        if self._uses_mrs:
            if acted is not applied_before:
                self.mrs.condition(applied_before, acted)
            applied = self.mrs.step(dt, tau_in) if dt > 0.0 else self.mrs.output
        else:
            applied = tau_in
        applied = self.limiter.apply(applied_before, applied)
        self.tau_applied = applied
        self._check_demand(applied)
        self.tau_desired = self.tau_c
        return ControlOutput(applied, self.tau_c, self.cg.eta_i if uses_cg else None,
                             due, False, info)

    # ------------------------------------------------------------------ the policies
    def command(self, t_s: float, eta_ned, nu_body, target: Target, *,
                estimate: EstimateState = EstimateState.TRACKED) -> ControlOutput:
        """The answer to one estimate: the policy "lost or refused -> safe step" in one place.

        ``estimate`` is the estimate's named state. LOST gives a safe step (counted in
        ``lost``); a :class:`ControllerError` from :meth:`step` (non-finite input, time going
        back, a non-finite law output) gives a safe step (counted in ``law_errors``). The
        reason is kept in ``safe_reason`` (and in the output) until a normal answer clears it.
        The node and the twin both call this, in the same order.
        """
        if estimate is EstimateState.LOST:
            self.lost += 1
            return self.safe_step(t_s, "estimator reports the estimate lost")
        try:
            out = self.step(t_s, eta_ned, nu_body, target)
        except ControllerError as exc:
            self.law_errors += 1
            return self.safe_step(t_s, str(exc))
        self.safe_reason = ""
        return out

    def set_attained(self, tau_body, t_s: float) -> None:
        """The force the thrusters attained (the allocator's ``control/tau_attained``) for the
        answer stamped ``t_s`` (s). With ``attained.source: topic`` the next tick integrates
        L1's predictor, I&I's adaptation and the MRS state with it instead of the applied
        force; a force stamped otherwise than the previous tick is not used. A non-finite force
        or stamp is refused (counted in ``attained_refused``): integrated, it would turn L1's
        w^ or I&I's phi^ non-finite for good (every later answer a safe step)."""
        tau = (float(tau_body[0]), float(tau_body[1]), float(tau_body[2]))
        if not _finite(tau) or not math.isfinite(t_s):
            self.attained_refused += 1
            return
        self._attained = (tau, float(t_s))

    def attained_pending(self) -> bool:
        """True when the attained force is the source and the one answering the last tick has
        not arrived yet (the lockstep node waits for it, so the DDS run equals the twin)."""
        if self.config.attained.source != "topic" or self.t_prev is None:
            return False
        a = self._attained
        return a is None or abs(a[1] - self.t_prev) > ATTAINED_STAMP_TOL_S

    def _acted(self, applied_before, t_before):
        """The force that acted over the interval after the tick at ``t_before``."""
        if not self._attained_topic:
            return applied_before
        a = self._attained
        if a is not None and t_before is not None and abs(a[1] - t_before) <= ATTAINED_STAMP_TOL_S:
            self.attained_used += 1
            return a[0]
        self.attained_missing += 1            # none for that tick: the applied force instead
        return applied_before

    def _check_demand(self, tau):
        """Count a force above what the thrusters give (``actuator_limit``; issue 10.6)."""
        w = self._window
        w.ticks += 1
        pk = w.peak
        l0, l1, l2 = self.config.actuator_limit
        t0, t1, t2 = tau
        # per DOF, written out: |tau_i| against the peak and the limit
        a0 = t0 if t0 >= 0.0 else -t0
        a1 = t1 if t1 >= 0.0 else -t1
        a2 = t2 if t2 >= 0.0 else -t2
        if a0 > pk[0]:
            pk[0] = a0
        if a1 > pk[1]:
            pk[1] = a1
        if a2 > pk[2]:
            pk[2] = a2
        if (l0 > 0.0 and a0 > l0) or (l1 > 0.0 and a1 > l1) or (l2 > 0.0 and a2 > l2):
            w.ticks_over += 1
            self.over_limit_ticks += 1

    def take_demand(self) -> Demand:
        """The applied force against ``actuator_limit`` since the last call."""
        w = self._window
        self._window = _DemandWindow()
        return Demand(w.ticks, w.ticks_over, tuple(w.peak))

    def safe_step(self, t_s: float, reason: str = "safe stop") -> ControlOutput:
        """Ramp the applied force to zero (stale or lost estimate, refused input): at sat_r with
        MRS, else at ``switch_step_fraction * sat_m`` per tick. Adaptive states are frozen.
        Counted in ``safe_steps``; ``reason`` is kept in ``safe_reason``."""
        cfg = self.config
        dt = 0.0 if self.t_prev is None else max(0.0, t_s - self.t_prev)
        self.t_prev = t_s if self.t_prev is None else max(self.t_prev, t_s)
        if cfg.uses_mrs:
            steps = tuple(r * cfg.mrs.rate_factor * dt for r in cfg.mrs.sat_r)
        else:
            steps = tuple(cfg.switch_step_fraction * m for m in cfg.mrs.sat_m)
        self.tau_applied = tuple(
            math.copysign(max(0.0, abs(x) - steps[i]), x) for i, x in enumerate(self.tau_applied))
        self.tau_c = ZERO
        self._safe = True
        self.safe_steps += 1
        self.safe_reason = reason
        return ControlOutput(self.tau_applied, ZERO, None, False, True, {}, reason)

    # ------------------------------------------------------------------ health
    def diagnostics(self) -> dict:
        cfg = self.config
        d = {"law": cfg.law, "handling": cfg.handling, "switches": self.switches,
             "resets": self.resets, "safe_stop": self._safe,
             "safe_steps": self.safe_steps, "lost": self.lost, "law_errors": self.law_errors,
             "over_limit_ticks": self.over_limit_ticks, "attained_source": cfg.attained.source}
        if cfg.attained.source == "topic":
            d["attained_used"] = self.attained_used
            d["attained_missing"] = self.attained_missing
            d["attained_refused"] = self.attained_refused
        if cfg.law == "l1":
            d["w_hat_ned"] = self.l1.w_hat
            d["w_hat_at_bound"] = self.l1.saturated
        if cfg.law == "ii":
            d["phi_hat"] = self.ii.phi_hat
            d["theta_at_bound"] = self.ii.saturated
            d["phi_hat_at_bound"] = self.ii.phi_at_bound
            d["phi_hat_bound_ticks"] = self.ii.bound_ticks
        if cfg.uses_mrs:
            d["mrs_delta"] = self.mrs.delta
        if cfg.uses_cg:
            d["eta_i"] = self.cg.eta_i
        return d
