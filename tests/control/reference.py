"""The control laws once more, in numpy matrices straight from the equations (ERRATA readings),
to hold the scalar implementation of csad_control.laws to the mathematics."""
import numpy as np

from csad_model import rot, skew_r, ssa


def kinematics(model, eta, nu, ref, dref, ddref, g, q=np.zeros(3), dq=np.zeros(3)):
    R = rot(eta[2])
    e = np.array([eta[0] - ref[0], eta[1] - ref[1], ssa(eta[2] - ref[2])])
    z1 = R.T @ e
    kp = 1 / np.sqrt(z1[0] ** 2 + z1[1] ** 2 + g.delta_p ** 2)
    kq = 1 / np.sqrt(z1[2] ** 2 + g.delta_psi ** 2)
    G1 = np.diag(g.gamma1)
    K1 = G1 @ np.diag([kp, kp, kq])
    alpha = R.T @ dref - K1 @ z1 - R.T @ q
    S = skew_r(nu[2])
    dz1 = S.T @ z1 + nu - R.T @ dref
    dkp = -(z1[:2] @ dz1[:2]) / (z1[0] ** 2 + z1[1] ** 2 + g.delta_p ** 2) ** 1.5
    dkq = -(z1[2] * dz1[2]) / (z1[2] ** 2 + g.delta_psi ** 2) ** 1.5
    dK1 = G1 @ np.diag([dkp, dkp, dkq])
    dalpha = (R.T @ ddref + S.T @ R.T @ dref - dK1 @ z1 - K1 @ dz1
              - S.T @ R.T @ q - R.T @ dq)
    return z1, alpha, dalpha


def nominal_tau(model, eta, nu, ref, dref, ddref, g, linear=False):
    z1, alpha, dalpha = kinematics(model, eta, nu, ref, dref, ddref, g)
    z2 = nu - alpha
    G2 = np.diag(g.gamma2) @ model.M
    if linear:
        K2 = G2
    else:
        k = 1 / np.sqrt(z2[0] ** 2 + z2[1] ** 2 + g.delta_v ** 2)
        kr = 1 / np.sqrt(z2[2] ** 2 + g.delta_r ** 2)
        K2 = G2 @ np.diag([k, k, kr])
    return model.M @ dalpha + model.C(nu) @ alpha + model.D(nu) @ alpha - K2 @ z2
