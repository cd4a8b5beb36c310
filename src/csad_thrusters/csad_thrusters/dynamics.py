"""The six thrusters as a plant (pure: time passed in, no clock, no rclpy).

Per thruster i, every step of dt_s:

- propeller speed n_i (rev/s) follows the speed of the commanded thrust,
  n_cmd = sign(T) sqrt(|T| / (K_T rho D^4)) with T clipped to [thrust_min, thrust_max], at
  most ``n_dot_max`` rev/s^2 (cRIO ``nd_slew``);
- the azimuth follows the commanded angle the short way round at most ``alpha_dot_max``
  rad/s (``rotatable``), or stays at the fixed angle (``fixed``, as the basin ran);
- open-water thrust T_i = K_T rho D^4 n_i |n_i| (eq. 12.220 of Fossen 2011; the cRIO's K_T,
  forward = reverse), effective thrust = loss factor * T_i (``LossConfig``: forward / reverse
  factor; times ``interaction_factor`` while the jet points into another thruster's ABS
  sector);
- shaft power P_i = 2 pi n_i Q_i, Q_i = K_Q rho D^5 n_i |n_i|;
- failures (``FailureConfig``): ``lost`` (zero thrust, the propeller stops), ``stuck`` (the
  azimuth stays where it is), ``reduced`` (thrust times a factor), ``ignore`` (the thruster
  keeps the command it acted on in the step before the failure); scripted, or seeded at random like the
  plant's mocap faults (one generator from the seed; switching failures on changes nothing
  else);

and the generalized force is tau = B(alpha) f_eff (``allocation.b_matrix``, eq. (1)).

Speed (the twin steps this every 10 ms): the step is scalar Python in the order of the
equations above, with what does not change from step to step kept (cos, sin and the moment arm
lx sin a - ly cos a of each thruster's last angle; whether its jet is in a sector at that
angle), and without the failure bookkeeping while no failure is scripted, drawn or active.
The outputs are bit-identical to the plain form (tests/thrusters/test_thrusters_fast.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from csad_model import ssa

from .allocation import forbidden_sectors, in_sector
from .config import FAILURE_CODES, N_THRUSTERS, ThrusterModelConfig

KINDS = ("lost", "stuck", "reduced", "ignore")
_PI = math.pi
_TWO_PI = 2.0 * math.pi            # ssa(x) = (x + pi) % 2 pi - pi, as csad_model.ssa
_ONES = (1.0,) * N_THRUSTERS
_NONE: frozenset = frozenset()


@dataclass
class Failure:
    kind: str
    thruster: int          # 0-based
    start_s: float
    duration_s: float      # 0: for good
    size: float = 0.0
    scripted: bool = True

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s and (self.duration_s <= 0.0 or
                                        t_s < self.start_s + self.duration_s)

    def as_dict(self):
        return {"type": self.kind, "thruster": self.thruster + 1, "start_s": self.start_s,
                "duration_s": self.duration_s, "size": self.size, "scripted": self.scripted}


@dataclass(slots=True)
class ThrusterOutput:
    """The thrusters after one step: ``tau_body`` [X, Y, N]; per thruster the effective
    thrust (N), propeller speed (rev/s), azimuth (rad), shaft power (W); failures active now
    and those that started or ended in this step."""

    tau_body: tuple
    thrust_n: tuple
    n_rps: tuple
    alpha_rad: tuple
    power_w: tuple
    active: tuple = ()
    started: list = field(default_factory=list)
    ended: list = field(default_factory=list)


def command_from_wrench(force_x: float, force_y: float, delta_rad: float,
                        rotatable: bool) -> tuple[float, float]:
    """(thrust N, azimuth rad) from one thruster's Wrench force (thruster mount frame, axes of
    base_link_frd): rotatable, the angle atan2(y, x) and the magnitude (the lab's azimuth
    driver); fixed, the signed component along the fixed angle delta."""
    if rotatable:
        mag = math.hypot(force_x, force_y)
        return mag, (math.atan2(force_y, force_x) if mag > 0.0 else delta_rad)
    return force_x * math.cos(delta_rad) + force_y * math.sin(delta_rad), delta_rad


def failed_for_allocation(active) -> tuple:
    """Thruster numbers (1..6) an allocator should leave out: lost, or ignoring its commands
    (its thrust is not the allocator's to choose). A stuck azimuth (fixed angles: nothing to
    turn) and a reduced thrust keep their thruster in the allocation."""
    return tuple(sorted({f.thruster + 1 for f in active if f.kind in ("lost", "ignore")}))


def status_values(out: "ThrusterOutput") -> dict:
    """The values of the ``csad/thrusters`` status on /diagnostics (the allocator node reads
    ``failed``): failed thrusters and every active failure, per thruster thrust, speed, angle."""
    vals = {"failed": list(failed_for_allocation(out.active)),
            "failures": [f"{f.kind}:{f.thruster + 1}" for f in out.active]}
    for i in range(N_THRUSTERS):
        vals[f"thrust_n.{i + 1}"] = out.thrust_n[i]
        vals[f"n_rps.{i + 1}"] = out.n_rps[i]
        vals[f"alpha_rad.{i + 1}"] = out.alpha_rad[i]
    return vals


class ThrusterModel:
    """The six azimuths with their dynamics, losses and failures (module docstring)."""

    def __init__(self, config: ThrusterModelConfig, seed_seq: np.random.SeedSequence | None = None):
        """``seed_seq``: the random failures' stream from a caller's seed (a plant spawns one
        from its own seed); without it, ``config.seed``."""
        self.config = config
        self._seed = seed_seq if seed_seq is not None else config.seed
        th = config.thrusters
        self.geo, self.prop, self.loss = th.geometry, th.propeller, th.loss
        p = self.prop
        self._c_t = [p.k_t[i] * p.rho_kg_m3 * p.diameter_m ** 4 for i in range(N_THRUSTERS)]
        self._c_p = [2.0 * math.pi * p.k_q[i] * p.rho_kg_m3 * p.diameter_m ** 5
                     for i in range(N_THRUSTERS)]
        self.sectors = forbidden_sectors(th)
        self.rotatable = config.azimuth == "rotatable"
        self._lx, self._ly = tuple(th.geometry.lx_m), tuple(th.geometry.ly_m)
        self._random_on = config.failures.rate_per_s > 0.0
        self.scripted = []
        s = config.failures.scripted
        for k in range(0, len(s), 5):
            self.scripted.append(Failure(FAILURE_CODES[int(s[k])], int(s[k + 1]) - 1,
                                         float(s[k + 2]), float(s[k + 3]), float(s[k + 4])))
        self.reset()

    def reset(self):
        self.t_s = 0.0
        self.n = [0.0] * N_THRUSTERS
        self.alpha = list(self.geo.delta_rad)
        self.cmd_thrust = [0.0] * N_THRUSTERS
        self.cmd_alpha = list(self.geo.delta_rad)
        self._held: dict[int, tuple] = {}
        #: the command each thruster acted on in the last step (what an ignoring one keeps);
        #: None while no failure is about: then it is the pair of command lists in _taken_src
        #: (command() replaces those lists, never changes them)
        self._taken: list | None = [(0.0, a) for a in self.geo.delta_rad]
        self._taken_src = None
        #: per thruster its last angle and what follows from it: cos, sin, the moment arm
        #: lx sin a - ly cos a, whether the jet is in a sector at forward / reverse thrust
        #: (None: not asked yet)
        self._at_angle = [[None] * 6 for _ in range(N_THRUSTERS)]
        self.failures: list[Failure] = [Failure(f.kind, f.thruster, f.start_s, f.duration_s,
                                                f.size) for f in self.scripted]
        self._active_prev: set = set()
        self.rng = np.random.default_rng(self._seed)
        self.commands = 0

    # ---------------------------------------------------------------- input
    def command(self, thrust_n, alpha_rad=None):
        """New commands (held until the next): open-water thrust per thruster (N, signed) and,
        for rotatable azimuths, the angles (rad). Non-finite values are refused."""
        t = list(map(float, thrust_n))
        if len(t) != N_THRUSTERS or not all(map(math.isfinite, t)):
            raise ValueError(f"thrust command {t} refused: expected {N_THRUSTERS} finite values")
        if alpha_rad is not None:
            a = list(map(float, alpha_rad))
            if len(a) != N_THRUSTERS or not all(map(math.isfinite, a)):
                raise ValueError(f"azimuth command {a} refused: expected {N_THRUSTERS} finite "
                                 "angles")
            self.cmd_alpha = a
        self.cmd_thrust = t
        self.commands += 1

    # ---------------------------------------------------------------- failures
    def _random_failures(self, dt_s: float):
        fc = self.config.failures
        p = fc.rate_per_s * dt_s
        if p <= 0.0:
            return
        u = self.rng.random(N_THRUSTERS)
        for i in np.flatnonzero(u < p):
            kind = KINDS[int(self.rng.integers(len(KINDS)))]
            dur = fc.min_s + (fc.max_s - fc.min_s) * float(self.rng.random())
            self.failures.append(Failure(kind, int(i), self.t_s, dur, fc.reduced_factor,
                                         scripted=False))

    def active_failures(self, t_s: float | None = None) -> list[Failure]:
        t = self.t_s if t_s is None else t_s
        return [f for f in self.failures if f.active(t)]

    # ---------------------------------------------------------------- the step
    def step(self, dt_s: float) -> ThrusterOutput:
        """Advance dt_s: failures at the present time, then speeds, azimuths, thrust, tau."""
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        held = self._held
        if self.failures or self._random_on or self._active_prev:
            self._random_failures(dt_s)
            active = self.active_failures()
            now = {(f.kind, f.thruster, f.start_s) for f in active}
            started = [f for f in active
                       if (f.kind, f.thruster, f.start_s) not in self._active_prev]
            ended = [f for f in self.failures if (f.kind, f.thruster, f.start_s) in
                     self._active_prev and (f.kind, f.thruster, f.start_s) not in now]
            self._active_prev = now
            lost, stuck, ignore = set(), set(), set()
            factor = [1.0] * N_THRUSTERS
            for f in active:
                if f.kind == "lost":
                    lost.add(f.thruster)
                elif f.kind == "stuck":
                    stuck.add(f.thruster)
                elif f.kind == "reduced":
                    factor[f.thruster] *= f.size
                else:
                    ignore.add(f.thruster)
            for i in list(held):
                if i not in ignore:
                    del held[i]
            taken = self._taken
            if taken is None:                   # the commands of the last step, now a list
                taken = self._taken = list(zip(*self._taken_src))
            for i in ignore:
                held.setdefault(i, taken[i])
            active = tuple(active)
        else:
            # no failure scripted, drawn or active: nothing held, nothing lost, factor 1
            held.clear()
            taken = self._taken = None
            self._taken_src = (self.cmd_thrust, self.cmd_alpha)
            active, started, ended = (), [], []
            lost = stuck = _NONE
            factor = _ONES
        p, loss = self.prop, self.loss
        t_min, t_max, c_t, c_p = p.thrust_min_n, p.thrust_max_n, self._c_t, self._c_p
        k_fwd, k_rev = loss.forward_factor, loss.reverse_factor
        interaction, k_int = loss.interaction, loss.interaction_factor
        rotatable = self.rotatable
        cmd_thrust, cmd_alpha, ns, alphas = self.cmd_thrust, self.cmd_alpha, self.n, self.alpha
        at_angle = self._at_angle
        copysign, sqrt = math.copysign, math.sqrt
        dn = p.n_dot_max_rps2 * dt_s
        da = p.alpha_dot_max_rad_s * dt_s
        ndn, nda = -dn, -da
        X = Y = N = 0.0
        thrust, power = [0.0] * N_THRUSTERS, [0.0] * N_THRUSTERS
        # min(max(x, lo), hi) is written "lo if lo > x else x", then "hi if hi < x else x":
        # the builtins' own comparisons, so the same float
        for i in range(N_THRUSTERS):
            if held and i in held:
                cmd_t, cmd_a = held[i]
            else:
                cmd_t, cmd_a = cmd_thrust[i], cmd_alpha[i]
            if taken is not None:
                taken[i] = (cmd_t, cmd_a)
            if i in lost:
                n_tgt = 0.0
            else:
                cmd_t = t_min if t_min > cmd_t else cmd_t
                cmd_t = t_max if t_max < cmd_t else cmd_t
                n_tgt = copysign(sqrt(abs(cmd_t) / c_t[i]), cmd_t)
            n = ns[i]
            d = n_tgt - n
            d = ndn if ndn > d else d
            n += dn if dn < d else d
            ns[i] = n
            if rotatable and i not in stuck:
                a = alphas[i]
                # ssa(a + min(max(ssa(cmd_a - a), -da), da))
                d = (cmd_a - a + _PI) % _TWO_PI - _PI
                d = nda if nda > d else d
                d = da if da < d else d
                alphas[i] = (a + d + _PI) % _TWO_PI - _PI
            a = alphas[i]
            g = at_angle[i]                   # [angle, cos, sin, arm, jet fwd in, jet rev in]
            if a != g[0]:
                c, s = math.cos(a), math.sin(a)
                g = at_angle[i] = [a, c, s, self._lx[i] * s - self._ly[i] * c, None, None]
            t_ow = c_t[i] * n * abs(n)
            k = k_fwd if t_ow >= 0.0 else k_rev
            if interaction and t_ow != 0.0:
                # the jet leaves opposite to the thrust: thrust at a points the jet at a + pi
                j = 4 if t_ow > 0.0 else 5
                if g[j] is None:
                    g[j] = in_sector(a if j == 4 else a + math.pi, self.sectors[i])
                if g[j]:
                    k *= k_int
            t_eff = 0.0 if i in lost else k * factor[i] * t_ow
            thrust[i] = t_eff
            power[i] = c_p[i] * abs(n) ** 3
            X += g[1] * t_eff
            Y += g[2] * t_eff
            N += g[3] * t_eff
        self.t_s += dt_s
        return ThrusterOutput((X, Y, N), tuple(thrust), tuple(ns), tuple(alphas),
                              tuple(power), active, started, ended)


__all__ = ["Failure", "KINDS", "ThrusterModel", "ThrusterOutput", "command_from_wrench",
           "failed_for_allocation", "status_values"]
