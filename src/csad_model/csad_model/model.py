"""The CSAD 3-DOF vessel model of Section 2.1 and Appendix A.3 (Saeterdal 2018).

Everything here is plain Python/numpy, no ROS. The hot paths (``nu_dot_xyz`` and the RK4 step
in :mod:`csad_model.integrate`) work on floats in closed form: a 3x3 problem is far cheaper that
way than through general numpy calls, and the simulators call it millions of times.

Frames: ``eta_ned = [x, y, psi]`` in ``map_ned`` (x North, y East, psi clockwise about z-down),
``nu_body = [u, v, r]`` in ``base_link_frd``; SI units (m, rad, s, N, N m).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from typing import Sequence

import numpy as np

from .errors import ModelError

#: Operating envelope in which damping must stay dissipative (|u|, |v|, |r|), m/s, m/s, rad/s.
ENVELOPE = (0.5, 0.2, 0.2)


@dataclass(frozen=True)
class VesselParams:
    """Every coefficient of the model, named as in Table 2.1 / Appendix A.3 (SI units)."""

    name: str
    m: float
    I_z: float
    x_g: float
    X_ud: float
    Y_vd: float
    Y_rd: float
    N_vd: float
    N_rd: float
    X_u: float
    Y_v: float
    Y_r: float
    N_v: float
    N_r: float
    X_uu: float
    X_uuu: float
    Y_vv: float
    Y_vvv: float
    Y_rr: float
    Y_rrr: float
    N_vv: float
    N_vvv: float
    N_rr: float
    N_rrr: float
    Y_rv: float
    Y_vr: float
    N_rv: float
    N_vr: float
    symmetrize_added_mass: bool = False
    munk: bool = True
    source: str = ""

    @classmethod
    def coefficient_names(cls) -> tuple[str, ...]:
        """Names of the numeric coefficients (everything a set must give)."""
        return tuple(f.name for f in fields(cls)
                     if f.name not in ("name", "symmetrize_added_mass", "munk", "source"))

    def replace(self, **changes) -> "VesselParams":
        """A copy with some coefficients changed (e.g. today's mass or x_g)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = set(changes) - set(data)
        if unknown:
            raise ModelError(f"unknown model coefficient(s) {sorted(unknown)}; "
                             f"expected some of {', '.join(self.coefficient_names())}")
        data.update(changes)
        return VesselParams(**data)


def rot(psi: float) -> np.ndarray:
    """Rotation R(psi) from body to NED, eq. (2.3)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def skew_r(r: float) -> np.ndarray:
    """S(r) of paper eq. (28): dR/dt = R S(r)."""
    return np.array([[0.0, -r, 0.0], [r, 0.0, 0.0], [0.0, 0.0, 0.0]])


_PI = math.pi
_TWO_PI = 2.0 * math.pi


def ssa(angle):
    """Smallest signed angle: wrap ``angle`` (rad, scalar or array) to [-pi, pi)."""
    if type(angle) is float:                     # the hot path: a plain float
        return (angle + _PI) % _TWO_PI - _PI
    if isinstance(angle, float | int):
        return (float(angle) + _PI) % _TWO_PI - _PI
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


class VesselModel:
    """M, C(nu), D(nu) and nu_dot of eqs. (2.2)-(2.22) and (3.1) for one parameter set.

    Attributes
    ----------
    params : VesselParams
    M : ndarray (3, 3)
        Rigid-body plus added mass, eqs. (2.4)-(2.6). Symmetric positive definite.
    M_inv : ndarray (3, 3)
    """

    def __init__(self, params: VesselParams, *, allow_asymmetric: bool = False):
        self.params = p = params
        self.allow_asymmetric = bool(allow_asymmetric)
        y_rd, n_vd = p.Y_rd, p.N_vd
        if p.symmetrize_added_mass:
            y_rd = n_vd = 0.5 * (p.Y_rd + p.N_vd)
        self._y_rd = y_rd
        m11 = p.m - p.X_ud
        m22 = p.m - p.Y_vd
        m23 = p.m * p.x_g - y_rd
        m32 = p.m * p.x_g - n_vd
        m33 = p.I_z - p.N_rd
        M = np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m32, m33]])
        self.symmetric = abs(m23 - m32) <= 1e-9 * max(1.0, abs(m23))
        if not self.symmetric and not allow_asymmetric:
            raise ModelError(
                f"set '{p.name}': M is not symmetric (M[1,2]={m23:.6g}, M[2,1]={m32:.6g}: "
                f"Y_rd={p.Y_rd} and N_vd={p.N_vd} differ); allowed for a plant "
                f"(csad_model.load(..., plant=True)), refused for a controller's or observer's "
                f"model (their Lyapunov designs need M = M^T): set symmetrize_added_mass: true "
                f"to use the mean")
        eig = np.linalg.eigvalsh(0.5 * (M + M.T))
        if eig.min() <= 0.0:
            raise ModelError(f"set '{p.name}': M is not positive definite "
                             f"(eigenvalues {np.round(eig, 6).tolist()})")
        self.M = M
        self.M.setflags(write=False)
        self.M_inv = np.linalg.inv(M)
        self.M_inv.setflags(write=False)
        # Closed-form inverse of the block-diagonal M for the hot path.
        det = m22 * m33 - m23 * m32
        self._i11 = 1.0 / m11
        self._i22, self._i23 = m33 / det, -m23 / det
        self._i32, self._i33 = -m32 / det, m22 / det
        # Munk terms, eqs. (2.20)-(2.22) as corrected in ERRATA.
        if p.munk:
            self.Yur = -p.X_ud
            self.Nuv = -(p.Y_vd - p.X_ud)
            self.Nur = -y_rd
        else:
            self.Yur = self.Nuv = self.Nur = 0.0
        self._cd = self._make_cd_xyz()
        self.nu_dot_xyz = self._make_nu_dot_xyz()

    def _make_cd_xyz(self):
        """Build ``_cd``: the non-zero entries of C(nu) and D(nu), the one place they are written.

        C(nu) = C_RB(nu) + C_A(nu), eqs. (2.7)-(2.11), as c13 = a_v v + a_r r, c23 = a_u u with
        a_v = Y_vd - m, a_r = Y_rd - m x_g, a_u = m - X_ud; D(nu) = D_L + D_NL(nu) of eqs.
        (2.12)-(2.22) with the Munk terms as corrected in ERRATA. Coefficients are folded into
        locals once: ``nu_dot_xyz`` (the hot path), ``C``, ``D``, ``cd_entries`` and
        ``coriolis_damping_xyz`` all call it.
        """
        p = self.params
        a_v = p.Y_vd - p.m
        a_r = self._y_rd - p.m * p.x_g
        a_u = p.m - p.X_ud
        X_u, X_uu, X_uuu = p.X_u, p.X_uu, p.X_uuu
        Y_v, Y_vv, Y_rv, Y_vvv = p.Y_v, p.Y_vv, p.Y_rv, p.Y_vvv
        Y_r, Y_rr, Y_vr, Y_rrr, Yur = p.Y_r, p.Y_rr, p.Y_vr, p.Y_rrr, self.Yur
        N_v, N_vv, N_rv, N_vvv, Nuv = p.N_v, p.N_vv, p.N_rv, p.N_vvv, self.Nuv
        N_r, N_rr, N_vr, N_rrr, Nur = p.N_r, p.N_rr, p.N_vr, p.N_rrr, self.Nur

        def cd_xyz(u, v, r):
            """(c13, c23, d11, d22, d23, d32, d33) at nu = (u, v, r), floats."""
            au = u if u >= 0.0 else -u
            av = v if v >= 0.0 else -v
            ar = r if r >= 0.0 else -r
            return (a_v * v + a_r * r,
                    a_u * u,
                    -X_u - X_uu * au - X_uuu * u * u,
                    -Y_v - Y_vv * av - Y_rv * ar - Y_vvv * v * v,
                    -Y_r - Y_rr * ar - Y_vr * av - Y_rrr * r * r - Yur * u,
                    -N_v - N_vv * av - N_rv * ar - N_vvv * v * v - Nuv * u,
                    -N_r - N_rr * ar - N_vr * av - N_rrr * r * r - Nur * u)

        return cd_xyz

    def _make_nu_dot_xyz(self):
        """Build ``nu_dot_xyz``: eq. (3.1) on floats, C and D from ``_cd``.

        The hot path of every simulator (four calls per RK4 step). It is the model's only
        implementation of nu_dot; ``nu_dot`` (arrays) and the matrices ``C``/``D`` are checked
        against it in the tests.
        """
        cd = self._cd
        i11, i22, i23, i32, i33 = self._i11, self._i22, self._i23, self._i32, self._i33

        def nu_dot_xyz(u, v, r, tx, ty, tn, delta=1.0, sigma=1.0, rho=1.0,
                       wx=0.0, wy=0.0, wn=0.0):
            """nu_dot of eq. (3.1) on floats: (delta M)^-1 (rho tau + w - delta C nu - sigma D nu).

            Returns (u_dot, v_dot, r_dot) in m/s^2, m/s^2, rad/s^2.
            """
            c13, c23, d11, d22, d23, d32, d33 = cd(u, v, r)
            fx = rho * tx + wx - delta * (c13 * r) - sigma * (d11 * u)
            fy = rho * ty + wy - delta * (c23 * r) - sigma * (d22 * v + d23 * r)
            fn = rho * tn + wn - delta * (-c13 * u - c23 * v) - sigma * (d32 * v + d33 * r)
            if delta != 1.0:
                k = 1.0 / delta
                return (k * i11 * fx, k * (i22 * fy + i23 * fn), k * (i32 * fy + i33 * fn))
            return (i11 * fx, i22 * fy + i23 * fn, i32 * fy + i33 * fn)

        return nu_dot_xyz

    # ---------------------------------------------------------------- matrices (public API)
    def C(self, nu_body: Sequence[float]) -> np.ndarray:
        """C(nu) = C_RB(nu) + C_A(nu), eqs. (2.7)-(2.11). Skew-symmetric."""
        c13, c23 = self._cd(*(float(x) for x in nu_body))[:2]
        return np.array([[0.0, 0.0, c13], [0.0, 0.0, c23], [-c13, -c23, 0.0]])

    def D(self, nu_body: Sequence[float]) -> np.ndarray:
        """D(nu) = D_L + D_NL(nu) with Munk terms, eqs. (2.12)-(2.22), as in Appendix A.3."""
        d11, d22, d23, d32, d33 = self._cd(*(float(x) for x in nu_body))[2:]
        return np.array([[d11, 0.0, 0.0], [0.0, d22, d23], [0.0, d32, d33]])

    # ---------------------------------------------------------------- hot path (floats)
    def m_entries(self):
        """(m11, m22, m23, m32, m33) of M (the other entries are zero)."""
        M = self.M
        return float(M[0, 0]), float(M[1, 1]), float(M[1, 2]), float(M[2, 1]), float(M[2, 2])

    def cd_entries(self, u: float, v: float, r: float):
        """(c13, c23, d11, d22, d23, d32, d33): the non-zero entries of C(nu) and D(nu).

        C(nu) = [[0, 0, c13], [0, 0, c23], [-c13, -c23, 0]].
        """
        return self._cd(u, v, r)

    def coriolis_damping_xyz(self, u: float, v: float, r: float):
        """C(nu) nu + D(nu) nu as three floats (the known forces of eq. 2.2)."""
        c13, c23, d11, d22, d23, d32, d33 = self._cd(u, v, r)
        return (c13 * r + d11 * u,
                c23 * r + d22 * v + d23 * r,
                -c13 * u - c23 * v + d32 * v + d33 * r)

    def minv_xyz(self, fx: float, fy: float, fn: float):
        """M^-1 f in closed form."""
        return (self._i11 * fx, self._i22 * fy + self._i23 * fn, self._i32 * fy + self._i33 * fn)

    def nu_dot(self, nu, tau, delta=1.0, sigma=1.0, rho=1.0, w_body=(0.0, 0.0, 0.0)):
        """Body acceleration nu_dot, eq. (3.1) with the uncertainty of eqs. (2.23)-(2.25).

        Parameters
        ----------
        nu : array_like (3,)  body velocity [u, v, r] (m/s, m/s, rad/s)
        tau : array_like (3,)  commanded body force [X, Y, N] (N, N, N m)
        delta, sigma, rho : float  uncertainty: M* = delta M, C* = delta C, D* = sigma D,
            tau* = rho tau
        w_body : array_like (3,)  disturbance force in the body frame (N, N, N m)

        Returns
        -------
        ndarray (3,)  nu_dot (m/s^2, m/s^2, rad/s^2)
        """
        u, v, r = (float(x) for x in nu)
        tx, ty, tn = (float(x) for x in tau)
        wx, wy, wn = (float(x) for x in w_body)
        return np.array(self.nu_dot_xyz(u, v, r, tx, ty, tn, delta, sigma, rho, wx, wy, wn))

    # ---------------------------------------------------------------- analysis
    def dissipation_check(self, envelope=ENVELOPE, n: int = 9):
        """Grid points of the envelope where nu^T D(nu) nu < 0 (damping that adds energy)."""
        bad = []
        for u in np.linspace(-envelope[0], envelope[0], n):
            for v in np.linspace(-envelope[1], envelope[1], n):
                for r in np.linspace(-envelope[2], envelope[2], n):
                    nu = np.array([u, v, r])
                    power = float(nu @ self.D(nu) @ nu)
                    if power < -1e-12:
                        bad.append((float(u), float(v), float(r), power))
        return bad

    def steady_thrust(self, nu_body) -> np.ndarray:
        """The force that holds a constant body velocity: C(nu) nu + D(nu) nu (nu_dot = 0)."""
        u, v, r = (float(x) for x in nu_body)
        return np.array(self.coriolis_damping_xyz(u, v, r))

    def __reduce__(self):
        # the hot-path closure does not pickle; rebuild the model from its parameters
        return (_rebuild, (self.params, self.allow_asymmetric))

    def __repr__(self) -> str:
        return f"VesselModel('{self.params.name}')"


def _rebuild(params, allow_asymmetric):
    return VesselModel(params, allow_asymmetric=allow_asymmetric)


def build(params: VesselParams, *, warn: bool = True,
          allow_asymmetric: bool = False) -> VesselModel:
    """Build and validate a model; warn where damping is not dissipative in the envelope.
    ``allow_asymmetric``: accept M != M^T (a plant's model only, issue 12.7)."""
    model = VesselModel(params, allow_asymmetric=allow_asymmetric)
    if warn:
        bad = model.dissipation_check()
        if bad:
            worst = min(bad, key=lambda b: b[3])
            warnings.warn(
                f"set '{params.name}': damping is not dissipative at {len(bad)} grid points of the "
                f"operating envelope |u|<={ENVELOPE[0]}, |v|<={ENVELOPE[1]}, |r|<={ENVELOPE[2]}; "
                f"worst at u={worst[0]:.3f} m/s, v={worst[1]:.3f} m/s, r={worst[2]:.3f} rad/s "
                f"(nu^T D nu = {worst[3]:.4g} W)", ModelWarning, stacklevel=3)
    return model


class ModelWarning(UserWarning):
    """A parameter set that loads but behaves unphysically somewhere."""
