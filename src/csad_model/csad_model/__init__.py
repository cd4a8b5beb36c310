"""csad_model: the one CSAD vessel model (Saeterdal 2018, Section 2.1 and Appendix A.3).

Public API::

    model = csad_model.load(name="lab2", path=None)   # VesselModel
    model.M, model.C(nu), model.D(nu)
    model.nu_dot(nu, tau, delta=1.0, sigma=1.0, rho=1.0, w_body=(0.0, 0.0, 0.0))
    csad_model.rot(psi), csad_model.ssa(angle)
    csad_model.step(model, eta, nu, tau, dt_s)       # RK4 by default
"""
from .errors import ModelError
from .integrate import euler_step, rk4_step, step
from .model import ENVELOPE, ModelWarning, VesselModel, VesselParams, build, rot, skew_r, ssa
from .params import available, config_dirs, load, params_from_mapping

#: Measured top speeds of CSAD in the lab, Section 4.3.2: surge m/s, sway m/s, yaw rad/s.
TOP_SPEEDS = (0.4142, 0.109, 0.11042698177368122)  # 6.327 deg/s

__all__ = [
    "ENVELOPE", "ModelError", "ModelWarning", "TOP_SPEEDS", "VesselModel", "VesselParams",
    "available", "build", "config_dirs", "euler_step", "load", "params_from_mapping", "rk4_step",
    "rot", "skew_r", "ssa", "step",
]
