"""A minimal closed loop of the cores for the control proofs: the plant (nominal unless told),
the controller fed the true state, a fixed target."""
import numpy as np

import csad_model
from csad_control.config import ControlConfig
from csad_control.core import Controller, Target
from csad_model.config import build
from csad_model.frames import ned_to_body

MODEL = csad_model.load("lab2")
#: the columns of simulate's log (tau: the force that acted)
LOG_COLUMNS = ("t", "x", "y", "psi", "u", "v", "r", "tau_x", "tau_y", "tau_n")
COL = {name: i for i, name in enumerate(LOG_COLUMNS)}


def config(**kw):
    return build(ControlConfig, kw)


def simulate(cfg, target_eta, t_end, *, dt=0.01, eta0=(0.0, 0.0, 0.0), w_ned=(0.0, 0.0, 0.0),
             callback=None, substeps=1, actuator=None, feed_attained=False):
    """The loop; ``actuator(tau_applied) -> tau`` is what the thrusters give (default: all of
    it); with ``feed_attained`` the controller is told that force (``set_attained``), as the
    twin does after the allocator. The log's last three columns are the force that acted."""
    ctl = Controller(cfg, MODEL)
    state = (*eta0, 0.0, 0.0, 0.0)
    target = Target(tuple(target_eta))
    out = []
    n = int(round(t_end / dt))
    for k in range(n):
        t = k * dt
        eta, nu = state[:3], state[3:]
        res = ctl.step(t, eta, nu, target)
        if callback is not None:
            callback(k, t, eta, nu, ctl, res)
        tau = res.tau_applied if actuator is None else tuple(actuator(res.tau_applied))
        if feed_attained:
            ctl.set_attained(tau, t)
        out.append((t, *eta, *nu, *tau))
        w_body = (*ned_to_body(eta[2], w_ned[0], w_ned[1]), w_ned[2])
        for _ in range(substeps):
            state = csad_model.rk4_step(MODEL, state, tau, dt / substeps, (1.0, 1.0, 1.0),
                                        w_body)
    return ctl, np.array(out)


def lyapunov_v1_v2(model, eta, nu, ref, gains):
    """V1 + V2 = z1^T z1 / 2 + z2^T M z2 / 2 (eqs. 2.37, 2.48) for a fixed target."""
    from csad_control.laws import kinematics
    z1, alpha, _, _ = kinematics(tuple(eta), tuple(nu), tuple(ref), (0, 0, 0), (0, 0, 0), gains)
    z2 = np.array(nu) - np.array(alpha)
    return 0.5 * float(np.dot(z1, z1)) + 0.5 * float(z2 @ model.M @ z2)
