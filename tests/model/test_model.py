"""csad_model: properties from Section 2.1, hand-worked values, steady states, refusals."""
import math
import warnings

import numpy as np
import pytest
import yaml

import csad_model
from csad_model import ModelError, ModelWarning

pytestmark = pytest.mark.core

SETS = ["lab2", "lab2_table44", "lab1", "towing"]


def _load(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        return csad_model.load(name)


@pytest.mark.parametrize("name", SETS)
def test_mass_matrix_symmetric_positive_definite(name):
    M = _load(name).M
    assert np.allclose(M, M.T, atol=0.0)
    assert np.linalg.eigvalsh(M).min() > 0.0


@pytest.mark.parametrize("name", SETS)
def test_coriolis_skew_symmetric_for_random_nu(name):
    model = _load(name)
    rng = np.random.default_rng(1)
    for nu in rng.normal(scale=[0.3, 0.1, 0.1], size=(200, 3)):
        C = model.C(nu)
        assert np.allclose(C, -C.T, atol=1e-12)
        # a skew C does no work: nu^T C(nu) nu = 0
        assert abs(nu @ C @ nu) < 1e-12


@pytest.mark.parametrize("name", SETS + ["lab2_asym"])
def test_coriolis_is_rigid_body_plus_added_mass_eqs_2_7_to_2_11(name):
    """C(nu) = C_RB(nu) + C_A(nu) written from the two matrices of the thesis (not the folded
    c13 = a_v v + a_r r of the model): C_RB[0,2] = -m (x_g r + v), C_RB[1,2] = m u;
    C_A[0,2] = Y_vd v + Y_rd r, C_A[1,2] = -X_ud u (Y_rd the mean with N_vd where symmetrized)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        model = csad_model.load(name, plant=True)
    p = model.params
    y_rd = 0.5 * (p.Y_rd + p.N_vd) if p.symmetrize_added_mass else p.Y_rd
    rng = np.random.default_rng(11)
    for u, v, r in rng.normal(scale=[0.3, 0.1, 0.1], size=(200, 3)):
        c_rb = np.array([[0, 0, -p.m * (p.x_g * r + v)], [0, 0, p.m * u],
                         [p.m * (p.x_g * r + v), -p.m * u, 0]])
        c_a = np.array([[0, 0, p.Y_vd * v + y_rd * r], [0, 0, -p.X_ud * u],
                        [-(p.Y_vd * v + y_rd * r), p.X_ud * u, 0]])
        assert np.allclose(model.C([u, v, r]), c_rb + c_a, rtol=1e-13, atol=1e-13)
        c13, c23, *d = model.cd_entries(u, v, r)
        assert (c13, c23) == (model.C([u, v, r])[0, 2], model.C([u, v, r])[1, 2])
        D = model.D([u, v, r])
        assert d == [D[0, 0], D[1, 1], D[1, 2], D[2, 1], D[2, 2]]
        want = model.C([u, v, r]) @ (u, v, r) + D @ (u, v, r)
        assert np.allclose(model.coriolis_damping_xyz(u, v, r), want, rtol=1e-13, atol=1e-13)


def test_lab2_mass_matrix_by_hand():
    M = csad_model.load("lab2").M
    m, xg = 127.92, 0.0375
    y_rd_sym = 0.5 * (-0.525 + -0.157)
    assert M[0, 0] == pytest.approx(m + 10.0)
    assert M[1, 1] == pytest.approx(m + 105.0)
    assert M[1, 2] == pytest.approx(m * xg - y_rd_sym)
    assert M[2, 2] == pytest.approx(61.967 + 3.4950)


def test_nu_dot_pure_surge_by_hand():
    model = csad_model.load("lab2")
    # u = 0.1 m/s, 1 N surge: d11 = -X_u - X_uuu u^2 = 5.1 + 18.6312 * 0.01
    d11 = 5.1 + 18.6312 * 0.01
    expected_u_dot = (1.0 - d11 * 0.1) / 137.92
    got = model.nu_dot([0.1, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert got[0] == pytest.approx(expected_u_dot, rel=1e-12)
    assert got[1] == pytest.approx(0.0, abs=1e-15)
    assert got[2] == pytest.approx(0.0, abs=1e-15)


def test_nu_dot_pure_sway_by_hand():
    model = csad_model.load("lab2")
    v = 0.1
    d22 = 10.16 + 0.8647 * v + 665.1745 * v * v      # -Y_v - Y_vv|v| - Y_vvv v^2
    d32 = 0.2388 * v                                 # -N_vv |v|
    fy, fn = -d22 * v, -d32 * v                      # C(nu) nu = 0 when u = r = 0
    m22, m23, m33 = 127.92 + 105.0, 127.92 * 0.0375 + 0.341, 61.967 + 3.495
    det = m22 * m33 - m23 * m23
    expected = [0.0, (m33 * fy - m23 * fn) / det, (-m23 * fy + m22 * fn) / det]
    got = model.nu_dot([0.0, v, 0.0], [0.0, 0.0, 0.0])
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_nu_dot_uncertainty_factors_eq_3_1():
    model = csad_model.load("lab2")
    nu, tau, w = np.array([0.2, -0.05, 0.03]), np.array([1.0, -0.5, 0.2]), np.array([0.1, 0.2, -0.1])
    delta, sigma, rho = 1.5, 2.0, 0.8
    expected = np.linalg.solve(delta * model.M,
                               rho * tau + w - delta * model.C(nu) @ nu - sigma * model.D(nu) @ nu)
    got = model.nu_dot(nu, tau, delta=delta, sigma=sigma, rho=rho, w_body=w)
    assert np.allclose(got, expected, rtol=1e-12, atol=1e-15)


def test_damping_matrix_entries_follow_appendix_a3():
    model = csad_model.load("lab2")
    u, v, r = 0.2, -0.1, 0.05
    D = model.D([u, v, r])
    d23 = 6.25 + 3.65 * abs(r) + 0.845 * abs(v) - 10.0 * u     # Yur = -X_ud = 10
    d32 = 0.2388 * abs(v) - 0.08 * abs(r) - 95.0 * u           # Nuv = -(Y_vd - X_ud) = 95
    d33 = 14.55 + 9.9597 * abs(r) - 0.08 * abs(v) + 0.3101 * r * r - 0.341 * u   # Nur = -Y_rd(sym)
    assert D[1, 2] == pytest.approx(d23)
    assert D[2, 1] == pytest.approx(d32)
    assert D[2, 2] == pytest.approx(d33)


def test_rot_and_ssa():
    R = csad_model.rot(0.3)
    assert np.allclose(R.T @ R, np.eye(3))
    assert np.allclose(R @ [1.0, 0.0, 0.0], [math.cos(0.3), math.sin(0.3), 0.0])
    assert csad_model.ssa(math.pi) == pytest.approx(-math.pi)
    assert csad_model.ssa(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert np.allclose(csad_model.ssa(np.array([0.1, 2 * math.pi + 0.1, -7.0])),
                       [0.1, 0.1, -7.0 + 2 * math.pi])


# Constant thrusts that hold lab2 at the measured top speeds of Section 4.3.2 (documented in the
# README): surge 3.436 N; sway 1.979 N with 0.0028 N m yaw; yaw 1.728 N m with 0.734 N sway.
TOP_SPEED_THRUSTS = [
    ((3.436, 0.0, 0.0), 0, 0.4142),
    ((0.0, 1.979, 0.0028), 1, 0.109),
    ((-0.0626, 0.734, 1.728), 2, math.radians(6.327)),
]


@pytest.mark.parametrize("tau, dof, top", TOP_SPEED_THRUSTS)
def test_lab2_top_speeds_under_constant_thrust(tau, dof, top):
    model = csad_model.load("lab2")
    eta, nu = np.zeros(3), np.zeros(3)
    for _ in range(12000):                      # 120 s at 100 Hz, RK4
        eta, nu = csad_model.step(model, eta, nu, tau, 0.01)
    assert nu[dof] == pytest.approx(top, rel=0.005)
    others = [abs(nu[i]) for i in range(3) if i != dof]
    assert max(others) < 0.05 * top


def test_rk4_is_fourth_order():
    model = csad_model.load("lab2")
    eta0, nu0, tau = np.zeros(3), np.array([0.3, 0.05, 0.05]), (2.0, 1.0, 0.5)

    def run(dt):
        eta, nu = eta0, nu0
        for _ in range(int(round(2.0 / dt))):
            eta, nu = csad_model.step(model, eta, nu, tau, dt)
        return np.concatenate([eta, nu])

    ref = run(0.001)
    e1 = np.abs(run(0.04) - ref).max()
    e2 = np.abs(run(0.02) - ref).max()
    assert 10.0 < e1 / e2 < 24.0          # ~16 for a 4th-order method


def test_unknown_set_is_refused_with_the_names_known():
    with pytest.raises(ModelError, match=r"unknown parameter set 'lab9'.*lab2"):
        csad_model.load("lab9")


def _write(tmp_path, data, name="custom"):
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _lab2_data():
    return yaml.safe_load(open(csad_model.config_dirs()[-1] / "lab2.yaml"))


def test_missing_coefficient_is_named(tmp_path):
    data = _lab2_data()
    del data["N_rrr"]
    with pytest.raises(ModelError, match="missing coefficient.*N_rrr"):
        csad_model.load(path=_write(tmp_path, data))


def test_asymmetric_mass_refused_for_a_controller_allowed_for_a_plant(tmp_path):
    data = _lab2_data()
    data["symmetrize_added_mass"] = False
    with pytest.raises(ModelError, match="not symmetric.*allowed for a plant"):
        csad_model.load(path=_write(tmp_path, data))
    model = csad_model.load(path=_write(tmp_path, data), plant=True)
    assert not model.symmetric


@pytest.mark.parametrize("name, base", [("lab2_asym", "lab2"), ("lab1_asym", "lab1")])
def test_as_printed_sets_keep_y_rd_and_n_vd(name, base):
    """Issue 12.7: A.3 / Table 2.1 exactly as printed, for a plant; the same coefficients as
    the base set, M[1,2] = m x_g - Y_rd and M[2,1] = m x_g - N_vd."""
    import pickle
    from csad_control.config import ControlConfig
    from csad_control.core import Controller, ControllerError
    from csad_model.config import build
    with pytest.raises(ModelError, match="not symmetric"):
        csad_model.load(name)
    m = _load_plant(name)
    b = _load(base)
    p = m.params
    for k in csad_model.VesselParams.coefficient_names():
        assert getattr(p, k) == getattr(b.params, k), k
    assert m.M[1, 2] == pytest.approx(p.m * p.x_g - p.Y_rd)
    assert m.M[2, 1] == pytest.approx(p.m * p.x_g - p.N_vd)
    assert m.M[1, 2] != m.M[2, 1]
    assert np.linalg.eigvalsh(0.5 * (m.M + m.M.T)).min() > 0.0
    # M nu_dot = tau - C nu - D nu with the asymmetric M
    rng = np.random.default_rng(2)
    for _ in range(20):
        nu, tau = rng.normal(scale=[0.2, 0.05, 0.05]), rng.normal(size=3)
        lhs = m.M @ m.nu_dot(nu, tau)
        assert np.allclose(lhs, tau - m.C(nu) @ nu - m.D(nu) @ nu, atol=1e-12)
    assert not pickle.loads(pickle.dumps(m)).symmetric
    with pytest.raises(ControllerError, match="refused for a controller"):
        Controller(build(ControlConfig, {"vessel": base}), m)


def _load_plant(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        return csad_model.load(name, plant=True)


def test_indefinite_mass_refused(tmp_path):
    data = _lab2_data()
    data["N_rd"] = 100.0        # "removed" inertia: I_z - N_rd < 0
    with pytest.raises(ModelError, match="not positive definite"):
        csad_model.load(path=_write(tmp_path, data))


def test_non_numeric_coefficient_refused(tmp_path):
    data = _lab2_data()
    data["X_u"] = "fast"
    with pytest.raises(ModelError, match="X_u must be a finite number"):
        csad_model.load(path=_write(tmp_path, data))


def test_negative_damping_in_envelope_warns_where(tmp_path):
    data = _lab2_data()
    data["Y_v"] = 5.0           # sway damping that pushes
    with pytest.warns(ModelWarning, match=r"not dissipative.*worst at u="):
        csad_model.load(path=_write(tmp_path, data))


def test_lab2_loads_without_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        csad_model.load("lab2")
        csad_model.load("lab1")


def test_loading_overrides_for_todays_ship():
    model = csad_model.load("lab2", m=140.0, x_g=0.05)
    assert model.M[0, 0] == pytest.approx(150.0)
    with pytest.raises(ModelError, match="unknown model coefficient"):
        csad_model.load("lab2", mass=140.0)


@pytest.mark.parametrize("name", SETS)
def test_fast_nu_dot_equals_the_matrix_form_of_eq_3_1(name):
    """The folded hot path against (delta M)^-1 (rho tau + w - delta C nu - sigma D nu)."""
    model = _load(name)
    rng = np.random.default_rng(7)
    for _ in range(200):
        nu = rng.uniform(-1, 1, 3) * (0.4, 0.15, 0.15)
        tau = rng.uniform(-3, 3, 3)
        w = rng.uniform(-0.5, 0.5, 3)
        dl, sg, rh = rng.uniform(0.7, 1.3, 3)
        want = np.linalg.solve(dl * model.M, rh * tau + w - dl * model.C(nu) @ nu
                               - sg * model.D(nu) @ nu)
        got = model.nu_dot_xyz(*nu, *tau, dl, sg, rh, *w)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12)


def test_written_out_rk4_equals_the_textbook_stages():
    model = csad_model.load("lab2")

    def f(x, tau):
        c, s = math.cos(x[2]), math.sin(x[2])
        nd = model.nu_dot(x[3:], tau, 0.9, 1.1, 1.05, (0.1, -0.2, 0.05))
        return np.array([c * x[3] - s * x[4], s * x[3] + c * x[4], x[5], *nd])

    x = np.array([0.5, -1.0, 2.9, 0.2, -0.05, 0.08])
    tau, h = (2.0, -1.0, 0.4), 0.01
    k1 = f(x, tau)
    k2 = f(x + 0.5 * h * k1, tau)
    k3 = f(x + 0.5 * h * k2, tau)
    k4 = f(x + h * k3, tau)
    want = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    got = csad_model.rk4_step(model, tuple(x), tau, h, (0.9, 1.1, 1.05), (0.1, -0.2, 0.05))
    assert np.allclose(got, want, rtol=1e-14, atol=1e-15)


def test_rk4_inlined_rotation_is_frames_body_to_ned():
    """rk4_step writes R(psi) out (the hot path); the same stages with frames.body_to_ned give
    the same floats, bit for bit."""
    from csad_model.frames import body_to_ned
    model = csad_model.load("lab2")
    f = model.nu_dot_xyz

    def rk4_with_helper(state, tau, h, unc, w):
        x, y, p, u, v, r = state
        h2 = 0.5 * h
        x1, y1 = body_to_ned(p, u, v)
        a1, b1, d1 = f(u, v, r, *tau, *unc, *w)
        p2, u2, v2, r2 = p + h2 * r, u + h2 * a1, v + h2 * b1, r + h2 * d1
        x2, y2 = body_to_ned(p2, u2, v2)
        a2, b2, d2 = f(u2, v2, r2, *tau, *unc, *w)
        p3, u3, v3, r3 = p + h2 * r2, u + h2 * a2, v + h2 * b2, r + h2 * d2
        x3, y3 = body_to_ned(p3, u3, v3)
        a3, b3, d3 = f(u3, v3, r3, *tau, *unc, *w)
        p4, u4, v4, r4 = p + h * r3, u + h * a3, v + h * b3, r + h * d3
        x4, y4 = body_to_ned(p4, u4, v4)
        a4, b4, d4 = f(u4, v4, r4, *tau, *unc, *w)
        h6 = h / 6.0
        return (x + h6 * (x1 + 2.0 * x2 + 2.0 * x3 + x4),
                y + h6 * (y1 + 2.0 * y2 + 2.0 * y3 + y4),
                p + h6 * (r + 2.0 * r2 + 2.0 * r3 + r4),
                u + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
                v + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
                r + h6 * (d1 + 2.0 * d2 + 2.0 * d3 + d4))

    rng = np.random.default_rng(5)
    for _ in range(300):
        state = tuple(rng.uniform(-1, 1, 6) * (5, 5, 4, 0.4, 0.15, 0.15))
        tau = tuple(rng.uniform(-3, 3, 3))
        unc = tuple(rng.uniform(0.7, 1.3, 3))
        w = tuple(rng.uniform(-0.5, 0.5, 3))
        assert csad_model.rk4_step(model, state, tau, 0.01, unc, w) == \
            rk4_with_helper(state, tau, 0.01, unc, w)


def test_model_pickles_for_worker_processes():
    import pickle
    model = csad_model.load("lab2")
    copy = pickle.loads(pickle.dumps(model))
    assert copy.nu_dot_xyz(0.1, 0.02, 0.01, 1, 2, 3) == model.nu_dot_xyz(0.1, 0.02, 0.01, 1, 2, 3)


def test_heading_roundtrip_is_the_message_conversion_bit_for_bit():
    from csad_model.frames import quat_to_yaw, roundtrip, yaw_to_quat
    angles = [0.0, -0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2, 1e-300, -1e-300,
              *np.random.default_rng(3).uniform(-4.0, 4.0, 2000).tolist()]
    for a in angles:
        want = quat_to_yaw(*yaw_to_quat(a))
        got = roundtrip(a)
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), a
