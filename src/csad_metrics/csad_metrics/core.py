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

LABELS = ("e", "iae", "iaew", "iadc", "energy", "leg")


@dataclass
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
    return math.sqrt((z1x / 4.0) ** 2 + (z1y / 4.0) ** 2 + (z1p / (math.pi / 2.0)) ** 2)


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
        tau_norm = math.sqrt(tau_body[0] ** 2 + tau_body[1] ** 2 + tau_body[2] ** 2)
        power = abs(nu_body[0] * tau_body[0] + nu_body[1] * tau_body[1] + nu_body[2] * tau_body[2])
        leg_tot = self.legs.setdefault(int(leg), Totals())
        if self._t_prev is not None:
            dt = t_s - self._t_prev
            if dt > 0.0:
                for tot in (self.total, leg_tot):
                    tot.iae += abs(e) * dt
                    tot.energy += power * dt
                    tot.iadc += abs(tau_norm - self._tau_norm_prev)
                    tot.time_s += dt
        for tot in (self.total, leg_tot):
            tot.e_max = max(tot.e_max, e)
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
