"""Performance metrics of Section 2.5 (eqs. 2.87-2.91) and paper eqs. (36)-(40), and the
per-thruster figures of CSAD's six thrusters (ours, issue #17).

No rclpy. ``Metrics.update(t_s, eta, nu, eta_ref, tau, leg)`` once per tick (sums at the tick,
so a recorded run recomputes bit for bit). The generalized figures are the thesis' and stay the
headline (Tables 3.3, 4.2, 4.5, 4.7 compare with them):

    z1   = R^T (eta - eta_ref), heading wrapped           (eq. 2.35, csad_model.frames)
    e    = |[z1x / 4, z1y / 4, z1psi / (pi/2)]|           (2.87, 2.88)
    IAE  = int |e| dt                                     (2.89)
    IAEW = IAE(t) * int P dt,  P = |nu^T tau|             (2.90)
    IADC = int |d/dt |tau|| dt = sum | |tau_k| - |tau_k-1| |   (2.91, exact for a sampled tau)

``tau`` is the generalized force actually applied (after MRS).

With six thrusters, ``update(..., thrust_n=f, alpha_rad=alpha)`` also takes the allocator's
per-thruster command (``thrusters/command``: open-water thrust f_i in N, azimuth alpha_i in
rad) and adds figures that are **not** the thesis' (they are ours; no table to compare with):

    IADC_f,i     = sum |f_i,k - f_i,k-1|                  (N; total variation of the thrust)
    IADC_alpha,i = sum |ssa(alpha_i,k - alpha_i,k-1)|     (rad; azimuth travel, 0 at fixed angles)
    E_i          = sum P_i,k-1 (t_k - t_k-1)              (J; shaft energy)
    P_i          = 2 pi n_i Q_i = 2 pi K_Q rho D^5 |n_i|^3 (W; n_i and Q_i have the same sign)

with n_i the propeller speed (rev/s) giving f_i in open water, f = K_T rho D^4 n|n|, and
Q = K_Q rho D^5 n|n| (csad_thrusters.config.PropellerConfig: its coefficients and functions).
The shaft energy holds each command from its tick to the next (zero-order hold, as the plant
applies it), so a constant command f for a time T gives exactly P(f) T. The sums over the six
thrusters are reported too. The per-thruster figures depend on the command sequence only (not
on the pose), so a join feeds them to its headline metrics alone.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from csad_model import ssa
from csad_model.config import as_dict
from csad_model.frames import pose_error_body
from csad_thrusters.config import N_THRUSTERS, PropellerConfig

_INV_HALF_PI = 2.0 / math.pi
_TWO_PI = 2.0 * math.pi

LABELS = ("e", "iae", "iaew", "iadc", "energy", "leg")
#: Appended to LABELS on the ``metrics`` topic once per-thruster commands have been seen: the
#: sums over the six thrusters, then per thruster i = 1..6.
THRUSTER_LABELS = ("thrust_iadc", "azimuth_iadc", "shaft_energy",
                   *(f"thrust_iadc_{i}" for i in range(1, N_THRUSTERS + 1)),
                   *(f"azimuth_iadc_{i}" for i in range(1, N_THRUSTERS + 1)),
                   *(f"shaft_energy_{i}" for i in range(1, N_THRUSTERS + 1)))
#: The summary's per-thruster keys (lists of six) and their sums.
THRUSTER_KEYS = ("thrust_iadc_n", "azimuth_iadc_rad", "shaft_energy_j")


@dataclass(slots=True)
class Totals:
    iae: float = 0.0
    energy: float = 0.0
    iadc: float = 0.0
    time_s: float = 0.0
    e_max: float = 0.0

    @property
    def iaew(self) -> float:
        return self.iae * self.energy

    def as_dict(self) -> dict:
        return {"iae": self.iae, "iaew": self.iaew, "iadc": self.iadc, "energy": self.energy,
                "time_s": self.time_s, "e_max": self.e_max}


def _zeros():
    return [0.0] * N_THRUSTERS


@dataclass(slots=True)
class ThrusterTotals:
    """Per-thruster IADC of the thrust (N) and of the azimuth (rad), shaft energy (J)."""

    thrust_iadc_n: list = field(default_factory=_zeros)
    azimuth_iadc_rad: list = field(default_factory=_zeros)
    shaft_energy_j: list = field(default_factory=_zeros)

    def as_dict(self) -> dict:
        out = {}
        for k in THRUSTER_KEYS:
            v = getattr(self, k)
            out[k] = list(v)
            out[k + "_total"] = math.fsum(v)
        return out


def scaled_error(eta_ned, eta_ref) -> float:
    """e of eqs. (2.87)-(2.88) from z1 of eq. (2.35) (csad_model.frames.pose_error_body)."""
    z1x, z1y, z1p = pose_error_body(eta_ned, eta_ref)
    a, b, d = z1x * 0.25, z1y * 0.25, z1p * _INV_HALF_PI
    return math.sqrt(a * a + b * b + d * d)


def shaft_power_w(propeller: PropellerConfig, thrust_n) -> list[float]:
    """P_i = 2 pi n_i Q_i (W) of the six propellers commanded the open-water thrusts
    ``thrust_n`` (N): n_i from f = K_T rho D^4 n|n|, Q = K_Q rho D^5 n|n| (ours, not the
    thesis'; PropellerConfig.n_for_thrust and torque_for_n)."""
    out = []
    for i, f in enumerate(thrust_n):
        n = propeller.n_for_thrust(i, f)
        out.append(_TWO_PI * n * propeller.torque_for_n(i, n))
    return out


def _check_thrusters(thrust_n, alpha_rad):
    if thrust_n is None or alpha_rad is None:
        raise ValueError("per-thruster metrics need both the thrusts and the azimuths")
    if len(thrust_n) != N_THRUSTERS or len(alpha_rad) != N_THRUSTERS:
        raise ValueError(f"per-thruster metrics need {N_THRUSTERS} thrusts and azimuths, got "
                         f"{len(thrust_n)} and {len(alpha_rad)}")
    if not all(math.isfinite(x) for x in (*thrust_n, *alpha_rad)):
        raise ValueError("per-thruster metrics: non-finite thrust or azimuth refused")


def _check_thrusters_fast(thrust_n, alpha_rad):
    """_check_thrusters, cheap when the command is good (the twin's every tick)."""
    if (thrust_n is None or alpha_rad is None or len(thrust_n) != N_THRUSTERS
            or len(alpha_rad) != N_THRUSTERS
            or not math.isfinite(sum(thrust_n) + sum(alpha_rad))):    # inf or nan anywhere
        _check_thrusters(thrust_n, alpha_rad)


@dataclass
class Metrics:
    """Running IAE, IAEW, IADC, energy, in total and per leg; with per-thruster commands also
    the per-thruster IADC and shaft energy (``thrusters``, ``thruster_legs``)."""

    total: Totals = field(default_factory=Totals)
    legs: dict = field(default_factory=dict)
    e: float = 0.0
    _t_prev: float | None = None
    _tau_norm_prev: float | None = None
    samples: int = 0
    propeller: PropellerConfig = field(default_factory=PropellerConfig)
    thrusters: ThrusterTotals | None = None        # None until a per-thruster command is fed
    thruster_legs: dict = field(default_factory=dict)
    _thrust_prev: tuple | None = None
    _alpha_prev: tuple | None = None
    _power_prev: list | None = None
    _t_thr_prev: float | None = None
    _p1: tuple = ()
    _p1_for: PropellerConfig | None = None

    def update(self, t_s: float, eta_ned, nu_body, eta_ref, tau_body, leg: int = 0, *,
               thrust_n=None, alpha_rad=None) -> float:
        """Add the interval ending at ``t_s``; returns e at this tick. ``thrust_n`` and
        ``alpha_rad`` (six each, or both None): the per-thruster command of this tick; a bad
        one raises ValueError before anything is added (the generalized figures included)."""
        thrusters = thrust_n is not None or alpha_rad is not None
        if thrusters:
            _check_thrusters_fast(thrust_n, alpha_rad)
        e = scaled_error(eta_ned, eta_ref)
        t0, t1, t2 = tau_body
        tau_norm = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        power = abs(nu_body[0] * t0 + nu_body[1] * t1 + nu_body[2] * t2)
        leg_tot = self.legs.get(leg)
        if leg_tot is None:
            leg_tot = self.legs[int(leg)] = Totals()
        total = self.total
        if self._t_prev is not None:
            dt = t_s - self._t_prev
            if dt > 0.0:
                de, dp, dc = e * dt, power * dt, abs(tau_norm - self._tau_norm_prev)
                total.iae += de
                total.energy += dp
                total.iadc += dc
                total.time_s += dt
                leg_tot.iae += de
                leg_tot.energy += dp
                leg_tot.iadc += dc
                leg_tot.time_s += dt
        if e > total.e_max:
            total.e_max = e
        if e > leg_tot.e_max:
            leg_tot.e_max = e
        self._t_prev = t_s
        self._tau_norm_prev = tau_norm
        self.e = e
        self.samples += 1
        if thrusters:
            self._add_thrusters(t_s, thrust_n, alpha_rad, leg)
        return e

    def _power_at_1n(self) -> tuple:
        """P_i(1 N) from the propeller's own functions (shaft_power_w), for the hot loop."""
        if self._p1_for is not self.propeller:
            self._p1 = tuple(shaft_power_w(self.propeller, (1.0,) * N_THRUSTERS))
            self._p1_for = self.propeller
        return self._p1

    def update_thrusters(self, t_s: float, thrust_n, alpha_rad, leg: int = 0):
        """The per-thruster figures (module docstring) for the command of the tick at ``t_s``:
        IADC of thrust and azimuth from the previous command, shaft energy of the previous
        command held until ``t_s``. A bad command (not six, non-finite) raises ValueError and
        changes nothing.

        Shaft power in the loop is P_i(f) = P_i(1 N) |f|^(3/2): P = 2 pi K_Q rho D^5 |n|^3 and
        |n| = (|f| / (K_T rho D^4))^(1/2), so P scales as |f|^(3/2); P_i(1 N) comes from
        :func:`shaft_power_w` (the thrusters' functions) and a test holds the two forms equal.
        Written so because the twin calls this at every tick (about 8 times cheaper)."""
        _check_thrusters_fast(thrust_n, alpha_rad)
        self._add_thrusters(t_s, thrust_n, alpha_rad, leg)

    def _add_thrusters(self, t_s: float, thrust_n, alpha_rad, leg: int):
        """update_thrusters after the check."""
        p1 = self._power_at_1n()
        power = [p1[i] * abs(thrust_n[i]) ** 1.5 for i in range(N_THRUSTERS)]
        tot = self.thrusters
        if tot is None:
            tot = self.thrusters = ThrusterTotals()
        leg_tot = self.thruster_legs.get(leg)
        if leg_tot is None:
            leg_tot = self.thruster_legs[int(leg)] = ThrusterTotals()
        alpha = tuple(alpha_rad)
        if self._t_thr_prev is not None:
            dt = t_s - self._t_thr_prev
            if dt > 0.0:
                tp, ap, pp = self._thrust_prev, self._alpha_prev, self._power_prev
                # the running sums bound once (the loop runs every tick)
                tt, te, lt, le = (tot.thrust_iadc_n, tot.shaft_energy_j,
                                  leg_tot.thrust_iadc_n, leg_tot.shaft_energy_j)
                for i in range(N_THRUSTERS):
                    dth = abs(thrust_n[i] - tp[i])
                    den = pp[i] * dt
                    tt[i] += dth
                    te[i] += den
                    lt[i] += dth
                    le[i] += den
                if alpha != ap:
                    ta, la = tot.azimuth_iadc_rad, leg_tot.azimuth_iadc_rad
                    for i in range(N_THRUSTERS):
                        dal = abs(ssa(float(alpha_rad[i]) - ap[i]))
                        ta[i] += dal
                        la[i] += dal
        self._t_thr_prev = t_s
        self._thrust_prev = tuple(thrust_n)
        self._alpha_prev = alpha
        self._power_prev = power

    def vector(self, leg: int) -> list[float]:
        """The live metrics, in the order of LABELS (then THRUSTER_LABELS with thrusters)."""
        t = self.total
        out = [self.e, t.iae, t.iaew, t.iadc, t.energy, float(leg)]
        if self.thrusters is not None:
            d = self.thrusters.as_dict()
            out += [d[k + "_total"] for k in THRUSTER_KEYS]
            for k in THRUSTER_KEYS:
                out += d[k]
        return out

    def labels(self) -> tuple:
        """The labels of :meth:`vector`."""
        return LABELS + THRUSTER_LABELS if self.thrusters is not None else LABELS

    def summary(self) -> dict:
        out = {"total": self.total.as_dict(),
               "legs": {str(k): v.as_dict() for k, v in sorted(self.legs.items())},
               "samples": self.samples}
        if self.thrusters is not None:
            out["thrusters"] = {
                "total": self.thrusters.as_dict(),
                "legs": {str(k): v.as_dict() for k, v in sorted(self.thruster_legs.items())},
                "propeller": as_dict(self.propeller)}      # so that a bag recomputes them
        return out
