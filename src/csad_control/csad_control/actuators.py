"""Actuator handling: magnitude-rate saturation (eq. 2.34) and the command governor (2.26-2.33)."""
from __future__ import annotations

from csad_model import ssa


#: Smallest difference (N, N m) between the attained and the applied force that counts as
#: "the thrusters gave something else": far above an unsaturated allocation's rounding (1e-15),
#: far below any thrust that matters (the CSAD's thrusters give 1.5 N at most).
ATTAINED_TOL = 1e-6


def _clip(x, lim):
    return -lim if x < -lim else (lim if x > lim else x)


class MagnitudeRateSaturation:
    """MRS model, eq. (2.34) / paper eq. (24), discretised at the tick:

        d(delta) = sat_r(d(tau_c) + K (tau_c - delta)),   tau_mrs = sat_m(delta)

    The state delta may exceed the magnitude bound; the output never does, and it never
    changes by more than sat_r * dt in a tick.

    d(tau_c), issue 12.4. The law output tau_c is recomputed at 10 Hz and held; the MRS runs at
    the 100 Hz tick (Section 2.3.1: "the state prediction runs at 100 Hz while the control
    system runs at 10 Hz"). Two readings of d(tau_c):

    - ``held`` (default): the backward difference at the tick of the held signal, as a
      derivative block after a zero-order hold computes it: zero between law updates and one
      spike of (change / tick) at each update, which sat_r clips. The MRS then acts as a rate
      limiter towards tau_c, and the control signal is smoother and smaller than the law's:
      the thesis' evidence is this reading's. Its text says the MRS "contributes to a smoother
      and amplitude-wise smaller control signal" (paper, Fig. 7; the control-input Figures
      4.36/4.39 of Chapter 4 are described the same way) and its tables have MRS lower the
      wear IADC: 62 -> 41 (Table 3.3, L1), 61 -> 46 (I&I), 127 -> 97 (Table 4.7), and for
      session 2 it states that L1-MRS "has reduced control rate metric IADC ... than the
      nominal NP-NV" (97 against 107). Measured (twin, lab2, seed 1): L1-MRS IADC 90 held,
      191 spread, against NP-NV 148 and unconstrained L1 167; IAE 47.7 vs 48.1. Spread, the
      MRS would raise L1's wear above the unconstrained law's; only the held reading keeps
      L1-MRS below NP-NV (thesis_sim: 104 held, 214 spread, unconstrained 392).
    - ``spread``: each change of tau_c spread over the control period as a constant rate
      (change / control_period_s) until the next update: d(tau_c) as the slope of the
      piecewise-linear signal. Kept as an option.
    """

    __slots__ = ("sat_m", "sat_r", "K", "delta", "_tau_c_prev", "_spread", "_period",
                 "_rate")

    def __init__(self, cfg, control_period_s: float = 0.1):
        self.sat_m = cfg.sat_m
        self.sat_r = tuple(r * cfg.rate_factor for r in cfg.sat_r)
        self.K = cfg.K
        self.delta = (0.0, 0.0, 0.0)
        self._tau_c_prev = None
        self._spread = cfg.tau_c_rate == "spread"
        self._period = float(control_period_s)
        self._rate = (0.0, 0.0, 0.0)

    def reset(self, tau_applied=(0.0, 0.0, 0.0), tau_c=None):
        """Bumpless start: the state takes the force being applied."""
        self.delta = tuple(float(x) for x in tau_applied)
        self._tau_c_prev = None if tau_c is None else tuple(float(x) for x in tau_c)
        self._rate = (0.0, 0.0, 0.0)

    def condition(self, tau_applied, tau_attained, tol: float = ATTAINED_TOL):
        """Anti-windup on the attained force (issue 17): where the thrusters attained
        something else than the force applied (by more than ``tol``), the state takes the
        attained force, so that delta does not run on past what the actuators give (the
        "conditioning" of the state on the real actuator output). Where they agree (within
        ``tol``: an unsaturated allocation reproduces the force to rounding), nothing changes,
        so delta may still exceed sat_m by the MRS's own design."""
        d0, d1, d2 = self.delta
        a0, a1, a2 = tau_attained
        p0, p1, p2 = tau_applied
        # per DOF, written out (every tick with the attained force as the source)
        self.delta = (a0 if abs(a0 - p0) > tol else d0, a1 if abs(a1 - p1) > tol else d1,
                      a2 if abs(a2 - p2) > tol else d2)

    @property
    def output(self):
        d, m = self.delta, self.sat_m
        return (_clip(d[0], m[0]), _clip(d[1], m[1]), _clip(d[2], m[2]))

    def step(self, dt_s, tau_c):
        prev = self._tau_c_prev if self._tau_c_prev is not None else tau_c
        self._tau_c_prev = tau_c
        d, K, sr = self.delta, self.K, self.sat_r
        if self._spread and dt_s > 0.0:
            if tau_c != prev:                     # a law update: its slope until the next
                inv = 1.0 / self._period
                self._rate = ((tau_c[0] - prev[0]) * inv, (tau_c[1] - prev[1]) * inv,
                              (tau_c[2] - prev[2]) * inv)
            q = self._rate
            r0 = _clip(q[0] + K[0] * (tau_c[0] - d[0]), sr[0])
            r1 = _clip(q[1] + K[1] * (tau_c[1] - d[1]), sr[1])
            r2 = _clip(q[2] + K[2] * (tau_c[2] - d[2]), sr[2])
        elif dt_s > 0.0:
            inv = 1.0 / dt_s
            r0 = _clip((tau_c[0] - prev[0]) * inv + K[0] * (tau_c[0] - d[0]), sr[0])
            r1 = _clip((tau_c[1] - prev[1]) * inv + K[1] * (tau_c[1] - d[1]), sr[1])
            r2 = _clip((tau_c[2] - prev[2]) * inv + K[2] * (tau_c[2] - d[2]), sr[2])
        else:
            r0 = _clip(K[0] * (tau_c[0] - d[0]), sr[0])
            r1 = _clip(K[1] * (tau_c[1] - d[1]), sr[1])
            r2 = _clip(K[2] * (tau_c[2] - d[2]), sr[2])
        self.delta = (d[0] + dt_s * r0, d[1] + dt_s * r1, d[2] + dt_s * r2)
        return self.output


class CommandGovernor:
    """Governed reference eta_i, eqs. (2.26)-(2.33) in the ERRATA reading (z0 = eta_i - eta_t):

        d(eta_i)  = d(eta_t) + K_a (eta - eta_i) - K_b (eta_i - eta_t)
        dd(eta_i) = dd(eta_t) + K_a (d(eta) - d(eta_i)) - K_b (d(eta_i) - d(eta_t))

    and the controller's alpha gets the extra term -R^T K_a z0 (``q`` of laws.kinematics),
    which cancels the cross terms of V0 + V1. Heading differences are wrapped with ssa.
    """

    __slots__ = ("K_a", "K_b", "eta_i", "deta_i", "started")

    def __init__(self, cfg):
        self.K_a = cfg.K_a
        self.K_b = cfg.K_b
        self.eta_i = (0.0, 0.0, 0.0)
        self.deta_i = (0.0, 0.0, 0.0)
        self.started = False

    def reset(self, eta_ned):
        """Start the governed reference at the ship's pose (a bumpless start); the rate state
        ``deta_i`` (with which the next tick integrates) is cleared."""
        self.eta_i = tuple(float(x) for x in eta_ned)
        self.deta_i = (0.0, 0.0, 0.0)
        self.started = True

    @staticmethod
    def _diff(a, b):
        return (a[0] - b[0], a[1] - b[1], ssa(a[2] - b[2]))

    def rates(self, eta_ned, deta_ned, target):
        """(d eta_i, dd eta_i, q = K_a z0, dq = K_a dz0) for the present state."""
        eta_t, deta_t, ddeta_t = target
        e_si = self._diff(eta_ned, self.eta_i)
        z0 = self._diff(self.eta_i, eta_t)
        ka, kb = self.K_a, self.K_b
        d_i = tuple(deta_t[k] + ka[k] * e_si[k] - kb[k] * z0[k] for k in range(3))
        dd_i = tuple(ddeta_t[k] + ka[k] * (deta_ned[k] - d_i[k]) - kb[k] * (d_i[k] - deta_t[k])
                     for k in range(3))
        dz0 = tuple(d_i[k] - deta_t[k] for k in range(3))
        q = tuple(ka[k] * z0[k] for k in range(3))
        dq = tuple(ka[k] * dz0[k] for k in range(3))
        return d_i, dd_i, q, dq

    def step(self, dt_s, d_i):
        """Integrate eta_i over dt_s with the rate computed by :meth:`rates`."""
        e = self.eta_i
        self.eta_i = (e[0] + dt_s * d_i[0], e[1] + dt_s * d_i[1], ssa(e[2] + dt_s * d_i[2]))
        self.deta_i = tuple(d_i)


class StepLimiter:
    """Bumpless transfer after a switch: the applied force moves towards the new law's force by
    at most ``max_step`` per tick (per DOF) until it has caught up."""

    __slots__ = ("active", "max_step")

    def __init__(self):
        self.active = False
        self.max_step = (0.0, 0.0, 0.0)

    def start(self, max_step):
        self.active = True
        self.max_step = tuple(max_step)

    def apply(self, prev, new):
        if not self.active:
            return new
        out = tuple(prev[i] + _clip(new[i] - prev[i], self.max_step[i]) for i in range(3))
        if out == tuple(new):
            self.active = False
        return out
