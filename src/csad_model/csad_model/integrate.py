"""Integration of the vessel model: eta_dot = R(psi) nu (2.1) and nu_dot of (3.1).

``rk4_step`` works on floats (the hot path of every simulation); ``step`` is the array form.
"""
from __future__ import annotations

import math

import numpy as np

from .frames import body_to_ned


def _deriv(model, x, y, psi, u, v, r, tau, unc, w):
    """(eta_dot, nu_dot) of eqs. (2.1) and (3.1) at one state, floats."""
    a, b, d = model.nu_dot_xyz(u, v, r, tau[0], tau[1], tau[2], unc[0], unc[1], unc[2],
                               w[0], w[1], w[2])
    return (*body_to_ned(psi, u, v), r, a, b, d)


def rk4_step(model, state, tau_body, dt_s, unc=(1.0, 1.0, 1.0), w_body=(0.0, 0.0, 0.0)):
    """One classical Runge-Kutta step of the full state (x, y, psi, u, v, r), floats in and out.

    eta_dot = R(psi) nu (2.1), nu_dot of (3.1). ``tau_body`` and ``w_body`` are held constant
    over the step (zero-order hold, as the thrusters hold a command); ``unc`` is
    (delta, sigma, rho) of eq. (3.1). Written out stage by stage: it is the simulators' hot path.

    R(psi) is inlined here (``c * u - s * v, s * u + c * v``) rather than a call to
    :func:`csad_model.frames.body_to_ned`: four calls fewer per step in the loop that every
    simulation spends its time in. It is the same expression operation for operation, and
    ``tests/model/test_model.py::test_rk4_inlined_rotation_is_frames_body_to_ned`` holds the two
    equal bit for bit.
    """
    f = model.nu_dot_xyz
    cos, sin = math.cos, math.sin
    x, y, p, u, v, r = state
    tx, ty, tn = tau_body
    dl, sg, rh = unc
    wx, wy, wn = w_body
    h = dt_s
    h2 = 0.5 * h
    c, s = cos(p), sin(p)
    x1, y1 = c * u - s * v, s * u + c * v
    a1, b1, d1 = f(u, v, r, tx, ty, tn, dl, sg, rh, wx, wy, wn)
    p2, u2, v2, r2 = p + h2 * r, u + h2 * a1, v + h2 * b1, r + h2 * d1
    c, s = cos(p2), sin(p2)
    x2, y2 = c * u2 - s * v2, s * u2 + c * v2
    a2, b2, d2 = f(u2, v2, r2, tx, ty, tn, dl, sg, rh, wx, wy, wn)
    p3, u3, v3, r3 = p + h2 * r2, u + h2 * a2, v + h2 * b2, r + h2 * d2
    c, s = cos(p3), sin(p3)
    x3, y3 = c * u3 - s * v3, s * u3 + c * v3
    a3, b3, d3 = f(u3, v3, r3, tx, ty, tn, dl, sg, rh, wx, wy, wn)
    p4, u4, v4, r4 = p + h * r3, u + h * a3, v + h * b3, r + h * d3
    c, s = cos(p4), sin(p4)
    x4, y4 = c * u4 - s * v4, s * u4 + c * v4
    a4, b4, d4 = f(u4, v4, r4, tx, ty, tn, dl, sg, rh, wx, wy, wn)
    h6 = h / 6.0
    return (x + h6 * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
            y + h6 * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
            p + h6 * (r + 2.0 * r2 + 2.0 * r3 + r4),
            u + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            v + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            r + h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4))


def euler_step(model, state, tau_body, dt_s, unc=(1.0, 1.0, 1.0), w_body=(0.0, 0.0, 0.0)):
    """One explicit Euler step (for comparison and cheap sweeps)."""
    d = _deriv(model, *state, tau_body, unc, w_body)
    return tuple(s + dt_s * k for s, k in zip(state, d))


METHODS = {"rk4": rk4_step, "euler": euler_step}


def step(model, eta_ned, nu_body, tau_body, dt_s, *, delta=1.0, sigma=1.0, rho=1.0,
         w_body=(0.0, 0.0, 0.0), method="rk4", substeps=1):
    """Advance (eta, nu) by ``dt_s`` seconds; returns new (eta_ned, nu_body) arrays.

    ``method`` is ``rk4`` (default) or ``euler``; ``substeps`` splits the step.
    """
    try:
        fn = METHODS[method]
    except KeyError:
        raise ValueError(f"unknown integration method '{method}'; expected one of "
                         f"{', '.join(METHODS)}") from None
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    state = tuple(float(s) for s in (*eta_ned, *nu_body))
    tau = tuple(float(t) for t in tau_body)
    w = tuple(float(t) for t in w_body)
    h = dt_s / substeps
    for _ in range(substeps):
        state = fn(model, state, tau, h, (delta, sigma, rho), w)
    return np.array(state[:3]), np.array(state[3:])
