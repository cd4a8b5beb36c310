"""Thruster dynamics: thrust from speed, rate limits on random commands, losses, failures,
tau = B(alpha) f, and the measured top speeds of Section 4.3.2 through allocation and
thrusters."""
import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from csad_model import ssa
from csad_model.config import ConfigError, build
from csad_thrusters.allocation import b_matrix
from csad_thrusters.config import (LX_M, LY_M, FailureConfig, LossConfig, PropellerConfig,
                                   ThrusterModelConfig, ThrusterSetConfig)
from csad_thrusters.dynamics import (ThrusterModel, command_from_wrench,
                                    failed_for_allocation, status_values)
from csad_thrusters.topspeed import MEASURED, top_speed

pytestmark = pytest.mark.core

RNG = np.random.default_rng(23)
DT = 0.01


def _model(azimuth="fixed", scripted=(), loss=None, **fail):
    th = ThrusterSetConfig()
    if loss is not None:
        th = replace(th, loss=loss)
    return ThrusterModel(ThrusterModelConfig(azimuth=azimuth, thrusters=th,
                                             failures=replace(FailureConfig(),
                                                              scripted=tuple(scripted),
                                                              **fail)))


def _settle(m, seconds=2.0):
    out = None
    for _ in range(int(seconds / DT)):
        out = m.step(DT)
    return out


def test_thrust_from_speed_is_k_t_rho_d4_n_abs_n():
    """T1 at 50 rev/s: 0.3763 * 1000 * 0.03^4 * 2500 = 0.7620 N (open water)."""
    p = PropellerConfig()
    assert p.thrust_for_n(0, 50.0) == pytest.approx(0.3763 * 1000 * 0.03 ** 4 * 2500)
    assert p.thrust_for_n(0, -50.0) == pytest.approx(-0.3763 * 1000 * 0.03 ** 4 * 2500)
    for i in range(6):
        for t in (-0.8, -0.1, 0.3, 1.5):
            assert p.thrust_for_n(i, p.n_for_thrust(i, t)) == pytest.approx(t)


def test_steady_thrust_is_the_loss_factor_times_the_clipped_command():
    loss = LossConfig()
    m = _model()
    cmd = [2.0, 1.0, -1.0, -0.3, 0.5, 0.0]            # 2.0 beyond 1.5, -1.0 beyond -0.8
    m.command(cmd)
    out = _settle(m)
    for i, c in enumerate(cmd):
        c = min(max(c, -0.8), 1.5)
        k = loss.forward_factor if c >= 0 else loss.reverse_factor
        assert out.thrust_n[i] == pytest.approx(k * c, abs=1e-12)


def test_rate_limits_hold_on_random_commands():
    m = _model(azimuth="rotatable")
    p = PropellerConfig()
    n_prev, a_prev = list(m.n), list(m.alpha)
    for k in range(3000):
        if k % 7 == 0:
            m.command(RNG.uniform(-1.2, 2.0, 6), RNG.uniform(-4.0, 4.0, 6))
        out = m.step(DT)
        dn = np.abs(np.subtract(out.n_rps, n_prev))
        da = np.abs(ssa(np.subtract(out.alpha_rad, a_prev)))
        assert dn.max() <= p.n_dot_max_rps2 * DT * (1 + 1e-12)
        assert da.max() <= p.alpha_dot_max_rad_s * DT * (1 + 1e-12)
        n_prev, a_prev = list(out.n_rps), list(out.alpha_rad)


def test_full_thrust_takes_n_max_over_n_dot_max():
    m = _model()
    m.command([1.5] * 6)
    p = PropellerConfig()
    n_max = p.n_for_thrust(0, 1.5)
    steps = math.ceil(n_max / (p.n_dot_max_rps2 * DT))
    for _ in range(steps - 1):
        out = m.step(DT)
    assert out.n_rps[0] < n_max
    out = m.step(DT)
    assert out.n_rps[0] == pytest.approx(n_max)


def test_tau_is_b_alpha_times_the_effective_thrust():
    m = _model(azimuth="rotatable")
    for k in range(500):
        if k % 25 == 0:
            m.command(RNG.uniform(-0.8, 1.5, 6), RNG.uniform(-3.0, 3.0, 6))
        out = m.step(DT)
        tau = b_matrix(LX_M, LY_M, out.alpha_rad) @ np.array(out.thrust_n)
        assert np.array(out.tau_body) == pytest.approx(tau, abs=1e-12)


def test_fixed_azimuths_stay_at_the_thesis_angles():
    m = _model()
    m.command([1.0] * 6, [0.0] * 6)
    out = _settle(m, 1.0)
    assert out.alpha_rad == pytest.approx(ThrusterSetConfig().geometry.delta_rad)


def test_jet_into_a_neighbour_loses_the_interaction_factor():
    """T1's jet points at T2 when T1 thrusts along the bearing from T2 to T1."""
    loss = LossConfig()
    m = _model(azimuth="rotatable")
    toward = math.atan2(0.0 - 0.11, 1.0678 - 0.9344)
    m.command([1.0, 0, 0, 0, 0, 0], [toward, 0, 0, 0, 0, 0])
    out = _settle(m, 3.0)
    assert out.thrust_n[0] == pytest.approx(loss.forward_factor * loss.interaction_factor)


def test_power_is_2_pi_n_q():
    m = _model()
    m.command([1.0] * 6)
    out = _settle(m)
    p = PropellerConfig()
    for i in range(6):
        n = out.n_rps[i]
        q = p.k_q[i] * p.rho_kg_m3 * p.diameter_m ** 5 * n * n
        assert out.power_w[i] == pytest.approx(2 * math.pi * n * q)


def test_lost_thruster_gives_no_thrust_and_stops():
    m = _model(scripted=(1, 2, 1.0, 0.0, 0.0))              # T2 lost from t = 1 s for good
    m.command([1.0] * 6)
    out = _settle(m, 1.0)
    assert out.thrust_n[1] > 0.5
    out = m.step(DT)
    assert out.thrust_n[1] == 0.0 and [f.kind for f in out.started] == ["lost"]
    out = _settle(m, 2.0)
    assert out.thrust_n[1] == 0.0 and out.n_rps[1] == 0.0
    assert all(out.thrust_n[i] > 0.5 for i in (0, 2, 3, 4, 5))


def test_stuck_azimuth_ignores_angle_commands_then_recovers():
    m = _model(azimuth="rotatable", scripted=(2, 4, 0.0, 2.0, 0.0))
    a0 = m.alpha[3]
    m.command([1.0] * 6, [1.0] * 6)
    out = _settle(m, 1.9)
    assert out.alpha_rad[3] == a0 and out.alpha_rad[0] != ThrusterSetConfig().geometry.delta_rad[0]
    ended = []
    for _ in range(int(1.0 / DT)):
        out = m.step(DT)
        ended += out.ended
    assert out.alpha_rad[3] == pytest.approx(1.0)
    assert [f.kind for f in ended] == ["stuck"]


def test_reduced_thrust_is_the_factor():
    m = _model(scripted=(3, 5, 0.0, 0.0, 0.4))
    m.command([1.0] * 6)
    out = _settle(m)
    k = LossConfig().forward_factor
    assert out.thrust_n[4] == pytest.approx(0.4 * k)
    assert out.thrust_n[5] == pytest.approx(k)


def test_ignoring_thruster_holds_its_last_command_for_the_failure():
    m = _model(scripted=(4, 1, 1.0, 2.0, 0.0))               # T1 ignores from 1 s to 3 s
    k = LossConfig().forward_factor
    m.command([1.0] * 6)
    _settle(m, 1.0)
    m.command([0.2] * 6)
    out = _settle(m, 1.5)
    assert out.thrust_n[0] == pytest.approx(1.0 * k) and out.thrust_n[1] == pytest.approx(0.2 * k)
    ended = []
    for _ in range(int(1.5 / DT)):
        out = m.step(DT)
        ended += out.ended
    assert out.thrust_n[0] == pytest.approx(0.2 * k)
    assert [f.kind for f in ended] == ["ignore"]


def test_random_failures_are_seeded_and_independent_of_the_commands():
    def schedule(seed, cmd):
        m = ThrusterModel(ThrusterModelConfig(seed=seed, failures=FailureConfig(
            rate_per_s=0.05, min_s=0.5, max_s=2.0)))
        m.command(cmd)
        for _ in range(6000):
            m.step(DT)
        return [(f.kind, f.thruster, round(f.start_s, 6), f.duration_s) for f in m.failures]

    a = schedule(3, [0.5] * 6)
    assert a == schedule(3, [1.2] * 6)
    assert a != schedule(4, [0.5] * 6)
    # a caller's seed sequence: the same schedule after reset, whatever config.seed says
    cfg = ThrusterModelConfig(failures=FailureConfig(rate_per_s=0.05, min_s=0.5, max_s=2.0))
    m = ThrusterModel(cfg, np.random.SeedSequence(11))
    runs = []
    for _ in range(2):
        for _ in range(3000):
            m.step(DT)
        runs.append([(f.kind, f.thruster, round(f.start_s, 6)) for f in m.failures])
        m.reset()
    assert runs[0] == runs[1] and runs[0]
    # 60 s x 6 thrusters x 0.05 /s: about 18 failures, all four kinds can occur
    assert 5 <= len(a) <= 40


def test_failure_script_refused_with_reasons():
    with pytest.raises(ConfigError, match="unknown failure type 9"):
        build(FailureConfig, {"scripted": [9, 1, 0, 1, 0]})
    with pytest.raises(ConfigError, match="thruster 0 does not exist"):
        build(FailureConfig, {"scripted": [1, 0, 0, 1, 0]})
    with pytest.raises(ConfigError, match="groups of 5"):
        build(FailureConfig, {"scripted": [1, 1, 0]})
    with pytest.raises(ConfigError, match="reduced-thrust factor"):
        build(FailureConfig, {"scripted": [3, 1, 0, 1, 1.5]})
    with pytest.raises(ConfigError, match="must be negative"):
        build(ThrusterSetConfig, {"propeller.thrust_min_n": 0.0})
    with pytest.raises(ConfigError, match="thrusters 2 and 3 are closer than a propeller"):
        build(ThrusterSetConfig, {"geometry.ly_m": [0.0, 0.01, -0.01, 0.0, -0.1644, 0.1644]})
    with pytest.raises(ConfigError, match="unknown azimuth 'free'"):
        build(ThrusterModelConfig, {"azimuth": "free"})


def test_non_finite_commands_refused():
    m = _model()
    with pytest.raises(ValueError, match="refused"):
        m.command([math.nan] + [0.0] * 5)
    with pytest.raises(ValueError, match="refused"):
        m.command([0.0] * 6, [math.inf] + [0.0] * 5)


def test_wrench_command_fixed_and_rotatable():
    d = 3 * math.pi / 4
    f, a = command_from_wrench(-0.5 * math.cos(d), -0.5 * math.sin(d), d, False)
    assert f == pytest.approx(-0.5) and a == d
    f, a = command_from_wrench(0.3, 0.4, d, True)
    assert f == pytest.approx(0.5) and a == pytest.approx(math.atan2(0.4, 0.3))


@pytest.mark.parametrize("dof", [0, 1, 2])
def test_measured_top_speeds_through_allocation_and_thrusters(dof):
    """Section 4.3.2: 0.4142 m/s, 0.109 m/s, 6.327 deg/s at most, within 2 %. One loss factor
    (LossConfig, fitted) for three measurements; the other DOFs stay small."""
    nu, tau = top_speed(dof)
    assert nu[dof] == pytest.approx(MEASURED[dof], rel=0.02)
    # without the loss model the same chain overshoots by far (the 1.6 of the issue)
    nu_ideal, _ = top_speed(dof, replace(ThrusterSetConfig(), loss=replace(
        LossConfig(), forward_factor=1.0, reverse_factor=1.0)), duration_s=80.0)
    assert nu_ideal[dof] > 1.2 * MEASURED[dof]
    if dof < 2:
        others = [abs(nu[i]) for i in range(2) if i != dof] + [abs(nu[2])]
        assert max(others) < 0.05 * MEASURED[dof]


def test_failures_reported_for_the_allocator():
    """Lost and ignoring thrusters leave the allocation; stuck and reduced ones stay. The
    status values round-trip through the allocator node's parser."""
    from csad_common import diagnostics as dg
    from csad_thrusters.node import parse_failed
    m = _model(azimuth="rotatable", scripted=(1, 2, 0.0, 0.0, 0.0, 2, 3, 0.0, 0.0, 0.0,
                                              3, 4, 0.0, 0.0, 0.5, 4, 6, 0.0, 0.0, 0.0))
    out = m.step(DT)
    assert failed_for_allocation(out.active) == (2, 6)
    st = dg.status("csad/thrusters", dg.WARN, "failures", status_values(out))
    assert parse_failed(dg.values_of(st)["failed"]) == (2, 6)


def _lp_max_pure_force(dof, f_lo=-0.8, f_hi=1.5):
    """The largest pure force in ``dof`` at the fixed angles, as a linear program solved by
    enumerating its vertices (no solver, independent of allocation.py's QP): maximise tau[dof]
    subject to the other two components of B f equal to 0 and f_lo <= f <= f_hi. A vertex has
    at least 4 of the 6 thrusts at a bound; the other two solve the two equalities."""
    d = np.asarray(ThrusterSetConfig().geometry.delta_rad)
    lx, ly = np.asarray(LX_M), np.asarray(LY_M)
    B = np.vstack([np.cos(d), np.sin(d), lx * np.sin(d) - ly * np.cos(d)])   # eq. (1), by hand
    rest = [i for i in range(3) if i != dof]
    best = -np.inf
    for free in itertools.combinations(range(6), 2):
        fixed = [i for i in range(6) if i not in free]
        for bounds in itertools.product((f_lo, f_hi), repeat=4):
            f = np.zeros(6)
            f[fixed] = bounds
            A = B[np.ix_(rest, free)]
            if abs(np.linalg.det(A)) < 1e-12:
                continue
            f[list(free)] = np.linalg.solve(A, -B[np.ix_(rest, fixed)] @ f[fixed])
            if np.all(f >= f_lo - 1e-9) and np.all(f <= f_hi + 1e-9):
                best = max(best, float(B[dof] @ f))
    return best


@pytest.mark.parametrize("dof", [0, 1, 2])
def test_top_speed_forces_from_the_linear_program_and_the_measured_speeds(dof):
    """The expected thrusts, derived without the code under test: the linear program of the
    issue (vertex enumeration: X 5.55 N, Y 3.25 N, N 2.68 N m at the printed limits), the
    allocator's largest pure force equal to it, and the loss factor times it close to the force
    the vessel model's damping needs at the measured top speed (D(nu) nu at Section 4.3.2's
    0.4142 m/s, 0.109 m/s, 6.327 deg/s: 3.436 N, 1.979 N, 1.728 N m). One factor for three
    forces: within 3.5 % in force (X +1.0 %, Y +2.6 %, N -3.1 %); in speed the errors are about
    half of that (the damping grows faster than linearly), the 2 % of the test above."""
    import csad_model
    from csad_thrusters.allocation import max_force
    from csad_thrusters.config import AllocatorConfig
    lp = _lp_max_pure_force(dof)
    assert lp == pytest.approx((5.55, 3.25, 2.68)[dof], abs=0.01)
    ideal = replace(ThrusterSetConfig(), loss=replace(LossConfig(), forward_factor=1.0,
                                                      reverse_factor=1.0))
    qp = max_force(AllocatorConfig(thrusters=ideal), dof)
    assert qp[dof] == pytest.approx(lp, rel=2e-3)
    assert max(abs(qp[i]) for i in range(3) if i != dof) < 1e-2 * lp
    nu = np.zeros(3)
    nu[dof] = MEASURED[dof]
    needed = float((csad_model.load("lab2").D(nu) @ nu)[dof])
    assert needed == pytest.approx((3.436, 1.979, 1.728)[dof], abs=1e-3)
    loss = ThrusterSetConfig().loss.forward_factor
    assert loss * lp == pytest.approx(needed, rel=0.035)
