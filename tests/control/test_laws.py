"""Control laws: the scalar cores agree with the matrix form of the equations; MRS bounds."""
import math

import numpy as np
import pytest

import csad_model
from csad_control import laws
from csad_control.actuators import CommandGovernor, MagnitudeRateSaturation
from csad_control.config import CGConfig, MRSConfig, NominalGains

from reference import kinematics as ref_kinematics, nominal_tau as ref_nominal_tau

pytestmark = pytest.mark.core

MODEL = csad_model.load("lab2")
G = NominalGains()


def _random_state(rng):
    eta = rng.uniform([-3, -3, -math.pi], [3, 3, math.pi])
    nu = rng.normal(0.0, [0.2, 0.08, 0.08])
    ref = rng.uniform([-3, -3, -math.pi], [3, 3, math.pi])
    dref = rng.normal(0.0, [0.1, 0.1, 0.05])
    ddref = rng.normal(0.0, [0.02, 0.02, 0.01])
    return eta, nu, ref, dref, ddref


@pytest.mark.parametrize("linear", [False, True])
def test_scalar_nominal_law_matches_matrix_equations(linear):
    rng = np.random.default_rng(7)
    me = MODEL.m_entries()
    for _ in range(300):
        eta, nu, ref, dref, ddref = _random_state(rng)
        z1, alpha, dalpha, _ = laws.kinematics(tuple(eta), tuple(nu), tuple(ref), tuple(dref),
                                               tuple(ddref), G)
        rz1, ralpha, rdalpha = ref_kinematics(MODEL, eta, nu, ref, dref, ddref, G)
        assert np.allclose(z1, rz1, atol=1e-12)
        assert np.allclose(alpha, ralpha, atol=1e-12)
        assert np.allclose(dalpha, rdalpha, atol=1e-12)
        tau, _ = laws.nominal_tau(MODEL, me, tuple(nu), alpha, dalpha, G, linear)
        assert np.allclose(tau, ref_nominal_tau(MODEL, eta, nu, ref, dref, ddref, G, linear),
                           atol=1e-9)


def test_alpha_dot_is_the_time_derivative_of_alpha():
    """alpha_dot of eq. (2.47)/(27) against a finite difference along a moving state."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        eta, nu, ref, dref, ddref = _random_state(rng)
        nu_dot = rng.normal(0.0, 0.01, 3)
        h = 1e-6

        def at(t):
            R = csad_model.rot(eta[2] + nu[2] * t)
            e_t = eta + t * (R @ nu)     # first order is enough for a derivative at t = 0
            e_t[2] = eta[2] + nu[2] * t
            return laws.kinematics(tuple(e_t), tuple(nu + t * nu_dot), tuple(ref + t * dref),
                                   tuple(dref + t * ddref), tuple(ddref), G)[1]
        _, _, dalpha, _ = laws.kinematics(tuple(eta), tuple(nu), tuple(ref), tuple(dref),
                                          tuple(ddref), G)
        fd = (np.array(at(h)) - np.array(at(-h))) / (2 * h)
        assert np.allclose(dalpha, fd, atol=1e-6)


def test_mrs_never_leaves_bounds_for_random_inputs():
    cfg = MRSConfig()
    mrs = MagnitudeRateSaturation(cfg)
    rng = np.random.default_rng(11)
    dt = 0.01
    prev = mrs.output
    for _ in range(20000):
        tau_c = tuple(rng.normal(0.0, 5.0, 3))
        out = mrs.step(dt, tau_c)
        for i in range(3):
            assert abs(out[i]) <= cfg.sat_m[i] + 1e-12
            assert abs(out[i] - prev[i]) <= cfg.sat_r[i] * dt + 1e-12
        prev = out


def test_mrs_tracks_a_slow_input():
    cfg = MRSConfig()
    mrs = MagnitudeRateSaturation(cfg)
    dt = 0.01
    worst = 0.0
    for k in range(6000):
        t = k * dt
        tau_c = (0.8 * math.sin(0.1 * t), 0.5 * math.sin(0.07 * t), 0.3 * math.cos(0.05 * t))
        out = mrs.step(dt, tau_c)
        if t > 10.0:
            worst = max(worst, max(abs(out[i] - tau_c[i]) for i in range(3)))
    assert worst < 0.01


def test_mrs_rate_factor_scales_the_rate_limit():
    mrs = MagnitudeRateSaturation(MRSConfig(rate_factor=1.5))
    out = mrs.step(0.01, (100.0, 100.0, 100.0))
    assert out == pytest.approx((1.9 * 1.5 * 0.01, 1.1 * 1.5 * 0.01, 0.8 * 1.5 * 0.01))


def test_governor_rates_cancel_the_cross_term():
    """V0 + V1 cross terms: z0^T K_a R z1 (from V0) equals z1^T R^T K_a z0 (removed by q)."""
    rng = np.random.default_rng(5)
    cg = CommandGovernor(CGConfig())
    for _ in range(100):
        eta = rng.normal(0, 1, 3)
        cg.eta_i = tuple(rng.normal(0, 1, 3))
        eta_t = tuple(rng.normal(0, 1, 3))
        d_i, dd_i, q, dq = cg.rates(tuple(eta), (0.0, 0.0, 0.0), (eta_t, (0, 0, 0), (0, 0, 0)))
        z0 = np.array(cg.eta_i) - np.array(eta_t)
        z0[2] = csad_model.ssa(z0[2])
        assert np.allclose(q, np.array(CGConfig().K_a) * z0)


def test_structured_regressor_products_equal_the_full_phi():
    """The I&I products use Phi's sparsity; they must equal the 3 x 11 matrix of eq. 2.71."""
    from csad_control.laws import _compact, _phi_mul, _phi_t_mul, ii_regressor
    rng = np.random.default_rng(11)
    for _ in range(100):
        nu, psi = rng.uniform(-0.3, 0.3, 3), rng.uniform(-4, 4)
        full = np.array(ii_regressor(tuple(nu), psi))
        k = _compact(tuple(nu), psi)
        th, y = rng.normal(size=11), rng.normal(size=3)
        assert np.allclose(_phi_mul(k, th), full @ th, rtol=1e-14, atol=1e-15)
        assert np.allclose(_phi_t_mul(k, y), full.T @ y, rtol=1e-14, atol=1e-15)
        # dPhi: the constant yaw entry has no derivative
        f2 = full.copy()
        f2[2, 10] = 0.0
        assert np.allclose(_phi_t_mul(k, y, one=0.0), f2.T @ y, rtol=1e-14, atol=1e-15)


def test_mrs_tau_c_rate_held_is_one_clipped_spike_spread_a_ramp():
    """Issue 12.4: a law update of +1 N (held 0.1 s) seen by the MRS at a 100 Hz tick."""
    base = dict(sat_m=(10.0, 10.0, 10.0), sat_r=(50.0, 50.0, 50.0), K=(1e-6, 1e-6, 1e-6))
    held = MagnitudeRateSaturation(MRSConfig(**base), 0.1)
    spread = MagnitudeRateSaturation(MRSConfig(**base, tau_c_rate="spread"), 0.1)
    for m in (held, spread):
        m.reset((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    out_h, out_s = [], []
    for _ in range(10):
        out_h.append(held.step(0.01, (1.0, 0.0, 0.0))[0])
        out_s.append(spread.step(0.01, (1.0, 0.0, 0.0))[0])
    # held: d(tau_c) = 100 N/s on the first tick, clipped to 50 N/s, then zero
    assert out_h[0] == pytest.approx(0.5, abs=1e-5)
    assert out_h[-1] == pytest.approx(0.5, abs=1e-5)
    # spread: 10 N/s over the period, a ramp that reaches the new value at its end
    assert np.allclose(out_s, [0.1 * (k + 1) for k in range(10)], atol=1e-5)


def test_low_pass_of_the_l1_lp_variant():
    """Issue 12.6: first-order low-pass, exact for a held input: after one time constant a step
    has risen to 1 - 1/e; at 100 Hz cut-off and a 100 Hz tick, 99.8 % in one tick."""
    lp = laws.LowPass(1.0)
    lp.reset((0.0, 0.0, 0.0))
    tc = 1.0 / (2 * math.pi)
    for _ in range(100):
        y = lp.step(tc / 100, (1.0, -2.0, 0.5))
    assert np.allclose(y, np.array([1.0, -2.0, 0.5]) * (1 - math.exp(-1.0)), rtol=1e-12)
    lp = laws.LowPass(100.0)
    lp.reset((0.0, 0.0, 0.0))
    assert lp.step(0.01, (1.0, 1.0, 1.0))[0] == pytest.approx(1 - math.exp(-2 * math.pi))


def test_l1_lp_filters_the_applied_force():
    """With lp_cutoff_hz the applied force lags the law's output; without, it equals it."""
    from csad_control.core import Controller, Target
    from csad_model.config import build
    from csad_control.config import ControlConfig
    tgt = Target((1.0, 0.5, 0.2))
    outs = {}
    for fc in (0.0, 1.0):
        ctl = Controller(build(ControlConfig, {"law": "l1", "handling": "none",
                                               "l1.lp_cutoff_hz": fc}), MODEL)
        outs[fc] = [ctl.step(k * 0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), tgt) for k in range(30)]
    assert all(o.tau_applied == o.tau_desired for o in outs[0.0])
    lagged = outs[1.0][5]
    assert 0.0 < lagged.tau_applied[0] < lagged.tau_desired[0]


def test_l1_step_is_the_predictor_of_eq_2_57_with_frames_rotations():
    """L1Adaptation.step writes R(psi) inline (a hot loop); the same Euler step written with
    csad_model.frames and csad_model.rot (eqs. 2.57, 2.58, 2.60) agrees to rounding."""
    from csad_control.config import L1Gains
    from csad_model.frames import body_to_ned
    rng = np.random.default_rng(11)
    g = L1Gains()
    minv = np.linalg.inv(MODEL.M)
    for _ in range(200):
        eta = rng.uniform([-3, -3, -math.pi], [3, 3, math.pi])
        nu = rng.normal(0.0, [0.2, 0.08, 0.08])
        eta_hat = eta + rng.normal(0.0, [0.01, 0.01, 0.01])
        nu_hat = nu + rng.normal(0.0, [0.01, 0.01, 0.01])
        w_hat = rng.normal(0.0, [0.5, 0.5, 0.2])
        tau = rng.normal(0.0, [1.0, 1.0, 0.5])
        h = 0.01
        l1 = laws.L1Adaptation(MODEL, g)
        l1.eta_hat, l1.nu_hat, l1.w_hat = tuple(eta_hat), tuple(nu_hat), tuple(w_hat)
        l1.step(h, tuple(eta), tuple(nu), tuple(tau))
        R = csad_model.rot(eta[2])
        et = eta_hat - eta
        et[2] = csad_model.ssa(et[2])
        nt = nu_hat - nu
        f = np.array(MODEL.coriolis_damping_xyz(*nu))
        x_dot, y_dot = body_to_ned(eta[2], nu[0], nu[1])
        exp_eta = eta_hat + h * (-g.l1 * et + np.array([x_dot, y_dot, nu[2]]))
        exp_nu = nu_hat + h * (-g.l2 * nt + minv @ (tau + R.T @ w_hat - f))
        exp_w = np.clip(w_hat - g.gamma_w * h * (R @ nt), -np.array(g.w_max), g.w_max)
        assert np.allclose(l1.eta_hat, exp_eta, rtol=0, atol=1e-13)
        assert np.allclose(l1.nu_hat, exp_nu, rtol=0, atol=1e-12)
        assert np.allclose(l1.w_hat, exp_w, rtol=0, atol=1e-10)


def test_inline_rotations_of_the_ii_regressor_equal_the_frames_helpers():
    """_phi_mul / _phi_t_mul write R^T and R inline (hot loop); they equal ned_to_body /
    body_to_ned bit for bit (same operations)."""
    from csad_control.laws import _compact, _phi_mul, _phi_t_mul
    from csad_model.frames import body_to_ned, ned_to_body
    rng = np.random.default_rng(5)
    for _ in range(300):
        nu = tuple(rng.normal(0.0, [0.2, 0.1, 0.1]))
        psi = float(rng.uniform(-math.pi, math.pi))
        k = _compact(nu, psi)
        w = tuple(rng.normal(0.0, 1.0, 3))
        theta = (0.0,) * 8 + w
        out = _phi_mul(k, theta)
        assert (out[0], out[1]) == ned_to_body(psi, w[0], w[1])
        y = tuple(rng.normal(0.0, 1.0, 3))
        assert _phi_t_mul(k, y)[8:10] == body_to_ned(psi, y[0], y[1])
