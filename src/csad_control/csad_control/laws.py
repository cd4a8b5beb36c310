"""The control laws of Saeterdal (2018) on floats: NP-NV, NP-LV, L1 adaptive, I&I adaptive.

Vectors are 3-tuples of floats (x, y, psi) in ``map_ned`` or (u, v, r) in ``base_link_frd``;
a 3x3 problem costs far less in closed form than through numpy, and the campaigns run millions
of steps. ``tests/control/reference.py`` re-implements every law with numpy matrices straight
from the equations, and the tests hold the two together.
"""
from __future__ import annotations

import math

from csad_model import ssa
from csad_model.frames import ned_to_body, pose_error_body

Vec = tuple  # (float, float, float)


def _mvec(me, y):
    """M y with me = (m11, m22, m23, m32, m33)."""
    m11, m22, m23, m32, m33 = me
    return (m11 * y[0], m22 * y[1] + m23 * y[2], m32 * y[1] + m33 * y[2])


def kinematics(eta_ned, nu_body, ref_ned, dref_ned, ddref_ned, gains, q_ned=(0.0, 0.0, 0.0),
               dq_ned=(0.0, 0.0, 0.0)):
    """Pose error z1, desired velocity alpha and its derivative alpha_dot.

    z1 = R^T (eta - eta_ref), heading wrapped with ssa (eq. 2.35, ERRATA: the paper's (29)
    prints R); alpha = R^T d(eta_ref) - K1(z1) z1 - R^T q (eq. 2.43 corrected, and eq. 2.33 in
    the ERRATA reading with q = K_a z0 for the command governor; q = 0 without it);
    alpha_dot = R^T dd(eta_ref) + S^T R^T d(eta_ref) - dK1 z1 - K1 dz1 - S^T R^T q - R^T dq,
    with dz1 = S(r)^T z1 + nu - R^T d(eta_ref) and dK1 of paper eq. (33).

    Returns (z1, alpha, alpha_dot, dz1), each a 3-tuple.
    """
    psi = eta_ned[2]
    u, v, r = nu_body
    z1x, z1y, z1p = pose_error_body(eta_ned, ref_ned)
    vtx, vty = ned_to_body(psi, dref_ned[0], dref_ned[1])          # R^T d(eta_ref)
    vtp = dref_ned[2]
    atx, aty = ned_to_body(psi, ddref_ned[0], ddref_ned[1])        # R^T dd(eta_ref)
    atp = ddref_ned[2]
    qx, qy = ned_to_body(psi, q_ned[0], q_ned[1])                  # R^T q
    qp = q_ned[2]
    dqx, dqy = ned_to_body(psi, dq_ned[0], dq_ned[1])              # R^T dq
    dqp = dq_ned[2]
    g1 = gains.gamma1
    kp = 1.0 / math.sqrt(z1x * z1x + z1y * z1y + gains.delta_p * gains.delta_p)
    kq = 1.0 / math.sqrt(z1p * z1p + gains.delta_psi * gains.delta_psi)
    k1x, k1y, k1p = g1[0] * kp, g1[1] * kp, g1[2] * kq
    ax, ay, ap = vtx - k1x * z1x - qx, vty - k1y * z1y - qy, vtp - k1p * z1p - qp
    # dz1 = S(r)^T z1 + nu - R^T d(eta_ref); S(r)^T w = (r w_y, -r w_x, 0)
    dz1x, dz1y, dz1p = r * z1y + u - vtx, -r * z1x + v - vty, r - vtp
    dkp = -(z1x * dz1x + z1y * dz1y) * kp * kp * kp
    dkq = -(z1p * dz1p) * kq * kq * kq
    dax = atx + r * vty - g1[0] * dkp * z1x - k1x * dz1x - r * qy - dqx
    day = aty - r * vtx - g1[1] * dkp * z1y - k1y * dz1y + r * qx - dqy
    dap = atp - g1[2] * dkq * z1p - k1p * dz1p - dqp
    return (z1x, z1y, z1p), (ax, ay, ap), (dax, day, dap), (dz1x, dz1y, dz1p)


def velocity_feedback(me, z2, gains, linear: bool):
    """K2(z2) z2 with K2 = Gamma_2 diag(k, k, k_r) (ERRATA reading of paper eq. 35), or the
    linear Gamma_2 z2 of NP-LV (paper eq. 26). Gamma_2 = diag(gamma2) M."""
    if linear:
        w = z2
    else:
        k = 1.0 / math.sqrt(z2[0] * z2[0] + z2[1] * z2[1] + gains.delta_v * gains.delta_v)
        kr = 1.0 / math.sqrt(z2[2] * z2[2] + gains.delta_r * gains.delta_r)
        w = (k * z2[0], k * z2[1], kr * z2[2])
    mw = _mvec(me, w)
    g2 = gains.gamma2
    return (g2[0] * mw[0], g2[1] * mw[1], g2[2] * mw[2])


def nominal_tau(model, me, nu_body, alpha, dalpha, gains, linear: bool):
    """tau = M alpha_dot + C(nu) alpha + D(nu) alpha - K2 z2, paper eq. (34) (NP-NV) or (26)
    (NP-LV); eqs. (2.46), (2.51) print "(C - D)", a typo (ERRATA). Returns (tau, z2)."""
    u, v, r = nu_body
    c13, c23, d11, d22, d23, d32, d33 = model.cd_entries(u, v, r)
    z2 = (u - alpha[0], v - alpha[1], r - alpha[2])
    ma = _mvec(me, dalpha)
    kz = velocity_feedback(me, z2, gains, linear)
    tau = (ma[0] + c13 * alpha[2] + d11 * alpha[0] - kz[0],
           ma[1] + c23 * alpha[2] + d22 * alpha[1] + d23 * alpha[2] - kz[1],
           ma[2] - c13 * alpha[0] - c23 * alpha[1] + d32 * alpha[1] + d33 * alpha[2] - kz[2])
    return tau, z2


class L1Adaptation:
    """State predictor and adaptation of the L1 law (eqs. 2.55-2.62, ERRATA signs).

    d(eta^) = -L1 (eta^ - eta) + R nu
    d(nu^)  = -L2 (nu^ - nu) + M^-1 (tau + R^T w^ - C(nu) nu - D(nu) nu)
    d(w^)   = -gamma_w R (nu^ - nu)

    ``tau`` must be the force actually applied over the step (after MRS). w^ estimates a NED
    disturbance; it is projected on the box |w^_i| <= w_max_i. Explicit Euler at the tick rate.
    Lyapunov function (2.59): V = |w~|^2 / (2 gamma_w) + |eta~|^2 / 2 + nu~^T M nu~ / 2.
    """

    __slots__ = ("model", "gains", "eta_hat", "nu_hat", "w_hat", "saturated")

    def __init__(self, model, gains):
        self.model = model
        self.gains = gains
        self.eta_hat = (0.0, 0.0, 0.0)
        self.nu_hat = (0.0, 0.0, 0.0)
        self.w_hat = (0.0, 0.0, 0.0)
        self.saturated = False

    def reset(self, eta_ned, nu_body, w_ned=(0.0, 0.0, 0.0)):
        """Start from the current data: predictor on the measurement, w^ as given."""
        self.eta_hat = tuple(float(x) for x in eta_ned)
        self.nu_hat = tuple(float(x) for x in nu_body)
        self.w_hat = self._project(w_ned)

    def _project(self, w):
        """Projection on the box |w^_i| <= w_max_i (sets ``saturated``)."""
        m0, m1, m2 = self.gains.w_max
        w0, w1, w2 = float(w[0]), float(w[1]), float(w[2])
        p0 = -m0 if w0 < -m0 else (m0 if w0 > m0 else w0)
        p1 = -m1 if w1 < -m1 else (m1 if w1 > m1 else w1)
        p2 = -m2 if w2 < -m2 else (m2 if w2 > m2 else w2)
        self.saturated = p0 != w0 or p1 != w1 or p2 != w2
        return (p0, p1, p2)

    def step(self, dt_s, eta_ned, nu_body, tau_applied):
        """One explicit Euler step of (2.57)-(2.58) and the adaptation (2.60) over ``dt_s``.

        R(psi) is written inline here (R^T w^, R nu, R nu~), the exception the house style
        allows for a hot loop: one cos/sin per tick, and the sums of eq. (2.57) keep their
        order of operations (the numbers of every run so far). ``tests/control/test_laws.py``
        (``test_l1_step_is_the_predictor_of_eq_2_57_with_frames_rotations``) holds it equal
        to the same step written with ``csad_model.frames`` and ``csad_model.rot``.
        """
        g = self.gains
        x, y, psi = eta_ned
        u, v, r = nu_body
        c, s = math.cos(psi), math.sin(psi)
        ehx, ehy, ehp = self.eta_hat
        etx, ety, etp = ehx - x, ehy - y, ssa(ehp - psi)
        nhu, nhv, nhr = self.nu_hat
        ntu, ntv, ntr = nhu - u, nhv - v, nhr - r
        wx, wy, wn = self.w_hat
        # R^T w^
        bwx, bwy = c * wx + s * wy, -s * wx + c * wy
        fx, fy, fn = self.model.coriolis_damping_xyz(u, v, r)
        ax, ay, an = self.model.minv_xyz(tau_applied[0] + bwx - fx, tau_applied[1] + bwy - fy,
                                         tau_applied[2] + wn - fn)
        h = dt_s
        self.eta_hat = (ehx + h * (-g.l1 * etx + c * u - s * v),
                        ehy + h * (-g.l1 * ety + s * u + c * v),
                        ehp + h * (-g.l1 * etp + r))
        self.nu_hat = (nhu + h * (-g.l2 * ntu + ax), nhv + h * (-g.l2 * ntv + ay),
                       nhr + h * (-g.l2 * ntr + an))
        gw = g.gamma_w * h
        w_new = (wx - gw * (c * ntu - s * ntv), wy - gw * (s * ntu + c * ntv), wn - gw * ntr)
        # one isfinite on the sum: NaN and +-inf propagate through a sum of floats
        if not math.isfinite(sum(w_new) + sum(self.nu_hat) + sum(self.eta_hat)):
            self.reset(eta_ned, nu_body)
            return False
        self.w_hat = self._project(w_new)
        return True

    def lyapunov(self, eta_ned, nu_body, w_true_ned):
        """V of eq. (2.59) for a known true disturbance (for tests)."""
        me = self.model.m_entries()
        et = (self.eta_hat[0] - eta_ned[0], self.eta_hat[1] - eta_ned[1],
              ssa(self.eta_hat[2] - eta_ned[2]))
        nt = tuple(self.nu_hat[i] - nu_body[i] for i in range(3))
        wt = tuple(self.w_hat[i] - w_true_ned[i] for i in range(3))
        mn = _mvec(me, nt)
        return (sum(a * a for a in wt) / (2.0 * self.gains.gamma_w)
                + 0.5 * sum(a * a for a in et) + 0.5 * sum(nt[i] * mn[i] for i in range(3)))


class LowPass:
    """First-order low-pass y' = 2 pi f_c (u - y) on a 3-vector, discretised exactly for an
    input held over the step: y += (1 - exp(-2 pi f_c h)) (u - y). The "L1 LP" variant of
    Section 4.2.1 (Figure 4.7): the control input filtered with f_c = 100 Hz. At the 100 Hz
    tick that passes 99.8 % of a change in one tick, which is why the thesis saw no reduction
    of the noise in the control signal (Figure 4.9)."""

    __slots__ = ("w", "y")

    def __init__(self, cutoff_hz: float):
        self.w = 2.0 * math.pi * cutoff_hz
        self.y = None

    def reset(self, y=None):
        self.y = None if y is None else tuple(float(x) for x in y)

    def step(self, dt_s, u):
        if self.y is None or dt_s <= 0.0:
            self.y = tuple(u) if self.y is None else self.y
            return self.y
        a = 1.0 - math.exp(-self.w * dt_s)
        y = self.y
        self.y = (y[0] + a * (u[0] - y[0]), y[1] + a * (u[1] - y[1]), y[2] + a * (u[2] - y[2]))
        return self.y


# --------------------------------------------------------------------------- I&I
#: Names of the I&I parameters phi, eq. (2.72) in the ERRATA reading.
PHI_NAMES = ("Y_rv", "Y_r", "Y_vr", "Y_rr", "N_rv", "N_r", "N_vr", "N_rr", "w_x", "w_y", "w_n")


def ii_regressor(nu_body, psi):
    """Phi(nu, psi) of eq. (2.71) in the ERRATA reading: a 3x11 matrix as three row tuples.

    Row 2 (sway) holds |r|v, r, |v|r, |r|r under the Y parameters, row 3 (yaw) the same under
    the N parameters, and the last three columns are R^T (the NED disturbance in the body frame).
    """
    u, v, r = nu_body
    c, s = math.cos(psi), math.sin(psi)
    a = (abs(r) * v, r, abs(v) * r, abs(r) * r)
    z4 = (0.0, 0.0, 0.0, 0.0)
    return ((0.0,) * 8 + (c, s, 0.0),
            a + z4 + (-s, c, 0.0),
            z4 + a + (0.0, 0.0, 1.0))


def nominal_phi(model):
    """phi of the nominal model (the damping parameters; zero disturbance)."""
    p = model.params
    return (p.Y_rv, p.Y_r, p.Y_vr, p.Y_rr, p.N_rv, p.N_r, p.N_vr, p.N_rr, 0.0, 0.0, 0.0)


def _compact(nu_body, psi):
    """The non-zero entries of Phi (eq. 2.71): (|r|v, r, |v|r, |r|r, cos psi, sin psi).

    Phi = [[0]*8 + [c, s, 0], [a, 0, 0, 0, 0, -s, c, 0], [0, 0, 0, 0, a, 0, 0, 1]] with
    a = the first four; the products below use that structure instead of 3 x 11 loops.
    """
    u, v, r = nu_body
    ar = r if r >= 0.0 else -r
    av = v if v >= 0.0 else -v
    return (ar * v, r, av * r, ar * r, math.cos(psi), math.sin(psi))


def _phi_mul(k, theta, one=1.0):
    """Phi theta for Phi in compact form ``k`` (``one``: the constant yaw entry, 0 for dPhi)."""
    a0, a1, a2, a3, c, s = k
    t = theta
    # the last three columns of Phi are R^T: (c t8 + s t9, -s t8 + c t9) is
    # csad_model.frames.ned_to_body(psi, t8, t9) written inline (hot loop; cos/sin come in
    # ``k``); test_laws.py holds the two equal
    return (c * t[8] + s * t[9],
            a0 * t[0] + a1 * t[1] + a2 * t[2] + a3 * t[3] - s * t[8] + c * t[9],
            a0 * t[4] + a1 * t[5] + a2 * t[6] + a3 * t[7] + one * t[10])


def _phi_t_mul(k, y, one=1.0):
    """Phi^T y (11 entries) for Phi in compact form ``k``."""
    a0, a1, a2, a3, c, s = k
    y0, y1, y2 = y
    # (c y0 - s y1, s y0 + c y1) = R (y0, y1): frames.body_to_ned written inline (hot loop)
    return (a0 * y1, a1 * y1, a2 * y1, a3 * y1, a0 * y2, a1 * y2, a2 * y2, a3 * y2,
            c * y0 - s * y1, s * y0 + c * y1, one * y2)


class IIAdaptation:
    """Immersion and Invariance adaptation, derived anew (ERRATA: (2.82)-(2.83) inconsistent).

    Model (2.70): M nu_dot = tau - C(nu) nu + g(nu) nu + Phi(nu, psi) phi, with phi the eight
    sway/yaw damping parameters and the NED disturbance w, and g(nu) nu the known rest of
    -D(nu) nu. Estimate theta = phi^ + beta with

        beta = Gamma Phi^T M z2                                     (replaces 2.81)
        d(phi^) = -Gamma dPhi^T M z2
                  - Gamma Phi^T (tau - M alpha_dot - C nu + g nu + Phi theta)   (replaces 2.82)

    so that, with phi~ = theta - phi and M z2_dot = tau - M alpha_dot - C nu + g nu + Phi phi,
    d(phi~)/dt = -Gamma Phi^T Phi phi~ exactly: the estimate converges wherever Phi is exciting,
    whatever the control law. The control law (replaces 2.83) is

        tau = M alpha_dot + C(nu) nu - g(nu) nu - K2 z2 - Phi theta

    giving M z2_dot = -K2 z2 - Phi phi~. ``tau`` in the update is the force actually applied.

    Discretisation (issue 12.1). The continuous law is d(theta) = Gamma Phi^T (M dz2 - e dt),
    e = tau - M alpha_dot - C nu + g nu + Phi theta: the dPhi^T M z2 term of d(phi^) is there
    only to cancel the dPhi part of d(beta) = Gamma (dPhi^T M z2 + Phi^T M dz2). Over a tick
    of length h the update is (``dphi_form: midpoint``, the default)

        phi^_k = phi^_{k-1} - Gamma (Phi_k - Phi_{k-1})^T (M z2_k + M z2_{k-1}) / 2
                 - h Gamma Phi_k^T e_k

    so that theta_k - theta_{k-1} = Gamma ((Phi_k + Phi_{k-1}) / 2)^T M (z2_k - z2_{k-1})
    - h Gamma Phi_k^T e_k (before projection): the product rule telescopes exactly, and white
    measurement noise n on r (in Phi and in z2) has zero expected effect, since
    E[(n_k + n_{k-1}) (n_k - n_{k-1})] / 2 = 0. The one-sided form (``backward``) multiplies
    the difference by M z2_k; theta then moves by Gamma Phi_{k-1}^T M (z2_k - z2_{k-1}), whose
    mean is -Gamma M33 sigma_r^2 per tick in N_r: a drift of -Gamma M33 sigma_r^2 / h per
    second (tests/control/test_ii_drift.py reproduces it and its absence).

    Bounds (issue 12.2). phi^ itself is projected after every update: a damping parameter
    stays between ``phi_ratio[0]`` and ``phi_ratio[1]`` times its nominal value (its sign is
    kept; a parameter with a zero nominal value within +-``phi_zero_bound``), the disturbance
    within +-``phi_max[8:]``. theta = phi^ + beta is kept inside the box
    |theta_i - phi_nominal_i| <= phi_max_i. ``phi_at_bound`` / ``saturated`` say when either
    projection is active (reported on /diagnostics).

    Sway demand (issue 12.3, kept as designed): beta adds about 0.3 M z2 of velocity feedback
    (the thesis notes it in 3.2.2), so I&I asks for more sway force than the other laws. On
    lab2 with the estimator (twin, seeds 1-3) the unconstrained I&I's sway demand has an rms of
    4.2 N and peaks of 12.6 N against the plant's limit of 1.98 N (above it 25 % of the time);
    NP-NV 1.17 N rms / 5.9 N peak (9 %), L1 1.57 N / 6.2 N (13 %). The controller reports such
    a demand on /diagnostics (``actuator_limit``).
    """

    __slots__ = ("model", "gains", "phi_hat", "phi0", "_prev_phi", "_prev_mz", "saturated",
                 "me", "phi_lo", "phi_hi", "phi_at_bound", "bound_ticks", "_midpoint")

    def __init__(self, model, gains):
        self.model = model
        self.gains = gains
        self.me = model.m_entries()
        self.phi0 = nominal_phi(model)
        lo, hi = [], []
        r0, r1 = gains.phi_ratio
        for j in range(11):
            p = self.phi0[j]
            if j >= 8:
                b = gains.phi_max[j]
                lo.append(-b)
                hi.append(b)
            elif p == 0.0:
                lo.append(-gains.phi_zero_bound)
                hi.append(gains.phi_zero_bound)
            else:
                a, b = r0 * p, r1 * p
                lo.append(min(a, b))
                hi.append(max(a, b))
        self.phi_lo, self.phi_hi = tuple(lo), tuple(hi)
        self._midpoint = gains.dphi_form == "midpoint"
        self.phi_hat = self.phi0
        self._prev_phi = None
        self._prev_mz = None
        self.saturated = False
        self.phi_at_bound = False
        self.bound_ticks = 0

    def reset(self, theta=None):
        self.phi_hat = self._bound_phi(theta) if theta is not None else self.phi0
        self._prev_phi = None
        self._prev_mz = None

    def _bound_phi(self, ph):
        """Projection of phi^ on its sign-preserving box (sets ``phi_at_bound``)."""
        lo, hi = self.phi_lo, self.phi_hi
        out = tuple(lo[j] if ph[j] < lo[j] else (hi[j] if ph[j] > hi[j] else float(ph[j]))
                    for j in range(11))
        self.phi_at_bound = out != tuple(ph)
        return out

    def known_forces(self, nu_body):
        """C(nu) nu - g(nu) nu = C nu + D nu + Phi_d phi_d,nominal (the known part)."""
        u, v, r = nu_body
        fx, fy, fn = self.model.coriolis_damping_xyz(u, v, r)
        p0 = self.phi0
        a = (abs(r) * v, r, abs(v) * r, abs(r) * r)
        return (fx, fy + sum(a[i] * p0[i] for i in range(4)),
                fn + sum(a[i] * p0[4 + i] for i in range(4)))

    def beta(self, k, z2):
        mz = _mvec(self.me, z2)
        gk = self.gains.gamma_k
        pt = _phi_t_mul(k, mz)
        return tuple(gk[j] * pt[j] for j in range(11))

    def theta(self, k, z2):
        b = self.beta(k, z2)
        ph = self.phi_hat
        return self._project(tuple(ph[j] + b[j] for j in range(11)))

    def _project(self, th):
        pm, p0 = self.gains.phi_max, self.phi0
        out = []
        for j in range(11):
            lo, hi, x = p0[j] - pm[j], p0[j] + pm[j], th[j]
            out.append(lo if x < lo else (hi if x > hi else x))
        out = tuple(out)
        self.saturated = out != th
        return out

    def step(self, dt_s, nu_body, psi, z2, dalpha, tau_applied):
        """Advance phi^ over dt_s with the applied force; returns the new theta."""
        k = _compact(nu_body, psi)
        mz = _mvec(self.me, z2)
        prev, prev_mz = self._prev_phi, self._prev_mz
        self._prev_phi, self._prev_mz = k, mz
        th = self.theta(k, z2)
        kf = self.known_forces(nu_body)
        ma = _mvec(self.me, dalpha)
        pth = _phi_mul(k, th)
        e = (tau_applied[0] - ma[0] - kf[0] + pth[0], tau_applied[1] - ma[1] - kf[1] + pth[1],
             tau_applied[2] - ma[2] - kf[2] + pth[2])
        b = _phi_t_mul(k, e)
        gk = self.gains.gamma_k
        ph = self.phi_hat
        if prev is None or dt_s <= 0.0:
            new = tuple(ph[j] - dt_s * gk[j] * b[j] for j in range(11))
        else:
            # h dPhi^T (M z2): the difference of Phi over the tick (its constant entry: zero)
            # times M z2 at the midpoint of the tick (see the class docstring), or at its end
            dk = tuple(k[i] - prev[i] for i in range(6))
            if self._midpoint:
                mz_mid = (0.5 * (mz[0] + prev_mz[0]), 0.5 * (mz[1] + prev_mz[1]),
                          0.5 * (mz[2] + prev_mz[2]))
            else:
                mz_mid = mz
            a = _phi_t_mul(dk, mz_mid, one=0.0)
            new = tuple(ph[j] - gk[j] * (a[j] + dt_s * b[j]) for j in range(11))
        if not math.isfinite(sum(new)):
            self.reset()
            return self.theta(k, z2)
        self.phi_hat = self._bound_phi(new)
        if self.phi_at_bound:
            self.bound_ticks += 1
        return self.theta(k, z2)

    def tau(self, nu_body, psi, z2, dalpha, gains_nominal):
        """The I&I control law for the present theta."""
        k = _compact(nu_body, psi)
        th = self.theta(k, z2)
        ma = _mvec(self.me, dalpha)
        kf = self.known_forces(nu_body)
        kz = velocity_feedback(self.me, z2, gains_nominal, linear=False)
        pth = _phi_mul(k, th)
        return (ma[0] + kf[0] - kz[0] - pth[0], ma[1] + kf[1] - kz[1] - pth[1],
                ma[2] + kf[2] - kz[2] - pth[2])
