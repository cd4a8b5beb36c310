"""Proofs on the nominal plant: Lyapunov functions, adaptation, switching (cores only; the
whole 4-corner runs are in test_four_corner.py, marked system)."""
import itertools
import math

import numpy as np
import pytest

import csad_model
from csad_control.core import Target
from csad_control.laws import kinematics

from closed_loop import COL, MODEL, config, lyapunov_v1_v2, simulate

pytestmark = pytest.mark.core

LAWS = ["npnv", "nplv", "l1", "ii"]


@pytest.mark.parametrize("law", ["npnv", "nplv"])
def test_v1_plus_v2_decreases_along_trajectories(law):
    cfg = config(law=law, handling="none", control_period_s=0.01)
    target = (2.0, 1.0, math.radians(30))
    vs = []
    simulate(cfg, target, 60.0, substeps=4,
             callback=lambda k, t, eta, nu, ctl, res: vs.append(
                 lyapunov_v1_v2(MODEL, eta, nu, target, cfg.nominal)))
    vs = np.array(vs)
    assert vs[-1] < 1e-4 * vs[0]
    # strictly non-increasing up to the integration error of one step
    assert np.all(np.diff(vs) <= 1e-9 * vs[0])


def test_v0_v1_v2_decreases_with_the_command_governor():
    cfg = config(law="npnv", handling="cg", control_period_s=0.01, cg={"K_b": (0.2, 0.2, 0.2)})
    target = (2.0, 0.0, 0.0)
    vs = []

    def cb(k, t, eta, nu, ctl, res):
        cg = ctl.cg
        eta_i = cg.eta_i
        z0 = np.array(eta_i) - np.array(target)
        d_i = ctl.cg.deta_i
        _, _, _, q, _dq = (None, None, None) + cg.rates(eta, (0, 0, 0), (target, (0, 0, 0),
                                                                        (0, 0, 0)))[2:]
        z1, alpha, _, _ = kinematics(eta, nu, eta_i, d_i, (0, 0, 0), cfg.nominal,
                                     q, (0, 0, 0))
        z2 = np.array(nu) - np.array(alpha)
        vs.append(0.5 * z0 @ z0 + 0.5 * np.dot(z1, z1) + 0.5 * z2 @ MODEL.M @ z2)

    simulate(cfg, target, 100.0, substeps=4, callback=cb)
    vs = np.array(vs)
    assert vs[-1] < 0.05 * vs[0]
    assert np.all(np.diff(vs[1:]) <= 1e-6 * vs[0])


def test_governed_reference_converges_to_the_target():
    cfg = config(law="l1", handling="cg", cg={"K_b": (0.2, 0.2, 0.2)})
    target = (2.0, 2.0, math.radians(45))
    ctl, _ = simulate(cfg, target, 150.0)
    err = np.array(ctl.cg.eta_i) - np.array(target)
    assert np.all(np.abs(err[:2]) < 0.003)
    assert abs(csad_model.ssa(err[2])) < math.radians(0.2)


def test_l1_w_hat_converges_to_a_constant_ned_disturbance():
    w = (0.4, -0.3, 0.1)
    cfg = config(law="l1", handling="none")
    ctl, log = simulate(cfg, (1.0, 0.5, math.radians(20)), 120.0, w_ned=w)
    assert np.allclose(ctl.l1.w_hat, w, atol=0.02 * np.linalg.norm(w))
    # and the position holds despite the disturbance
    assert abs(log[-1, COL["x"]] - 1.0) < 0.003 and abs(log[-1, COL["y"]] - 0.5) < 0.003


def test_l1_predictor_lyapunov_function_decreases():
    """V of eq. (2.59) with the true (constant) disturbance decreases along the trajectory."""
    w = (0.3, 0.2, -0.05)
    cfg = config(law="l1", handling="none")
    vs = []

    def cb(k, t, eta, nu, ctl, res):
        vs.append(ctl.l1.lyapunov(eta, nu, w))
    simulate(cfg, (1.0, 0.0, 0.0), 15.0, dt=0.002, w_ned=w, callback=cb)
    vs = np.array(vs[2:])
    assert vs[-1] < 0.05 * vs[0]
    assert np.all(np.diff(vs) <= 1e-6 * vs[0])


def test_ii_estimates_converge_on_the_nominal_plant():
    """theta = phi^ + beta -> phi on the nominal plant with a constant NED disturbance, along a
    target that keeps sway and yaw moving (persistent excitation). Starts from damping
    parameters 50 % off and no disturbance. Measured: the disturbance is found within 0.05 N,
    the linear damping Y_r and N_r errors halve within 200 s; the |r|r terms, weakly excited at
    these speeds, converge far slower (see the issue note)."""
    from csad_control.core import Controller, Target
    from csad_control.laws import ii_regressor, nominal_phi
    w = (0.3, -0.2, 0.05)
    true_phi = np.array(nominal_phi(MODEL)[:8] + w)
    ctl = Controller(config(law="ii", handling="none"), MODEL)
    start = np.array(nominal_phi(MODEL)) * 1.5
    start[8:] = 0.0
    ctl.ii.reset(tuple(start))
    A, W = np.array([0.5, 0.5, 0.5]), np.array([0.21, 0.13, 0.17])
    state, dt = (0.0,) * 6, 0.01
    for k in range(20000):
        t = k * dt
        tgt = Target(tuple(A * np.sin(W * t)), tuple(A * W * np.cos(W * t)),
                     tuple(-A * W ** 2 * np.sin(W * t)))
        res = ctl.step(t, state[:3], state[3:], tgt)
        c, s = math.cos(state[2]), math.sin(state[2])
        wb = (c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2])
        state = csad_model.rk4_step(MODEL, state, res.tau_applied, dt, (1.0, 1.0, 1.0), wb)
    err0 = np.abs(start - true_phi)
    err = np.abs(np.array(ctl.ii.phi_hat) - true_phi)
    assert np.all(err[8:] < 0.06), err[8:]                 # the NED disturbance
    for i in (1, 5):                                       # Y_r, N_r
        assert err[i] < 0.5 * err0[i], (i, err[i], err0[i])
    assert np.linalg.norm(err) < 0.7 * np.linalg.norm(err0)


PAIRS = [p for p in itertools.permutations(LAWS, 2)]


@pytest.mark.parametrize("a, b", PAIRS)
@pytest.mark.parametrize("handling", ["mrs", "none"])
def test_switching_between_laws_is_bumpless(a, b, handling):
    cfg_a = config(law=a, handling=handling)
    cfg_b = config(law=b, handling=handling)
    steps = []
    prev = {"tau": None}
    dt = 0.01

    def cb(k, t, eta, nu, ctl, res):
        if k == 1500:      # switch mid-leg, in motion
            ctl.reconfigure(cfg_b, eta, nu)
        if prev["tau"] is not None and 1495 <= k <= 2500:
            steps.append(np.abs(np.array(res.tau_applied) - prev["tau"]))
        prev["tau"] = np.array(res.tau_applied)
    ctl, log = simulate(cfg_a, (2.0, 1.0, math.radians(30)), 30.0, dt=dt, callback=cb)
    assert ctl.config.law == b
    worst = np.max(np.array(steps), axis=0)
    if handling == "mrs":
        limit = np.array(cfg_a.mrs.sat_r) * dt
    else:
        limit = np.maximum(cfg_a.switch_step_fraction * np.array(cfg_a.mrs.sat_m),
                           np.max(np.array(steps[:5]), axis=0))
    assert np.all(worst <= limit + 1e-9), (worst, limit)


def test_non_finite_input_refused_and_adaptive_states_stay_finite():
    from csad_control.core import Controller, ControllerError
    ctl = Controller(config(law="l1", handling="mrs"), MODEL)
    t = Target((1.0, 0.0, 0.0))
    ctl.step(0.0, (0, 0, 0), (0, 0, 0), t)
    with pytest.raises(ControllerError, match="non-finite"):
        ctl.step(0.01, (float("nan"), 0, 0), (0, 0, 0), t)
    # wild but finite inputs: w^ stays inside its bound
    rng = np.random.default_rng(2)
    for k in range(2, 3000):
        ctl.step(k * 0.01, tuple(rng.normal(0, 5, 3)), tuple(rng.normal(0, 3, 3)), t)
        assert all(abs(ctl.l1.w_hat[i]) <= ctl.config.l1.w_max[i] for i in range(3))
        assert all(math.isfinite(x) for x in ctl.tau_applied)


def test_safe_stop_ramps_the_force_to_zero_at_the_rate_limit():
    from csad_control.core import Controller
    cfg = config(law="npnv", handling="mrs")
    ctl = Controller(cfg, MODEL)
    t = Target((2.0, 2.0, 0.5))
    for k in range(300):
        ctl.step(k * 0.01, (0, 0, 0), (0, 0, 0), t)
    start = np.array(ctl.tau_applied)
    assert np.any(np.abs(start) > 0.1)
    prev = start
    for k in range(300, 1000):
        out = ctl.safe_step(k * 0.01)
        step = np.abs(np.array(out.tau_applied) - prev)
        assert np.all(step <= np.array(cfg.mrs.sat_r) * 0.01 + 1e-12)
        prev = np.array(out.tau_applied)
    assert np.allclose(prev, 0.0)


def test_governor_rate_state_is_cleared_on_reset():
    """Issue 12.5: after the governor is switched off and on again, its reference starts at the
    ship's pose; the old code moved eta_i by dt times the rate of the old run first."""
    from csad_control.core import Controller, Target
    cfg_cg = config(law="npnv", handling="cg")
    ctl = Controller(cfg_cg, MODEL)
    far = Target((10.0, -5.0, 1.0))
    zero = (0.0, 0.0, 0.0)
    for k in range(500):
        ctl.step(k * 0.01, zero, zero, far)
    assert max(abs(x) for x in ctl.cg.deta_i) > 1e-3          # the governor was moving
    ctl.reconfigure(config(law="npnv", handling="none"), zero, zero)
    for k in range(500, 510):
        ctl.step(k * 0.01, zero, zero, far)
    eta = (1.0, 2.0, 0.3)
    ctl.reconfigure(cfg_cg, eta, zero)
    out = ctl.step(5.10, eta, zero, far)
    assert out.reference == pytest.approx(eta, abs=1e-12)
    # and after a full reset
    for k in range(511, 600):
        ctl.step(k * 0.01, zero, zero, far)
    ctl.reset(eta, zero)
    out = ctl.step(6.5, eta, zero, far)
    assert out.reference == pytest.approx(eta, abs=1e-12)
