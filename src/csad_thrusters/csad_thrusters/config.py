"""CSAD's six azimuth thrusters as data, and the configurations of the allocator and the
thruster model (frozen dataclasses with :func:`csad_model.config.param`; no rclpy).

Where each fact comes from (read with the search tool; no code copied):

- **MCSimPython** (NTNU, PyPI ``mcsimpython``), ``src/MCSimPython/vessel_data/CSAD/thruster_data.py``
  (stored copy in janerikhy/Wave-Model): ``lx``, ``ly``, ``K``, ``propellerDiameter = 0.03``,
  ``n_dot_max = 5.0 [1/s^2]``, ``alpha_dot_max = 2.0 [1/s]``, ``thrust_max = 1.5 [N]``.
- **CS_Drillship_cRIO** (NTNU-MCS, the lab's cRIO software, source of the 2017 logs),
  ``Simulink system/initfile.m``: full-scale positions ``[96.1, 0], [84.1, 9.9], [84.1, -9.9],
  [-104.8, 0], [-89.2, -14.9], [-89.2, 14.9]`` m over lambda = 90; ``K_T`` (the same as
  MCSimPython's ``K``, forward = reverse), ``K_q``, ``D = 3.0/100``, ``Rho_m = 1000``,
  ``T_max = 1.5034``, ``Max_thrust = 1.5``, ``Min_thrust = -0.8``, ``Max_Acceleration = 5``,
  ``nd_slew = 2*90 % Max RPS rate [1/s^2]``, ``alpha_rate_limit = 2*360/(60*s_scaled)`` deg/s
  ("limited to 2rpm full scale", Frederich 2016, Table 2.1; ``s_scaled = 1/sqrt(lambda)``), the
  ABS-guide table of forbidden-sector widths against distance / diameter, and
  ``ctrl_custom``'s ``Lx1..Ly6`` (the MCSimPython positions) and ``T_e`` (rows ``[1 0]``,
  ``[0 1]``, ``[-Ly Lx]`` per thruster: our B(alpha)).
- **The thesis' CCTA 2018 paper** (``../shared/seed/``, Section II.A): in the experiments the
  azimuths are *fixed* at ``delta = [pi, pi/4, -pi/4, 0, 5pi/4, 3pi/4]`` rad in the body frame.
- **cybership_software_suite** (NTNU-MCS), ``cybership_config/config/drillship/
  thruster_control.yaml`` and ``cybership_thrusters/src/azimuth.cpp``: one
  ``geometry_msgs/Wrench`` per thruster on ``thruster/<name>/command``, the azimuth driver turns
  ``(force.x, force.y)`` into ``atan2`` angle and magnitude (``bow_port``, ``bow_center``,
  ``bow_starboard``, ``stern_port``, ``stern_center``, ``stern_starboard``).

Units settled here
------------------
**Azimuth rate: 2.0 rad/s (model scale).** MCSimPython writes ``alpha_dot_max = 2.0 [1/s]``; the
cRIO's thruster table writes ``2`` in a column labelled ``Deg/s``, but the same initfile derives
the rate it uses from "2 rpm full scale" with Froude time scaling: 2 rpm = 12 deg/s full scale,
times sqrt(90) = 113.8 deg/s = 1.987 rad/s at model scale (also its ``Max_rotation =
12*sqrt(lambda)``). Two of three readings in the lab's own file and MCSimPython's 2.0 agree on
about 2 rad/s; 2 deg/s would take 90 s for a half turn. So ``alpha_dot_max_rad_s = 2.0``.

**Propeller speed and its rate.** Thrust from speed is the open-water form
``T = K_T rho D^4 n|n|`` with n in rev/s (cRIO: K_T, K_q, D, rho): 1.5 N needs 57-70 rev/s.
MCSimPython's ``n`` is a scaled speed: its thrust is ``K n|n|`` with ``K = K_T``, so its n is
``n_rps * D^2 sqrt(rho)``, and its ``n_dot_max = 5`` is 5 / (D^2 sqrt(rho)) = 175.7 rev/s^2 --
the cRIO's ``nd_slew = 180`` rev/s^2 ("Max RPS rate") within 2.4 %. We take the lab's 180
rev/s^2 (0 to full thrust in 0.32-0.39 s; a literal 5 rev/s^2 would take 11-14 s, against the
thesis' MRS tuning of about 1 s from zero to full thrust, CCTA Section IV).

Positions: the MCSimPython / ``ctrl_custom`` values. The full-scale table gives |ly| = 14.9/90 =
0.1656 m for thrusters 5 and 6 against 0.1644 m (1.2 mm); the lab's allocation used 0.1644.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from csad_model.config import ConfigError, param

#: Thruster numbers as in the thesis and the cRIO (1-based), and the lab's ROS 2 names
#: (cybership_software_suite, drillship): y is starboard in the body frame (FRD).
NAMES = ("bow_center", "bow_starboard", "bow_port", "stern_center", "stern_port",
         "stern_starboard")
N_THRUSTERS = 6

#: Positions in the body frame (m), MCSimPython thruster_data.py = cRIO ctrl_custom Lx1..Ly6.
LX_M = (1.0678, 0.9344, 0.9344, -1.1644, -0.9911, -0.9911)
LY_M = (0.0, 0.11, -0.11, 0.0, -0.1644, 0.1644)
#: The fixed azimuths of the thesis' experiments (CCTA 2018, Section II.A), rad, body frame.
DELTA_RAD = (math.pi, math.pi / 4, -math.pi / 4, 0.0, 5 * math.pi / 4, 3 * math.pi / 4)
#: Open-water thrust and torque coefficients (cRIO initfile K_T / K_q; MCSimPython K = K_T).
K_T = (0.3763, 0.3901, 0.3776, 0.5641, 0.4799, 0.5588)
K_Q = (0.0113, 0.0117, 0.0113, 0.0169, 0.0144, 0.0168)
#: ABS guide table in the cRIO initfile: forbidden-sector width (deg) against the distance
#: between two thrusters over the propeller diameter (x/D = 1..15; none beyond).
ABS_XD = tuple(float(x) for x in range(1, 16))
ABS_SECTOR_DEG = (30.0, 26.3, 22.8, 20.6, 19.0, 17.8, 16.8, 16.0, 15.3, 14.7, 14.2, 13.8,
                  13.3, 13.0, 12.6)

#: The thrust-loss factor fitted to the measured top speeds (Section 4.3.2); see LossConfig
#: and ``ros2 run csad_thrusters topspeed``.
FITTED_EFFICIENCY = 0.625

METHODS = ("pinv", "qp", "qp_azimuth")
SATURATIONS = ("redistribute", "scale", "clip")
#: Thruster failure type codes (FailureConfig.scripted).
FAILURE_CODES = {1: "lost", 2: "stuck", 3: "reduced", 4: "ignore"}


def _ints_1_to_6(name, values):
    seen = set()
    for v in values:
        if v != int(v) or not 1 <= int(v) <= N_THRUSTERS:
            shown = int(v) if v == int(v) else v
            raise ConfigError(f"{name}: thruster {shown} does not exist; expected numbers "
                              "1..6")
        if int(v) in seen:
            raise ConfigError(f"{name}: thruster {int(v)} named twice")
        seen.add(int(v))


@dataclass(frozen=True)
class GeometryConfig:
    """Where the thrusters are and where the fixed azimuths point (body frame FRD)."""

    lx_m: tuple = param(LX_M, "thruster x positions, body frame (m): MCSimPython "
                        "thruster_data.py, cRIO ctrl_custom", lo=-1.5, hi=1.5)
    ly_m: tuple = param(LY_M, "thruster y positions, body frame, starboard positive (m)",
                        lo=-0.5, hi=0.5)
    delta_rad: tuple = param(DELTA_RAD, "fixed azimuth angles (rad, from body x towards y): "
                             "CCTA 2018 Section II.A", lo=-2 * math.pi, hi=2 * math.pi)


@dataclass(frozen=True)
class PropellerConfig:
    """Thrust from propeller speed and the actuator limits (cRIO initfile, MCSimPython)."""

    k_t: tuple = param(K_T, "open-water thrust coefficients K_T (cRIO initfile)", lo=0.01,
                       hi=2.0)
    k_q: tuple = param(K_Q, "open-water torque coefficients K_Q (cRIO initfile)", lo=0.0,
                       hi=0.5)
    diameter_m: float = param(0.03, "propeller diameter (m): cRIO D = 3.0/100", lo=0.005,
                              hi=0.2)
    rho_kg_m3: float = param(1000.0, "water density of the basin (kg/m^3): cRIO Rho_m",
                             lo=900.0, hi=1100.0)
    thrust_max_n: float = param(1.5, "largest forward thrust per thruster (N): cRIO "
                                "Max_thrust, MCSimPython thrust_max", lo=0.0, lo_open=True,
                                hi=20.0)
    thrust_min_n: float = param(-0.8, "largest reverse thrust per thruster (N, negative): "
                                "cRIO Min_thrust", lo=-20.0, hi=0.0)
    n_dot_max_rps2: float = param(180.0, "propeller acceleration limit (rev/s^2): cRIO "
                                  "nd_slew = 2*90; MCSimPython's 5 in its scaled speed",
                                  lo=0.0, lo_open=True, hi=1e4)
    alpha_dot_max_rad_s: float = param(2.0, "azimuth rate limit (rad/s): MCSimPython 2.0; "
                                       "cRIO 2 rpm full scale, Froude-scaled: 1.987",
                                       lo=0.0, lo_open=True, hi=100.0)

    def n_for_thrust(self, i: int, thrust_n: float) -> float:
        """Propeller speed (rev/s) for open-water thrust ``thrust_n``: inverse of
        T = K_T rho D^4 n|n|."""
        c = self.k_t[i] * self.rho_kg_m3 * self.diameter_m ** 4
        return math.copysign(math.sqrt(abs(thrust_n) / c), thrust_n)

    def thrust_for_n(self, i: int, n_rps: float) -> float:
        """Open-water thrust T = K_T rho D^4 n|n| (N)."""
        return self.k_t[i] * self.rho_kg_m3 * self.diameter_m ** 4 * n_rps * abs(n_rps)

    def torque_for_n(self, i: int, n_rps: float) -> float:
        """Shaft torque Q = K_Q rho D^5 n|n| (N m)."""
        return self.k_q[i] * self.rho_kg_m3 * self.diameter_m ** 5 * n_rps * abs(n_rps)


@dataclass(frozen=True)
class LossConfig:
    """The thrust-loss model: effective thrust = factor * open-water thrust.

    The printed limits give, by a linear program at the fixed angles, X 5.55 N, Y 3.25 N,
    N 2.69 N m; the measured top speeds of Section 4.3.2 need about 0.62 of that (X 3.436 N,
    Y 1.979 N; pure N 1.705 N m for 6.327 deg/s). At the fixed angles no thruster's jet points
    into another's ABS sector (``allocation.forbidden_sectors``, test), so the
    thruster-thruster term does not explain it; the loss is read as thruster-hull interaction
    (friction and Coanda effect of jets under a flat bottom: "loss of thrust in the order of
    30-70 %" in ship and platform tests, cfdnorway.no/projects; Bulten and Stoltenkamp, DP
    Conference 2013, "DP-capability of tilted thrusters": up to 35 % more sideways thrust when
    the jets are kept off the hull) together with whatever separates the 1.5 N bench figure
    from the basin. The three maxima are all proportional to 1.5 * forward + 0.8 * reverse
    factor at these angles, so the two factors cannot be told apart from them; both take the
    one fitted value ``FITTED_EFFICIENCY`` = 0.625, chosen to minimise the largest of the
    three top-speed errors (``ros2 run csad_thrusters topspeed``: +0.6 %, +1.4 %, -1.5 %).
    """

    forward_factor: float = param(FITTED_EFFICIENCY, "effective / open-water thrust, forward "
                                  "(fitted to the top speeds of Section 4.3.2)", lo=0.0,
                                  hi=1.0)
    reverse_factor: float = param(FITTED_EFFICIENCY, "effective / open-water thrust, reverse",
                                  lo=0.0, hi=1.0)
    interaction: bool = param(True, "thruster-thruster loss when a jet points into another "
                              "thruster's ABS sector")
    interaction_factor: float = param(0.5, "thrust factor of a thruster whose jet points into "
                                      "another's ABS sector (no source for the value: it never "
                                      "acts at the fixed angles)", lo=0.0, hi=1.0)


@dataclass(frozen=True)
class ThrusterSetConfig:
    """The six azimuths: geometry, propellers, losses."""

    geometry: GeometryConfig = GeometryConfig()
    propeller: PropellerConfig = PropellerConfig()
    loss: LossConfig = LossConfig()

    def validate(self):
        p = self.propeller
        if not p.thrust_min_n < 0.0 < p.thrust_max_n:
            raise ConfigError(f"propeller.thrust_min_n ({p.thrust_min_n}) must be negative and "
                              f"thrust_max_n ({p.thrust_max_n}) positive")
        pts = list(zip(self.geometry.lx_m, self.geometry.ly_m))
        for i in range(N_THRUSTERS):
            for j in range(i):
                if math.dist(pts[i], pts[j]) < p.diameter_m:
                    raise ConfigError(f"thrusters {j + 1} and {i + 1} are closer than a "
                                      f"propeller diameter ({p.diameter_m} m)")


@dataclass(frozen=True)
class AllocatorConfig:
    """Thrust allocation (``allocation.Allocator``) and the allocator node."""

    method: str = param("pinv", "allocation method: pinv (fixed angles, weighted "
                        "pseudo-inverse, what the lab ran), qp (fixed angles, thrust bounds), "
                        "qp_azimuth (rotatable azimuths, rate limits)", choices=METHODS)
    saturation: str = param("redistribute", "pinv beyond the limits: redistribute (saturated "
                            "thrusters fixed at their bound, the rest re-solved), scale (the "
                            "whole vector scaled back, direction kept), clip (each thruster "
                            "clipped)", choices=SATURATIONS)
    weights: tuple = param((1.0,) * 6, "thrust weights W of f^T W f, per thruster", lo=1e-6,
                           hi=1e6)
    residual_weights: tuple = param((1e6, 1e6, 1e6), "QP weights Q of the force error "
                                    "(tau - B f)^T Q (tau - B f), [X, Y, N]", lo=1.0, hi=1e9)
    failed: tuple = param((), "failed thrusters (numbers 1..6): never commanded, the "
                          "allocation reconfigured", length=None)
    forbidden_zones: bool = param(True, "qp_azimuth: keep azimuths out of the ABS sectors")
    dt_s: float = param(0.01, "allocation period (s): the azimuth rate limit per step",
                        lo=1e-4, hi=10.0)
    compensate_losses: bool = param(True, "allocate effective thrust and command "
                                    "effective / loss factor (the loss model of the thrusters)")
    thrusters: ThrusterSetConfig = ThrusterSetConfig()

    def validate(self):
        _ints_1_to_6("failed", self.failed)


@dataclass(frozen=True)
class FailureConfig:
    """Thruster failures, scripted or on a seeded random schedule (like the plant's mocap
    faults): lost (zero thrust), stuck azimuth, reduced thrust (a factor), ignores commands
    (holds the last command it took)."""

    scripted: tuple = param((), "scripted failures: flat list of (type code, thruster 1..6, "
                            "start s, duration s, size); codes 1 lost, 2 stuck azimuth, "
                            "3 reduced (size: thrust factor), 4 ignores commands; duration 0 "
                            "= for good", length=None)
    rate_per_s: float = param(0.0, "random failures per second per thruster (each kind "
                              "equally likely)", lo=0.0, hi=10.0)
    min_s: float = param(1.0, "shortest random failure (s)", lo=0.0, hi=1e5)
    max_s: float = param(10.0, "longest random failure (s)", lo=0.0, hi=1e5)
    reduced_factor: float = param(0.5, "thrust factor of a random reduced-thrust failure",
                                  lo=0.0, hi=1.0)

    def validate(self):
        if self.min_s > self.max_s:
            raise ConfigError(f"min_s ({self.min_s}) must not exceed max_s ({self.max_s})")
        s = self.scripted
        if len(s) % 5:
            raise ConfigError("scripted: expected groups of 5 values (type, thruster, start_s, "
                              f"duration_s, size), got {len(s)} values")
        for k in range(0, len(s), 5):
            code, thr, start, dur, size = s[k:k + 5]
            if code != int(code) or int(code) not in FAILURE_CODES:
                raise ConfigError(f"scripted[{k}]: unknown failure type {code}; expected 1 "
                                  "(lost), 2 (stuck azimuth), 3 (reduced), 4 (ignores commands)")
            _ints_1_to_6(f"scripted[{k + 1}]", (thr,))
            if start < 0.0 or dur < 0.0:
                raise ConfigError(f"scripted[{k + 2}:{k + 4}]: start and duration must be >= 0")
            if int(code) == 3 and not 0.0 <= size <= 1.0:
                raise ConfigError(f"scripted[{k + 4}]: a reduced-thrust factor must be in "
                                  f"[0, 1], got {size}")


@dataclass(frozen=True)
class ThrusterModelConfig:
    """The thrusters as a plant: propeller speed and azimuth dynamics, losses, failures."""

    seed: int = param(1, "seed of the random failure schedule", lo=0, hi=2**31 - 1)
    azimuth: str = param("fixed", "azimuths: fixed (held at geometry.delta_rad, as the basin "
                         "ran) or rotatable (follow the commanded angle at the rate limit)",
                         choices=("fixed", "rotatable"))
    thrusters: ThrusterSetConfig = ThrusterSetConfig()
    failures: FailureConfig = FailureConfig()
