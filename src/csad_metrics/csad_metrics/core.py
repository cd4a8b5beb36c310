"""Performance metrics of Section 2.5 (eqs. 2.87-2.91) and paper eqs. (36)-(40).

No rclpy. ``Metrics.update(t_s, eta, nu, eta_ref, tau, leg)`` once per tick (left-rectangle
sums at the tick, so a recorded run recomputes bit for bit):

    z1   = R^T (eta - eta_ref), heading wrapped           (eq. 2.35)
    e    = |[z1x / 4, z1y / 4, z1psi / (pi/2)]|           (2.87, 2.88)
    IAE  = int |e| dt                                     (2.89)
    IAEW = IAE(t) * int P dt,  P = |nu^T tau|             (2.90)
    IADC = int |d/dt |tau|| dt = sum | |tau_k| - |tau_k-1| |   (2.91, exact for a sampled tau)

``tau`` is the force actually applied (after MRS).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from csad_model import ssa

_INV_HALF_PI = 2.0 / math.pi

LABELS = ("e", "iae", "iaew", "iadc", "energy", "leg")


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


def scaled_error(eta_ned, eta_ref) -> float:
    """e of eqs. (2.87)-(2.88)."""
    psi = eta_ned[2]
    c, s = math.cos(psi), math.sin(psi)
    ex, ey = eta_ned[0] - eta_ref[0], eta_ned[1] - eta_ref[1]
    z1x, z1y, z1p = c * ex + s * ey, -s * ex + c * ey, ssa(eta_ned[2] - eta_ref[2])
    a, b, d = z1x * 0.25, z1y * 0.25, z1p * _INV_HALF_PI
    return math.sqrt(a * a + b * b + d * d)


@dataclass
class Metrics:
    """Running IAE, IAEW, IADC, energy, in total and per leg."""

    total: Totals = field(default_factory=Totals)
    legs: dict = field(default_factory=dict)
    e: float = 0.0
    _t_prev: float | None = None
    _tau_norm_prev: float | None = None
    samples: int = 0

    def update(self, t_s: float, eta_ned, nu_body, eta_ref, tau_body, leg: int = 0) -> float:
        """Add the interval ending at ``t_s``; returns e at this tick."""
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
        return e

    def vector(self, leg: int) -> list[float]:
        """The live metrics, in the order of LABELS."""
        t = self.total
        return [self.e, t.iae, t.iaew, t.iadc, t.energy, float(leg)]

    def summary(self) -> dict:
        return {"total": self.total.as_dict(),
                "legs": {str(k): v.as_dict() for k, v in sorted(self.legs.items())},
                "samples": self.samples}
