"""Integration of the vessel model: eta_dot = R(psi) nu (2.1) and nu_dot of (3.1).

``rk4_step`` works on floats (the hot path of every simulation); ``step`` is the array form.
"""
from __future__ import annotations

import math

import numpy as np


def _deriv(model, x, y, psi, u, v, r, tau, unc, w):
    c, s = math.cos(psi), math.sin(psi)
    a, b, d = model.nu_dot_xyz(u, v, r, tau[0], tau[1], tau[2], unc[0], unc[1], unc[2],
                               w[0], w[1], w[2])
    return (c * u - s * v, s * u + c * v, r, a, b, d)


def rk4_step(model, state, tau_body, dt_s, unc=(1.0, 1.0, 1.0), w_body=(0.0, 0.0, 0.0)):
    """One classical Runge-Kutta step of the full state (x, y, psi, u, v, r), floats in and out.

    ``tau_body`` and ``w_body`` are held constant over the step (zero-order hold, as the
    thrusters hold a command); ``unc`` is (delta, sigma, rho) of eq. (3.1).
    """
    x, y, p, u, v, r = state
    h = dt_s
    k1 = _deriv(model, x, y, p, u, v, r, tau_body, unc, w_body)
    h2 = 0.5 * h
    k2 = _deriv(model, x + h2 * k1[0], y + h2 * k1[1], p + h2 * k1[2],
                u + h2 * k1[3], v + h2 * k1[4], r + h2 * k1[5], tau_body, unc, w_body)
    k3 = _deriv(model, x + h2 * k2[0], y + h2 * k2[1], p + h2 * k2[2],
                u + h2 * k2[3], v + h2 * k2[4], r + h2 * k2[5], tau_body, unc, w_body)
    k4 = _deriv(model, x + h * k3[0], y + h * k3[1], p + h * k3[2],
                u + h * k3[3], v + h * k3[4], r + h * k3[5], tau_body, unc, w_body)
    h6 = h / 6.0
    return tuple(s + h6 * (a + 2.0 * b + 2.0 * c + d)
                 for s, a, b, c, d in zip(state, k1, k2, k3, k4))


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
