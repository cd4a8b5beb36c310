"""Controller configuration: gains of Tables 3.2, 4.1 and 4.6 as frozen dataclasses."""
from __future__ import annotations

import math
from dataclasses import dataclass

from csad_model.config import ConfigError, check_value, param, specs

LAWS = ("npnv", "nplv", "l1", "ii")
HANDLINGS = ("none", "mrs", "cg", "mrs+cg")
DPHI_FORMS = ("midpoint", "backward")


@dataclass(frozen=True)
class NominalGains:
    """Gains of the cascaded NP-NV / NP-LV law, eqs. (2.53)-(2.54) and paper (32), (35)."""

    gamma1: tuple = param((0.08, 0.08, 0.0698), "Gamma_1 diagonal (m/s, m/s, rad/s: K1 z1 "
                          "saturates at gamma1); at most 2 (the CSAD's top speed is ~0.5 m/s)",
                          lo=0.0, hi=2.0)
    gamma2: tuple = param((0.2, 0.2, 0.1745), "Gamma_2 = diag(gamma2) M (1/s); at most 10 "
                          "(the law is sampled at 10 Hz: gamma2 * 0.1 s < 1)", lo=0.0, hi=10.0)
    delta_p: float = param(0.5, "Delta_p of K1, position (m); at most the basin's 100 m",
                           lo=0.0, lo_open=True, hi=100.0)
    delta_psi: float = param(0.5, "Delta_psi of K1, heading (rad); at most 10", lo=0.0,
                             lo_open=True, hi=10.0)
    delta_v: float = param(0.7, "Delta_v of K2, linear velocity (m/s); at most 10", lo=0.0,
                           lo_open=True, hi=10.0)
    delta_r: float = param(1.0, "Delta_r of K2, yaw rate (rad/s); at most 10", lo=0.0,
                           lo_open=True, hi=10.0)


@dataclass(frozen=True)
class L1Gains:
    """State predictor and adaptation of the L1 law, eqs. (2.57)-(2.62) as corrected in ERRATA."""

    l1: float = param((2 * math.pi) ** 2, "predictor gain L1 = l1 I (1/s); at most 200 (explicit "
                      "Euler at the 100 Hz tick is unstable above 2/h)", lo=0.0, lo_open=True,
                      hi=200.0)
    l2: float = param(14.4 * math.pi, "predictor gain L2 = l2 I (1/s); Table 4.6: 14.4 pi; at "
                      "most 200 (explicit Euler at 100 Hz)", lo=0.0, lo_open=True, hi=200.0)
    gamma_w: float = param((20 * math.pi) ** 2 / 4, "adaptation gain gamma_w; at most 1e5",
                           lo=0.0, hi=1e5)
    w_max: tuple = param((10.0, 10.0, 5.0), "bound of |w^| per DOF, NED (N, N, N m); at most "
                         "100 (30 times the CSAD's largest thrust)", lo=0.0, hi=100.0)
    lp_cutoff_hz: float = param(0.0, "the 'L1 LP' variant (Section 4.2.1, Figure 4.7): cut-off "
                                "of a first-order low-pass filter on the control input at the "
                                "tick (Hz; the thesis used 100); 0: no filter", lo=0.0, hi=1e4)


@dataclass(frozen=True)
class IIGains:
    """Immersion and Invariance adaptation, eqs. (2.69)-(2.86) derived anew (see laws.py)."""

    gamma_k: tuple = param((6.0, 3.0, 6.0, 6.0, 6.0, 3.0, 6.0, 6.0, 0.3, 0.3, 0.3),
                           "Gamma_k diagonal (Table 3.2); at most 1000", lo=0.0, hi=1000.0)
    phi_max: tuple = param((50.0,) * 8 + (10.0, 10.0, 5.0),
                           "bound of |phi^ + beta - phi_nominal| per parameter; its last three "
                           "also bound |phi^| of the NED disturbance (N, N, N m)", lo=0.0,
                           hi=1000.0)
    phi_ratio: tuple = param((0.0, 4.0), "sign-preserving box of phi^ for a damping parameter: "
                             "between phi_ratio[0] and phi_ratio[1] times its nominal value",
                             lo=0.0, hi=100.0)
    phi_zero_bound: float = param(2.0, "bound of |phi^| for a damping parameter whose nominal "
                                  "value is zero (N s/m, N s, N m s, ...)", lo=0.0, hi=100.0)
    dphi_form: str = param("midpoint", "discrete dPhi^T M z2 term: midpoint (noise has zero "
                           "expected effect) or backward (the one-sided form, biased by "
                           "-Gamma M sigma^2 / h per s; kept for comparison)",
                           choices=DPHI_FORMS)

    def validate(self):
        lo, hi = self.phi_ratio
        if not lo <= 1.0 <= hi:
            raise ConfigError(f"ii.phi_ratio: [{lo}, {hi}] must hold the nominal value (ratio "
                              "1), i.e. phi_ratio[0] <= 1 <= phi_ratio[1]")


@dataclass(frozen=True)
class MRSConfig:
    """Magnitude-rate saturation, eq. (2.34) / paper (24)."""

    sat_m: tuple = param((2.0, 1.5, 1.0), "magnitude limits [X, Y, N] (N, N, N m); at most 50 "
                         "(15 times the CSAD's largest thrust)", lo=0.0, lo_open=True, hi=50.0)
    sat_r: tuple = param((1.9, 1.1, 0.8), "rate limits (N/s, N/s, N m/s); at most 100", lo=0.0,
                         lo_open=True, hi=100.0)
    rate_factor: float = param(1.0, "factor on sat_r (Table 4.1 runs: 1.2, 1.5); at most 10",
                               lo=0.0, lo_open=True, hi=10.0)
    K: tuple = param((4.0, 3.0, 2.0), "tracking gain K diagonal (1/s); at most 50 (K h < 1 at "
                     "the 100 Hz tick)", lo=0.0, lo_open=True, hi=50.0)
    tau_c_rate: str = param("held", "d(tau_c) of the law output held over control_period_s: "
                            "held (difference at the tick: one spike per law update, clipped "
                            "by sat_r; the thesis' reading, see actuators.py) or spread (each "
                            "change spread over the control period)", choices=("held", "spread"))


@dataclass(frozen=True)
class CGConfig:
    """Command governor, eqs. (2.26)-(2.33) in the reading of ERRATA.

    Table 4.6 prints K_a twice (issue 12.5). We read its first row, [0.01, 0.01, 0.05], as K_a
    and the second, [0.05, 0.05, 0.01], as K_b. Evidence: the first row's symbol is set bold
    (\boldsymbol{K}_a) like K_a in eq. (2.26), the second plain like K_b there, so the second
    is most likely K_b mistyped; and the duration: the thesis says the governor lengthens the
    run by about 200 s, and this reading lengthens it less than the swapped one (twin, lab2
    L1-CG, seed 1: 652 s against 835 s, NP-NV 303 s). Neither reading reproduces the thesis'
    IAE 23 / IAEW 64 (against eta_i: 18.1 / 394 here, 26.8 / 318 swapped).
    """

    K_a: tuple = param((0.01, 0.01, 0.05), "K_a diagonal (1/s), Table 4.6 first row; at most 10",
                       lo=0.0, hi=10.0)
    K_b: tuple = param((0.05, 0.05, 0.01), "K_b diagonal (1/s), Table 4.6 second row; at most "
                       "10", lo=0.0, lo_open=True, hi=10.0)


ATTAINED_SOURCES = ("applied", "topic")


@dataclass(frozen=True)
class AttainedConfig:
    """Which force the adaptive laws and the MRS integrate with (issue 17).

    L1's predictor (2.57), I&I's adaptation (the update replacing 2.82) and the MRS state
    (2.34) integrate "the force actually applied over the step". With a generalized-force plant
    (thesis_sim, lab1) that is the controller's own output. With thrusters it is what the
    allocator attained after the thrusters' limits (``control/tau_attained``): with a saturated
    or failed thruster the output is not what acted, and integrating it winds the adaptation up.
    """

    source: str = param("applied", "force the adaptive laws and the MRS integrate: applied (the "
                        "controller's own output; no allocator) or topic (control/tau_attained "
                        "of the previous tick, from the allocator; the applied force when none "
                        "arrived for that tick, counted as attained_missing)",
                        choices=ATTAINED_SOURCES)


@dataclass(frozen=True)
class ControlConfig:
    """Everything the controller core needs; built from ROS parameters or a profile YAML."""

    law: str = param("l1", "control law", choices=LAWS)
    handling: str = param("mrs", "actuator handling", choices=HANDLINGS)
    vessel: str = param("lab2", "vessel parameter set of the controller's model")
    control_period_s: float = param(0.1, "law input/output period; output held between (s)",
                                    lo=0.001, hi=1.0)
    max_dt_s: float = param(0.5, "a gap between ticks longer than this resets the adaptive "
                            "states (s)", lo=0.001, hi=10.0)
    switch_step_fraction: float = param(0.02, "without MRS: largest step of the applied force "
                                        "per tick after a switch, as a fraction of sat_m",
                                        lo=0.0, lo_open=True, hi=1.0)
    actuator_limit: tuple = param((0.0, 0.0, 0.0), "what the thrusters give [X, Y, N] (N, N, "
                                  "N m; the plant's thrusters.limit); an applied force above it "
                                  "is reported on /diagnostics (WARN); 0: not checked",
                                  lo=0.0, hi=50.0)
    nominal: NominalGains = NominalGains()
    l1: L1Gains = L1Gains()
    ii: IIGains = IIGains()
    mrs: MRSConfig = MRSConfig()
    cg: CGConfig = CGConfig()

    attained: AttainedConfig = AttainedConfig()

    # ``law`` and ``handling`` are checked by their ``choices`` (csad_model.config.build and
    # the node's parameter sets check them there) and, for a config built directly
    # (``ControlConfig(law="l2")``), by the same specs here; the core relies on it.
    def __post_init__(self):
        for spec in _CHOICE_SPECS:
            check_value(spec, getattr(self, spec.name))

    @property
    def uses_mrs(self) -> bool:
        return self.handling in ("mrs", "mrs+cg")

    @property
    def uses_cg(self) -> bool:
        return self.handling in ("cg", "mrs+cg")


#: the specs of ControlConfig's law and handling (its __post_init__ checks them)
_CHOICE_SPECS = tuple(s for s in specs(ControlConfig) if s.name in ("law", "handling"))
