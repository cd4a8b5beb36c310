"""The derivative filters of the estimator as pure functions (no state, no clock, no rclpy).

Poses are NED with the heading unwrapped, ``(x, y, psi)`` in m, m, rad; velocities body-frame
``(u, v, r)`` in m/s, m/s, rad/s; NED derivatives ``d(eta)`` in m/s, m/s, rad/s. The classes of
:mod:`.core` hold the state and call these in a fixed order (the offline twin and the node call
the classes, so both compute the same numbers).

* :func:`smoothing_update`: the thesis' filter, eqs. (4.4)-(4.7), at every sample;
* :func:`tracking_gains` / :func:`tracking_update`: the per-capture alpha-beta(-gamma) tracking
  filter (this project's, the default derivative of kind ``thesis``);
* :func:`slew`: Table 4.3's per-sample limit on the change of a velocity;
* :func:`decay_offset`: the recovery offset moved toward zero at a limited rate.
"""
from __future__ import annotations

import math

from csad_model.frames import body_to_ned, ned_to_body


def clamp(x: float, lim: float) -> float:
    """x limited to [-lim, lim] (NaN stays NaN)."""
    return -lim if x < -lim else (lim if x > lim else x)


def slew(prev, new, limits, scale: float) -> tuple:
    """``new`` moved from ``prev`` by at most ``limits[i] * scale`` per component (Table 4.3:
    ``limits`` per sample of the table's rate, ``scale`` the number of such samples)."""
    return (prev[0] + clamp(new[0] - prev[0], limits[0] * scale),
            prev[1] + clamp(new[1] - prev[1], limits[1] * scale),
            prev[2] + clamp(new[2] - prev[2], limits[2] * scale))


def nu_from_deta(psi: float, deta_ned) -> tuple:
    """nu = R(psi)^T d(eta), eq. (4.7)."""
    u, v = ned_to_body(psi, deta_ned[0], deta_ned[1])
    return (u, v, deta_ned[2])


def deta_from_nu(psi: float, nu_body) -> tuple:
    """d(eta) = R(psi) nu, eq. (2.1) (the NED derivative of (4.11) as ERRATA corrects it)."""
    x, y = body_to_ned(psi, nu_body[0], nu_body[1])
    return (x, y, nu_body[2])


def smoothing_update(eta_f, deta_f, nu_prev, m, dt_s: float, a: float, b: float,
                     accel_limit=None, limit_scale: float = 0.0):
    """The thesis' derivative filter, eqs. (4.4)-(4.7), one sample dt_s after the previous:

        eta_f(n)  = a eta_m(n) + (1 - a) eta_f(n-1)                         (4.4)
        d(eta)    = (eta_f(n) - eta_f(n-1)) / h                             (4.5)
        d(eta_f)(n) = b d(eta) + (1 - b) d(eta_f)(n-1)                      (4.6)
        nu^       = R(psi_f)^T d(eta_f)(n)                                  (4.7)

    With ``accel_limit`` the change of nu^ from ``nu_prev`` is limited to ``accel_limit *
    limit_scale`` (Table 4.3) and the limited value is kept in the filter (d(eta_f) = R nu^).
    Returns ``(eta_f, deta_f, nu)``; with dt_s <= 0 only (4.4) is applied and ``deta_f``,
    ``nu`` are None (unchanged)."""
    a1 = 1.0 - a
    f0, f1, f2 = eta_f
    ef = (a * m[0] + a1 * f0, a * m[1] + a1 * f1, a * m[2] + a1 * f2)          # (4.4)
    if dt_s <= 0.0:
        return ef, None, None
    inv = 1.0 / dt_s
    b1 = 1.0 - b
    g0, g1, g2 = deta_f
    d = (b * (ef[0] - f0) * inv + b1 * g0, b * (ef[1] - f1) * inv + b1 * g1,   # (4.5)
         b * (ef[2] - f2) * inv + b1 * g2)                                     # (4.6)
    psi = ef[2]
    nu = nu_from_deta(psi, d)                                                  # (4.7)
    if accel_limit is not None:
        nu = slew(nu_prev, nu, accel_limit, limit_scale)
        d = deta_from_nu(psi, nu)
    return ef, d, nu


def tracking_gains(h_s: float, bandwidth_rad_s, order: int) -> tuple:
    """Per DOF ``(alpha, beta / h, 2 gamma / h^2)`` of the tracking filter with all poles at
    q = exp(-omega h): order 3 alpha = 1 - q^3, gamma = (1 - q)^3 / 2, beta = 2 - 3 q + q^3 -
    gamma; order 2 alpha = 1 - q^2, beta = (1 - q)^2, no acceleration."""
    gains = []
    for w in bandwidth_rad_s:
        q = math.exp(-w * h_s)
        if order == 3:
            g = (1.0 - q) ** 3 / 2.0
            gains.append((1.0 - q ** 3, (2.0 - 3.0 * q + q ** 3 - g) / h_s,
                          2.0 * g / (h_s * h_s)))
        else:
            gains.append((1.0 - q * q, (1.0 - q) * (1.0 - q) / h_s, 0.0))
    return tuple(gains)


def tracking_update(eta_f, deta_f, acc_ned, nu_prev, m, h_s: float, gains, accel_limit,
                    limit_scale: float):
    """One capture of the tracking filter, h_s after the previous capture:

        predicted:  eta_f- = eta_f + h d(eta_f) + h^2/2 dd(eta_f),  d(eta_f)- = ...
        innovation: y~ = y - eta_f-            (heading unwrapped)
        eta_f = eta_f- + alpha y~,  d(eta_f) = d(eta_f)- + (beta / h) y~,
        dd(eta_f) = dd(eta_f) + (2 gamma / h^2) y~

    then nu^ = R(psi_f)^T d(eta_f) (4.7), its change from ``nu_prev`` limited to ``accel_limit
    * limit_scale`` (Table 4.3) and d(eta_f) = R nu^. Returns ``(eta_f, deta_f, acc, nu)``."""
    (a0, k0, j0), (a1, k1, j1), (a2, k2, j2) = gains
    f0, f1, f2 = eta_f
    g0, g1, g2 = deta_f
    c0, c1, c2 = acc_ned
    h = h_s
    hh = 0.5 * h * h
    p = (f0 + h * g0 + hh * c0, f1 + h * g1 + hh * c1, f2 + h * g2 + hh * c2)
    e = (m[0] - p[0], m[1] - p[1], m[2] - p[2])
    ef = (p[0] + a0 * e[0], p[1] + a1 * e[1], p[2] + a2 * e[2])
    d = (g0 + h * c0 + k0 * e[0], g1 + h * c1 + k1 * e[1], g2 + h * c2 + k2 * e[2])
    acc = (c0 + j0 * e[0], c1 + j1 * e[1], c2 + j2 * e[2])
    psi = ef[2]
    nu = slew(nu_prev, nu_from_deta(psi, d), accel_limit, limit_scale)       # (4.7)
    return ef, deta_from_nu(psi, nu), acc, nu


def decay_offset(offset, rate, dt_s: float) -> tuple:
    """The recovery offset (dead-reckoned minus measured pose at the recovery) moved toward
    zero by at most ``rate * dt_s`` per DOF (never past zero)."""
    o = offset
    if o[0] or o[1] or o[2]:
        o = tuple(min(max(0.0, o[i] - rate[i] * dt_s), o[i] + rate[i] * dt_s) if o[i] > 0.0
                  else max(min(0.0, o[i] + rate[i] * dt_s), o[i] - rate[i] * dt_s)
                  for i in range(3))
    return o
