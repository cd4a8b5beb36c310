"""The 4-corner test (Section 2.4, paper III.A and IV.C) and general setpoint sequences.

No rclpy. ``Guidance.step(t_s, eta_ned)`` returns the target (eta_t and its first two
derivatives) and advances the leg when the pose is inside the switching tolerance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from csad_model import ssa
from csad_model.config import ConfigError, param

#: The 4-corner square of Section 2.4, unit size: (x, y, psi in degrees).
FOUR_CORNER_UNIT = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (1.0, 1.0, 45.0),
                    (0.0, 1.0, 45.0), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class GuidanceConfig:
    """Target generation parameters."""

    pattern: str = param("four_corner", "four_corner or waypoints", choices=("four_corner",
                                                                           "waypoints"))
    size_m: float = param(2.0, "side of the square (m)", lo=0.0, lo_open=True, hi=20.0)
    origin: tuple = param((0.0, 0.0, 0.0), "origin of the square: x, y (m), heading (deg); "
                          "the lab-2 runs used a shifted North axis")
    waypoints: tuple = param((), "flat list x, y, psi_deg, ... for pattern 'waypoints' "
                             "(the first is the start)", length=None)
    tol_xy_m: float = param(0.003, "switching tolerance in x and y (m)", lo=0.0, lo_open=True)
    tol_psi_deg: float = param(0.2, "switching tolerance in heading (deg)", lo=0.0, lo_open=True)
    hold_s: float = param(0.0, "time the pose must stay inside the tolerance at a corner (s)",
                          lo=0.0, hi=600.0)
    reference: str = param("step", "step (thesis) or model (3rd-order reference model)",
                           choices=("step", "model"))
    omega: tuple = param((0.15, 0.15, 0.15), "reference model natural frequency (rad/s)",
                         lo=0.0, lo_open=True)
    zeta: tuple = param((1.0, 1.0, 1.0), "reference model damping", lo=0.0, lo_open=True)
    autostart: bool = param(True, "start the test at the first pose received")

    def validate(self):
        if self.pattern == "waypoints" and (len(self.waypoints) < 6 or len(self.waypoints) % 3):
            raise ConfigError("waypoints: expected a flat list x, y, psi_deg, ... with at least "
                              f"two points, got {len(self.waypoints)} values")

    def points(self):
        """The waypoints in NED (m, m, rad), start first."""
        if self.pattern == "waypoints":
            w = self.waypoints
            pts = [(w[i], w[i + 1], w[i + 2]) for i in range(0, len(w), 3)]
        else:
            pts = [(self.origin[0] + self.size_m * px, self.origin[1] + self.size_m * py,
                    self.origin[2] + pd) for px, py, pd in FOUR_CORNER_UNIT]
        return tuple((x, y, math.radians(d)) for x, y, d in pts)


class GuidanceOutput(NamedTuple):
    eta: tuple
    deta: tuple
    ddeta: tuple
    leg: int                 # 0-based leg index (leg k goes to waypoint k + 1); -1 before start
    done: bool
    switched: bool           # the leg changed at this step


class ReferenceModel:
    """Third-order reference model per DOF (Fossen 2011, eq. 12.12): a first-order low-pass in
    cascade with a mass-spring-damper, giving eta_d, its velocity and acceleration."""

    def __init__(self, omega, zeta, eta0):
        self.w, self.z = omega, zeta
        self.x = [list(eta0), [0.0] * 3, [0.0] * 3]

    def step(self, dt_s, eta_r):
        p, v, a = self.x
        out = ([], [], [])
        for i in range(3):
            w, z = self.w[i], self.z[i]
            err = ssa(eta_r[i] - p[i]) if i == 2 else eta_r[i] - p[i]
            jerk = w ** 3 * err - (2 * z + 1) * w * w * v[i] - (2 * z + 1) * w * a[i]
            a[i] += dt_s * jerk
            v[i] += dt_s * a[i]
            p[i] += dt_s * v[i]
            if i == 2:
                p[i] = ssa(p[i])
        return tuple(p), tuple(v), tuple(a)


class Guidance:
    """Step through the waypoints; switch when |x~|, |y~| < tol_xy and |psi~| < tol_psi."""

    def __init__(self, config: GuidanceConfig):
        self.config = config
        self.points = config.points()
        self._tol_psi_rad = math.radians(config.tol_psi_deg)     # once, not every step
        self.reset()

    def reset(self):
        self.leg = -1 if not self.config.autostart else 0
        self.started = self.config.autostart
        self.done = False
        self._inside_since: float | None = None
        self._ref: ReferenceModel | None = None
        self.leg_start_s: list[float] = []
        self._t_prev: float | None = None

    def start(self, t_s: float | None = None):
        if not self.started:
            self.started = True
            self.leg = 0

    def stop(self):
        self.started = False

    @property
    def n_legs(self) -> int:
        return len(self.points) - 1

    def goal(self):
        if self.leg < 0:
            return self.points[0]
        return self.points[min(self.leg + 1, self.n_legs)]

    def step(self, t_s: float, eta_ned) -> GuidanceOutput:
        cfg = self.config
        switched = False
        if self.started and not self.done:
            if not self.leg_start_s:
                self.leg_start_s.append(t_s)
            goal = self.goal()
            inside = (abs(eta_ned[0] - goal[0]) < cfg.tol_xy_m
                      and abs(eta_ned[1] - goal[1]) < cfg.tol_xy_m
                      and abs(ssa(eta_ned[2] - goal[2])) < self._tol_psi_rad)
            if inside:
                if self._inside_since is None:
                    self._inside_since = t_s
                if t_s - self._inside_since >= cfg.hold_s - 1e-9:
                    self._inside_since = None
                    if self.leg + 1 >= self.n_legs:
                        self.done = True
                    else:
                        self.leg += 1
                        self.leg_start_s.append(t_s)
                        switched = True
            else:
                self._inside_since = None
        goal = self.goal() if (self.started or self.done) else tuple(float(x) for x in eta_ned)
        if cfg.reference == "model":
            if self._ref is None:
                self._ref = ReferenceModel(cfg.omega, cfg.zeta, tuple(eta_ned))
                self._t_prev = t_s
            dt = max(0.0, t_s - (self._t_prev if self._t_prev is not None else t_s))
            self._t_prev = t_s
            eta, deta, ddeta = self._ref.step(dt, goal)
        else:
            eta, deta, ddeta = goal, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return GuidanceOutput(tuple(eta), tuple(deta), tuple(ddeta), self.leg, self.done, switched)
