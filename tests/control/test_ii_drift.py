"""I&I on a ship at rest with white noise on the measured yaw rate (issue 12.1, 12.2).

The one-sided difference of the dPhi term makes theta change by Gamma Phi_{k-1}^T M (z2_k -
z2_{k-1}); Phi holds the measured r and the z2 increment its noise, so the N_r estimate drifts
at -Gamma_Nr M33 sigma_r^2 / h per second. The midpoint form (laws.IIAdaptation) has zero
expected effect of the noise.
"""
import math

import numpy as np
import pytest

import csad_model
from csad_control.config import ControlConfig
from csad_control.core import Controller, Target
from csad_control.laws import PHI_NAMES
from csad_model.config import build

pytestmark = pytest.mark.core

MODEL = csad_model.load("lab1")
I_NR = PHI_NAMES.index("N_r")
SIGMA_R = 5e-3          # rad/s
H = 0.01                # s
T_END = 20.0            # s


def _drift(form, seed=1, **ii):
    """phi^_Nr(T_END) - phi^_Nr(0) on a ship at rest fed white noise on r."""
    cfg = build(ControlConfig, {"law": "ii", "handling": "none", "vessel": "lab1",
                                "ii.dphi_form": form, **{f"ii.{k}": v for k, v in ii.items()}})
    ctl = Controller(cfg, MODEL)
    rng = np.random.default_rng(seed)
    start = ctl.ii.phi_hat[I_NR]
    for k in range(int(round(T_END / H))):
        ctl.step(k * H, (0.0, 0.0, 0.0), (0.0, 0.0, float(rng.normal(0.0, SIGMA_R))), Target())
    return ctl.ii.phi_hat[I_NR] - start, ctl


def _predicted():
    gamma = ControlConfig().ii.gamma_k[I_NR]
    m33 = MODEL.m_entries()[4]
    return -gamma * m33 * SIGMA_R ** 2 / H * T_END


def test_one_sided_difference_reproduces_the_predicted_drift():
    pred = _predicted()                       # -11.4 over 20 s (Gamma 3, M33 75.97)
    drift, _ = _drift("backward")
    assert drift == pytest.approx(pred, rel=0.1), (drift, pred)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_midpoint_form_has_no_noise_drift(seed):
    pred = _predicted()
    drift, ctl = _drift("midpoint", seed)
    assert abs(drift) < 0.05 * abs(pred), (drift, pred)
    assert not ctl.diagnostics()["phi_hat_at_bound"]


def test_phi_hat_stays_in_its_sign_preserving_box_and_says_so():
    """The one-sided form drifts N_r by -0.57/s: after 60 s phi^_Nr would be -41 against the
    nominal -6.92; it stops at phi_ratio[1] = 4 times nominal, keeps its sign, and the
    controller's diagnostics report phi_hat_at_bound."""
    global T_END
    old, T_END = T_END, 60.0
    try:
        drift, ctl = _drift("backward")
    finally:
        T_END = old
    nominal = ctl.ii.phi0[I_NR]
    assert ctl.ii.phi_hat[I_NR] == pytest.approx(4.0 * nominal, rel=1e-3)
    assert all(lo <= x <= hi for lo, x, hi in zip(ctl.ii.phi_lo, ctl.ii.phi_hat, ctl.ii.phi_hi))
    d = ctl.diagnostics()
    assert d["phi_hat_bound_ticks"] > 1000, d
    # without the bound the same run ends far beyond it
    free, _ = _drift_free()
    assert free < 4.0 * nominal - 5.0


def _drift_free():
    global T_END
    old, T_END = T_END, 60.0
    try:
        return _drift("backward", phi_ratio=[0.0, 100.0])
    finally:
        T_END = old


def test_phi_ratio_must_hold_the_nominal_value():
    from csad_model.config import ConfigError
    with pytest.raises(ConfigError, match="phi_ratio"):
        build(ControlConfig, {"ii.phi_ratio": [1.5, 4.0]})
