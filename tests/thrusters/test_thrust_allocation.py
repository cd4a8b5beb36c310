"""Thrust allocation: B(alpha) by hand, the pseudo-inverse's optimality, saturation, failures,
the exact box QP against enumeration, rotatable azimuths with rate limits and ABS sectors."""
import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from csad_model import ssa
from csad_model.config import ConfigError, build
from csad_thrusters.allocation import (Allocator, abs_sector_deg, b_matrix, forbidden_sectors,
                                       in_sector, solve_box_qp)
from csad_thrusters.config import (LX_M, LY_M, AllocatorConfig, LossConfig,
                                   ThrusterSetConfig)

pytestmark = pytest.mark.core

R2 = math.sqrt(0.5)
RNG = np.random.default_rng(17)


def _cfg(**kw):
    return replace(AllocatorConfig(), **kw)


def _no_loss():
    return replace(ThrusterSetConfig(), loss=replace(LossConfig(), forward_factor=1.0,
                                                     reverse_factor=1.0))


def test_b_columns_by_hand_at_the_fixed_angles():
    """Columns [cos d, sin d, lx sin d - ly cos d] worked out for d = pi, pi/4, -pi/4, 0,
    5pi/4, 3pi/4 (CCTA 2018) and the MCSimPython positions."""
    B = b_matrix(LX_M, LY_M, ThrusterSetConfig().geometry.delta_rad)
    hand = np.array([
        [-1.0, 0.0, 0.0],                                   # T1 bow centre, pointing aft
        [R2, R2, R2 * (0.9344 - 0.11)],                     # T2 bow starboard
        [R2, -R2, R2 * (-0.9344 + 0.11)],                   # T3 bow port
        [1.0, 0.0, 0.0],                                    # T4 stern centre, forward
        [-R2, -R2, R2 * (0.9911 - 0.1644)],                 # T5 stern port
        [-R2, R2, R2 * (-0.9911 + 0.1644)],                 # T6 stern starboard
    ]).T
    assert B == pytest.approx(hand, abs=1e-12)


def test_b_moment_is_the_cross_product_for_any_angle():
    for _ in range(50):
        a = RNG.uniform(-math.pi, math.pi, 6)
        B = b_matrix(LX_M, LY_M, a)
        for i in range(6):
            F = np.array([math.cos(a[i]), math.sin(a[i]), 0.0])
            r = np.array([LX_M[i], LY_M[i], 0.0])
            assert B[:2, i] == pytest.approx(F[:2], abs=1e-12)
            assert B[2, i] == pytest.approx(np.cross(r, F)[2], abs=1e-12)


def _weighted_pinv_by_kkt(B, W, tau):
    """min f^T W f s.t. B f = tau from the KKT system [2W B^T; B 0] [f; l] = [0; tau]."""
    n = B.shape[1]
    K = np.block([[2 * np.diag(W), B.T], [B, np.zeros((3, 3))]])
    return np.linalg.solve(K, np.concatenate([np.zeros(n), tau]))[:n]


def test_pinv_reproduces_feasible_tau_and_minimises_weighted_thrust():
    reproduced = 0
    for trial in range(300):
        W = RNG.uniform(0.2, 5.0, 6)
        cfg = _cfg(weights=tuple(W), thrusters=_no_loss())
        al = Allocator(cfg)
        B = b_matrix(LX_M, LY_M, cfg.thrusters.geometry.delta_rad)
        tau = RNG.uniform(-1.0, 1.0, 3) * [1.5, 1.0, 0.8]
        f_ref = _weighted_pinv_by_kkt(B, W, tau)
        if np.any(f_ref > 1.5) or np.any(f_ref < -0.8):
            continue
        a = al.allocate(tau)
        f = np.array(a.f_n)
        assert B @ f == pytest.approx(tau, abs=1e-9)
        assert np.abs(a.residual).max() < 1e-9
        assert f == pytest.approx(f_ref, abs=1e-9)
        # any other f with B f = tau: f + null-space direction, never less weighted thrust
        _, _, Vt = np.linalg.svd(B)
        Nsp = Vt[3:].T
        J = f @ (W * f)
        for _ in range(20):
            g = f + Nsp @ RNG.normal(0.0, 0.5, 3)
            assert B @ g == pytest.approx(tau, abs=1e-9)
            assert g @ (W * g) >= J - 1e-12
        reproduced += 1
    assert reproduced > 100


@pytest.mark.parametrize("method,saturation", [("pinv", "redistribute"), ("pinv", "scale"),
                                               ("pinv", "clip"), ("qp", "redistribute")])
def test_saturated_allocation_reports_attained_force_within_limits(method, saturation):
    cfg = _cfg(method=method, saturation=saturation)
    al = Allocator(cfg)
    p, loss = cfg.thrusters.propeller, cfg.thrusters.loss
    B = b_matrix(LX_M, LY_M, cfg.thrusters.geometry.delta_rad)
    for _ in range(200):
        tau = RNG.normal(0.0, 4.0, 3)
        a = al.allocate(tau)
        f, cmd = np.array(a.f_n), np.array(a.command_n)
        assert np.all(f <= p.thrust_max_n * loss.forward_factor + 1e-9)
        assert np.all(f >= p.thrust_min_n * loss.reverse_factor - 1e-9)
        assert np.all(cmd <= p.thrust_max_n + 1e-9) and np.all(cmd >= p.thrust_min_n - 1e-9)
        assert np.array(a.tau_attained) == pytest.approx(B @ f, abs=1e-12)
        assert np.array(a.residual) == pytest.approx(tau - B @ f, abs=1e-12)
        for i in range(6):
            at_bound = (f[i] >= p.thrust_max_n * loss.forward_factor - 1e-9 or
                        f[i] <= p.thrust_min_n * loss.reverse_factor + 1e-9)
            assert a.saturated[i] == at_bound


def test_scale_keeps_the_direction_of_tau():
    al = Allocator(_cfg(saturation="scale"))
    for _ in range(100):
        tau = RNG.normal(0.0, 5.0, 3)
        att = np.array(al.allocate(tau).tau_attained)
        k = att @ tau / (tau @ tau)
        assert 0.0 < k <= 1.0 + 1e-12
        assert att == pytest.approx(k * tau, abs=1e-9)


def test_qp_objective_never_above_the_pseudo_inverse_allocation():
    """The pseudo-inverse's f (within bounds) is feasible for the QP: the QP's optimum of
    f^T W f + r^T Q r can only be lower."""
    qp, pinv = Allocator(_cfg(method="qp")), Allocator(_cfg())
    Q = np.array(AllocatorConfig().residual_weights)
    W = np.array(AllocatorConfig().weights)

    def cost(a):
        f, r = np.array(a.f_n), np.array(a.residual)
        return f @ (W * f) + r @ (Q * r)

    for _ in range(100):
        tau = RNG.normal(0.0, 3.0, 3)
        assert cost(qp.allocate(tau)) <= cost(pinv.allocate(tau)) * (1 + 1e-9) + 1e-9


def test_qp_reproduces_feasible_tau():
    cfg = _cfg(method="qp")
    al = Allocator(cfg)
    B = b_matrix(LX_M, LY_M, cfg.thrusters.geometry.delta_rad)
    k = cfg.thrusters.loss.forward_factor
    for _ in range(100):
        f = RNG.uniform(-0.8 * k, 1.5 * k, 6) * 0.9       # inside the bounds
        tau = B @ f
        assert np.abs(al.allocate(tau).residual).max() < 1e-5


@pytest.mark.parametrize("method", ["pinv", "qp", "qp_azimuth"])
def test_failed_thruster_is_never_commanded(method):
    sets = [(i,) for i in range(1, 7)] + [tuple(s) for s in
                                         itertools.combinations(range(1, 7), 2)][:6]
    for failed in sets:
        al = Allocator(_cfg(method=method, failed=failed))
        for _ in range(30):
            a = al.allocate(RNG.normal(0.0, 2.0, 3))
            for i in failed:
                assert a.f_n[i - 1] == 0.0 and a.command_n[i - 1] == 0.0
                assert not a.saturated[i - 1]


@pytest.mark.parametrize("method", ["pinv", "qp", "qp_azimuth"])
def test_all_thrusters_failed_gives_zero_and_the_whole_residual(method):
    a = Allocator(_cfg(method=method, failed=(1, 2, 3, 4, 5, 6))).allocate([1.0, -0.5, 0.2])
    assert a.f_n == (0.0,) * 6 and a.command_n == (0.0,) * 6
    assert a.residual == pytest.approx((1.0, -0.5, 0.2))


def test_lost_bow_thruster_reconfigures_and_still_gives_small_forces():
    """T1 gives only X; the other five span X, Y and N, so a small tau stays reachable."""
    al = Allocator(_cfg(failed=(1,)))
    for _ in range(50):
        tau = RNG.uniform(-0.3, 0.3, 3)
        a = al.allocate(tau)
        assert a.f_n[0] == 0.0
        assert np.abs(a.residual).max() < 1e-9


def test_failed_list_is_refused_with_a_reason():
    with pytest.raises(ConfigError, match="thruster 7 does not exist"):
        build(AllocatorConfig, {"failed": [7]})
    with pytest.raises(ConfigError, match="named twice"):
        build(AllocatorConfig, {"failed": [2, 2]})
    with pytest.raises(ConfigError, match="unknown method 'lp'"):
        build(AllocatorConfig, {"method": "lp"})


def _box_qp_by_enumeration(H, c, lo, hi):
    """Every assignment of each variable to lo, hi or free; the best feasible stationary one."""
    n = len(c)
    best, bx = math.inf, None
    for assign in itertools.product((0, 1, 2), repeat=n):
        x = np.zeros(n)
        free = [i for i in range(n) if assign[i] == 2]
        fixed = [i for i in range(n) if assign[i] != 2]
        for i in fixed:
            x[i] = lo[i] if assign[i] == 0 else hi[i]
        if free:
            x[free] = np.linalg.solve(H[np.ix_(free, free)],
                                      -(c[free] + H[np.ix_(free, fixed)] @ x[fixed]))
        if np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12):
            v = 0.5 * x @ H @ x + c @ x
            if v < best:
                best, bx = v, x
    return bx, best


def test_box_qp_equals_enumeration_of_active_sets():
    for _ in range(15):
        A = RNG.normal(size=(6, 6))
        H = A @ A.T + 0.1 * np.eye(6)
        c = RNG.normal(0.0, 3.0, 6)
        lo = -RNG.uniform(0.1, 1.0, 6)
        hi = RNG.uniform(0.1, 1.0, 6)
        x, _ = solve_box_qp(H, c, lo, hi)
        xe, ve = _box_qp_by_enumeration(H, c, lo, hi)
        assert 0.5 * x @ H @ x + c @ x == pytest.approx(ve, abs=1e-9)
        assert x == pytest.approx(xe, abs=1e-7)
        # KKT: gradient zero on free variables, of the right sign at the bounds
        g = H @ x + c
        for i in range(6):
            if lo[i] + 1e-9 < x[i] < hi[i] - 1e-9:
                assert abs(g[i]) < 1e-8
            elif x[i] <= lo[i] + 1e-9:
                assert g[i] >= -1e-8
            else:
                assert g[i] <= 1e-8


def test_box_qp_warm_start_gives_the_same_minimiser():
    A = RNG.normal(size=(6, 6))
    H = A @ A.T + np.eye(6)
    lo, hi = -np.ones(6), np.ones(6)
    for _ in range(30):
        c = RNG.normal(0.0, 4.0, 6)
        x_cold, _ = solve_box_qp(H, c, lo, hi)
        x_warm, _ = solve_box_qp(H, c, lo, hi, RNG.uniform(-1, 1, 6))
        assert x_warm == pytest.approx(x_cold, abs=1e-9)


def test_abs_sectors_from_the_table_by_hand():
    """T1's sector from T2: distance sqrt(0.1334^2 + 0.11^2) = 0.1729 m, x/D = 5.763, width
    19 - 0.763 (19 - 17.8) deg between the table's 5 and 6; centred on the bearing from T2
    to T1."""
    d = math.hypot(1.0678 - 0.9344, 0.0 - 0.11)
    xd = d / 0.03
    width = 19.0 + (xd - 5.0) * (17.8 - 19.0)
    assert abs_sector_deg(xd) == pytest.approx(width, abs=1e-9)
    secs = forbidden_sectors(ThrusterSetConfig())
    centre = math.atan2(0.0 - 0.11, 1.0678 - 0.9344)
    assert any(c == pytest.approx(centre) and hw == pytest.approx(math.radians(width) / 2)
               for c, hw in secs[0])
    # bow and stern groups are more than 15 diameters apart: no sector between them
    assert len(secs[0]) == 2 and len(secs[3]) == 2
    assert abs_sector_deg(16.0) is None


def test_no_jet_at_the_fixed_angles_points_into_a_sector():
    """So the thruster-thruster term of the loss model does not act as the basin ran."""
    th = ThrusterSetConfig()
    secs = forbidden_sectors(th)
    for i, d in enumerate(th.geometry.delta_rad):
        assert not in_sector(d, secs[i])                 # forward thrust
        assert not in_sector(d + math.pi, secs[i])       # reverse thrust


def test_rotatable_azimuths_respect_rate_limits_bounds_and_sectors():
    cfg = _cfg(method="qp_azimuth", dt_s=0.01)
    al = Allocator(cfg)
    secs = forbidden_sectors(cfg.thrusters)
    step = cfg.thrusters.propeller.alpha_dot_max_rad_s * cfg.dt_s
    hi = cfg.thrusters.propeller.thrust_max_n * cfg.thrusters.loss.forward_factor
    prev = np.array(al.alpha)
    tau = RNG.normal(0.0, 1.0, 3)
    for k in range(1500):
        if k % 100 == 0:
            tau = RNG.normal(0.0, 1.5, 3)
        a = al.allocate(tau)
        alpha = np.array(a.alpha_rad)
        assert np.abs(ssa(alpha - prev)).max() <= step + 1e-12
        f = np.array(a.f_n)
        assert np.all(f >= 0.0) and np.all(f <= hi + 1e-9)
        for i in range(6):
            assert not in_sector(alpha[i], secs[i]) or in_sector(prev[i], secs[i])
        prev = alpha


def test_rotatable_azimuths_converge_to_a_reachable_force():
    al = Allocator(_cfg(method="qp_azimuth"))
    for tau in ([1.0, 0.5, 0.2], [-1.5, 0.0, 0.0], [0.0, -1.0, 0.4]):
        for _ in range(400):                    # 4 s at 100 Hz; half a turn takes 1.6 s
            a = al.allocate(tau)
        assert np.abs(a.residual).max() < 1e-3


def test_non_finite_force_is_refused():
    with pytest.raises(ValueError, match="non-finite force"):
        Allocator(AllocatorConfig()).allocate([math.nan, 0.0, 0.0])
