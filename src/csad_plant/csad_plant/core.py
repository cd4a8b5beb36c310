"""The noisy CSAD plant: the vessel of eq. (3.1), thrusters, environment, Qualisys emulation.

No rclpy, no clock: the caller drives one sample (1/rate_hz) at a time, in this order:
``Plant.measure()`` gives the measurement the vessel computer would receive at ``Plant.t``
(``None`` in a drop-out) with the faults that started at this sample; ``Plant.command(tau_body,
t_s)`` (or ``command_thrusters(thrust_n, alpha_rad, t_s)`` with six thrusters) sets the thrust
held from then on; ``Plant.advance()`` integrates to the next sample. Every random stream
(noise, faults, disturbance, thruster failures) has its own generator spawned from one seed, so
switching a fault on does not change the noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from collections import deque

import numpy as np

import csad_model
from csad_model import rk4_step, ssa
from csad_model.frames import ned_to_body
from csad_model.timebase import ns_to_s
from csad_model.integrate import METHODS

from csad_thrusters.dynamics import ThrusterModel
from .config import FAULT_CODES, PlantConfig

#: Faults that change a number of captures (not a stretch of time).
FRAME_FAULTS = ("jump", "heading", "quat_zero", "quat_nonunit")
#: The random faults, in the order their countdowns are drawn and advanced.
RANDOM_KINDS = ("freeze", "jump", "dropout", "heading", "quat_zero", "quat_nonunit")


class Draws:
    """Draws of one numpy Generator method (``rng.standard_normal``, ``rng.random``), a block at
    a time (cheap per draw); the stream equals calling the method once per draw."""

    __slots__ = ("_draw", "_buf", "_i")

    def __init__(self, draw, block: int = 8192):
        self._draw = draw
        self._buf = draw(block).tolist()
        self._i = 0

    def __call__(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._draw(len(self._buf)).tolist()
            self._i = 0
        x = self._buf[self._i]
        self._i += 1
        return x


def normals(rng: np.random.Generator, block: int = 8192) -> Draws:
    """Standard normal draws from ``rng``."""
    return Draws(rng.standard_normal, block)


def uniforms(rng: np.random.Generator, block: int = 8192) -> Draws:
    """Uniform draws on [0, 1) from ``rng``."""
    return Draws(rng.random, block)


class BandPass:
    """Second-order digital band-pass (unit gain at the centre frequency), direct form I."""

    __slots__ = ("b0", "b2", "a1", "a2", "x1", "x2", "y1", "y2")

    def __init__(self, f0_hz: float, q: float, fs_hz: float):
        f0 = min(f0_hz, 0.45 * fs_hz)
        w0 = 2.0 * math.pi * f0 / fs_hz
        alpha = math.sin(w0) / (2.0 * q)
        a0 = 1.0 + alpha
        self.b0, self.b2 = alpha / a0, -alpha / a0
        self.a1, self.a2 = -2.0 * math.cos(w0) / a0, (1.0 - alpha) / a0
        self.x1 = self.x2 = self.y1 = self.y2 = 0.0

    def __call__(self, x: float) -> float:
        y = self.b0 * x + self.b2 * self.x2 - self.a1 * self.y1 - self.a2 * self.y2
        self.x2, self.x1 = self.x1, x
        self.y2, self.y1 = self.y1, y
        return y


class ShapedNoise:
    """Section 3.1, Fig. 3.3: band-passed white noise plus weaker white noise, per DOF.

    Simulink's band-limited white noise of power P sampled at T has variance P / T. The six
    normal draws of a sample come as one row of a pre-drawn block (the hot path of the plant);
    the band-pass of each DOF is the direct form I of :class:`BandPass`, written out.
    """

    def __init__(self, filtered_power, added_power, band_hz, q, fs_hz, rng: np.random.Generator,
                 block: int = 4096):
        t = 1.0 / fs_hz
        self.sf = [math.sqrt(p / t) for p in filtered_power]
        self.sa = [math.sqrt(p / t) for p in added_power]
        self.bp = [BandPass(band_hz, q, fs_hz) for _ in range(3)]
        self.rng = rng
        self.block = block
        self._rows = []
        self._i = 0

    def __call__(self):
        if self._i >= len(self._rows):
            self._rows = self.rng.standard_normal((self.block, 6)).tolist()
            self._i = 0
        n0, n1, n2, n3, n4, n5 = self._rows[self._i]
        self._i += 1
        sf, sa, bp = self.sf, self.sa, self.bp
        return (bp[0](sf[0] * n0) + sa[0] * n1, bp[1](sf[1] * n2) + sa[1] * n3,
                bp[2](sf[2] * n4) + sa[2] * n5)


@dataclass
class Fault:
    kind: str
    start_s: float
    duration_s: float
    size_m: float = 0.0
    scripted: bool = False
    direction: tuple = (1.0, 0.0)

    def as_dict(self):
        return {"type": self.kind, "start_s": self.start_s, "duration_s": self.duration_s,
                "size_m": self.size_m, "scripted": self.scripted}


@dataclass(slots=True)
class Measurement:
    t_s: float
    eta_ned: tuple                    # psi: what quat_to_yaw reads from ``quat``
    nu_body: tuple | None = None      # the thesis' noisy velocity measurement, when enabled
    quat: tuple | None = None         # (x, y, z, w) in a quaternion fault; None: from eta_ned


def quat_to_yaw(x, y, z, w) -> float:
    """The heading a plain decoder reads from a quaternion (atan2 of the yaw terms; 0 for the
    zero quaternion, off for a non-unit one)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Mocap:
    """Qualisys emulation: capture at capture_rate_hz with sample-and-hold at the output rate,
    noise, reflection-shadow jumps, frozen stretches, drop-outs, transport delay; heading
    glitches and zero / non-unit quaternions (their own random stream: switching them on does
    not move the other faults)."""

    def __init__(self, cfg, fs_hz: float, seed_seq: np.random.SeedSequence):
        self.cfg = cfg
        self.fs = fs_hz
        s_noise, s_vel, s_fault, s_pose = seed_seq.spawn(4)
        nc = cfg.noise
        self.noise = ShapedNoise(nc.pos_filtered, nc.pos_added, nc.band_hz, nc.band_q, fs_hz,
                                 np.random.default_rng(s_noise))
        self.vel_noise = ShapedNoise(nc.vel_filtered, nc.vel_added, nc.band_hz, nc.band_q,
                                     fs_hz, np.random.default_rng(s_vel))
        self.u = uniforms(np.random.default_rng(s_fault))
        self.u_pose = uniforms(np.random.default_rng(s_pose))
        self.capture_period = 1.0 / cfg.capture_rate_hz
        self.next_capture = 0.0
        self.held: tuple | None = None
        self.delay_n = int(round(cfg.delay_s * fs_hz))
        self.fifo: deque = deque()
        f = cfg.faults
        self.scripted = [Fault(FAULT_CODES[int(f.scripted[i])], f.scripted[i + 1],
                               f.scripted[i + 2], f.scripted[i + 3], True)
                         for i in range(0, len(f.scripted), 4)]
        self.active: dict[str, Fault] = {}
        self.jump_frames_left = 0
        self.jump_offset = (0.0, 0.0)
        self.heading_frames_left = 0
        self.heading_offset = 0.0
        self.quat_frames_left = 0
        self.quat_fault: tuple | None = None      # ("zero", 0.0) or ("nonunit", norm)
        self.held_quat: tuple | None = None
        self.counts = {k: 0 for k in FAULT_CODES.values()}
        self._left = {"freeze": self._gap(f.freeze_rate), "jump": self._gap(f.jump_rate),
                      "dropout": self._gap(f.dropout_rate),
                      "heading": self._gap(f.heading_rate, self.u_pose),
                      "quat_zero": self._gap(f.quat_zero_rate, self.u_pose),
                      "quat_nonunit": self._gap(f.quat_nonunit_rate, self.u_pose)}
        self._any_random = any(v is not None for v in self._left.values())
        # the kinds with a countdown, in the order of _random_starts (a rate is fixed: a kind
        # without a countdown never gets one), so that the loop skips the others
        self._random_kinds = tuple(k for k in RANDOM_KINDS if self._left[k] is not None)
        self.samples = 0
        self.dropped = 0

    def _gap(self, rate, u=None):
        """Samples until the next start of a fault of ``rate`` starts per second.

        A start at each sample with probability p = rate / fs, independently (a Bernoulli
        stream while the fault is not active), has geometric gaps: one draw per fault instead of
        one per sample. ``None`` when the rate is zero.
        """
        if rate <= 0.0:
            return None
        p = rate / self.fs
        if p >= 1.0:
            return 1
        return 1 + int(math.log1p(-(u or self.u)()) / math.log1p(-p))

    def _start(self, kind, t_s, dmin, dmax, size=0.0, pareto=False, u=None):
        u = u or self.u
        if pareto:
            # truncated Pareto of shape 1 on [dmin, dmax], by inverting its distribution
            # function: 1/d = 1/dmin - u (1/dmin - 1/dmax)
            dur = 1.0 / (1.0 / dmin - u() * (1.0 / dmin - 1.0 / dmax))
        else:
            dur = dmin + (dmax - dmin) * u()
        ang = 2.0 * math.pi * u()
        return Fault(kind, t_s, dur, size, False, (math.cos(ang), math.sin(ang)))

    def _random_starts(self, t_s, ended):
        """The random faults that start at this sample (countdowns of the inactive kinds).

        A kind that ended at this sample does not start again in it: two stretches are
        separated by at least one sample (else a freeze would outlast its configured maximum).
        """
        f = self.cfg.faults
        new = []
        left = self._left
        active = self.active
        for kind in self._random_kinds:
            if kind in active or kind in ended:
                continue
            n = left[kind]
            n -= 1
            if n > 0:
                left[kind] = n
                continue
            if kind == "freeze":
                new.append(self._start(kind, t_s, f.freeze_min_s, f.freeze_max_s,
                                       pareto=f.freeze_distribution == "pareto"))
                left[kind] = self._gap(f.freeze_rate)
            elif kind == "jump":
                new.append(self._start(kind, t_s, 0.0, 0.0, f.jump_size_m))
                left[kind] = self._gap(f.jump_rate)
            elif kind == "dropout":
                new.append(self._start(kind, t_s, f.dropout_min_s, f.dropout_max_s))
                left[kind] = self._gap(f.dropout_rate)
            else:
                u = self.u_pose
                if kind == "heading":
                    flt = self._start(kind, t_s, 0.0, 0.0, f.heading_size_rad, u=u)
                    # a random sign (the direction's first component)
                    flt.size_m = math.copysign(f.heading_size_rad, flt.direction[0])
                    rate = f.heading_rate
                elif kind == "quat_zero":
                    flt = self._start(kind, t_s, 0.0, 0.0, 0.0, u=u)
                    rate = f.quat_zero_rate
                else:
                    flt = self._start(kind, t_s, 0.0, 0.0, f.quat_nonunit_scale, u=u)
                    rate = f.quat_nonunit_rate
                new.append(flt)
                left[kind] = self._gap(rate, u)
        return new

    def sample(self, t_s: float, eta_true, nu_true):
        """The measurement at sample time t_s, or None; and the faults that start now."""
        cfg, f = self.cfg, self.cfg.faults
        started = []
        active = self.active
        ended = ()
        if active:
            # end faults whose time is over
            ended = [k for k, flt in active.items() if t_s >= flt.start_s + flt.duration_s - 1e-9]
            for kind in ended:
                del active[kind]
        new = self._random_starts(t_s, ended) if self._any_random else []
        for flt in self.scripted:
            if flt.start_s - 1e-9 <= t_s < flt.start_s + 1e-9 + 0.5 / self.fs:
                new.append(flt)
        for flt in new:
            if flt.kind in active:
                continue
            if flt.kind in FRAME_FAULTS:
                frames = max(1, int(round(flt.duration_s * cfg.capture_rate_hz)))
                if flt.kind == "jump":
                    self.jump_frames_left = f.jump_frames if not flt.scripted else frames
                    self.jump_offset = (flt.size_m * flt.direction[0],
                                        flt.size_m * flt.direction[1])
                elif flt.kind == "heading":
                    self.heading_frames_left = f.heading_frames if not flt.scripted else frames
                    self.heading_offset = flt.size_m
                else:
                    self.quat_frames_left = f.quat_frames if not flt.scripted else frames
                    self.quat_fault = ("zero", 0.0) if flt.kind == "quat_zero" else (
                        "nonunit", flt.size_m if flt.size_m > 0.0 or not flt.scripted
                        else f.quat_nonunit_scale)
                self.counts[flt.kind] += 1
                started.append(flt)
                continue
            active[flt.kind] = flt
            self.counts[flt.kind] += 1
            started.append(flt)
        noise = self.noise() if cfg.noise_enabled else (0.0, 0.0, 0.0)
        if t_s >= self.next_capture - 1e-9 or self.held is None:
            self.next_capture += self.capture_period
            if self.next_capture <= t_s:
                self.next_capture = t_s + self.capture_period
            if "freeze" not in self.active or self.held is None:
                x = eta_true[0] + noise[0]
                y = eta_true[1] + noise[1]
                if self.jump_frames_left > 0:
                    x += self.jump_offset[0]
                    y += self.jump_offset[1]
                    self.jump_frames_left -= 1
                psi = ssa(eta_true[2] + noise[2])
                if self.heading_frames_left > 0:
                    psi = ssa(psi + self.heading_offset)
                    self.heading_frames_left -= 1
                self.held_quat = None
                if self.quat_frames_left > 0:
                    self.quat_frames_left -= 1
                    kind, norm = self.quat_fault
                    if kind == "zero":
                        q = (0.0, 0.0, 0.0, 0.0)
                    else:
                        q = (0.0, 0.0, norm * math.sin(0.5 * psi), norm * math.cos(0.5 * psi))
                    self.held_quat = q
                    psi = quat_to_yaw(*q)
                self.held = (x, y, psi)
        nu_meas = None
        if cfg.velocity_measurement:
            vn = self.vel_noise() if cfg.noise_enabled else (0.0, 0.0, 0.0)
            nu_meas = (nu_true[0] + vn[0], nu_true[1] + vn[1], nu_true[2] + vn[2])
        out, quat = self.held, self.held_quat
        if self.delay_n:
            self.fifo.append((out, nu_meas, quat))
            if len(self.fifo) <= self.delay_n:
                out_pair = self.fifo[0]
            else:
                out_pair = self.fifo.popleft()
            out, nu_meas, quat = out_pair
        if "dropout" in self.active:
            self.dropped += 1
            return None, started
        self.samples += 1
        return Measurement(t_s, out, nu_meas, quat), started


class Plant:
    """The CSAD plant: dynamics with uncertainty, held and limited thrust, disturbance, mocap."""

    #: A state beyond these (m/s, m/s, rad/s) is no ship's: the integration has diverged.
    MAX_SPEED = (20.0, 20.0, 50.0)

    def __init__(self, config: PlantConfig, model=None):
        self.config = config
        d = config.dynamics
        self.model = model if model is not None else csad_model.load(d.vessel, plant=True)
        self.dt_ns = int(round(1e9 / d.rate_hz))
        self.dt = ns_to_s(self.dt_ns)
        self._step_fn = METHODS[d.method]
        ss = np.random.SeedSequence(config.seed)
        # a third child for the thrusters' failures: the first two streams stay as they were
        s_mocap, s_dist, s_thr = ss.spawn(3)
        self.six = config.thrusters.model == "six"
        self.azimuths = ThrusterModel(config.azimuths, s_thr) if self.six else None
        self.thruster_out = None
        self.mocap = Mocap(config.mocap, d.rate_hz, s_mocap)
        self._dist_n = normals(np.random.default_rng(s_dist))
        self._gm_on = any(x > 0.0 for x in config.disturbance.gm_sigma)
        self._unc = (config.dynamics.delta, config.dynamics.sigma, config.dynamics.rho)
        self.reset()

    def reset(self, initial_pose=None):
        d = self.config.dynamics
        pose = initial_pose if initial_pose is not None else d.initial_pose
        self.state = (float(pose[0]), float(pose[1]), math.radians(pose[2]), 0.0, 0.0, 0.0)
        self.k = 0
        self.t = 0.0
        self.tau_cmd = (0.0, 0.0, 0.0)
        self.tau_thrust = (0.0, 0.0, 0.0)
        self.t_last_cmd: float | None = None
        self.timed_out = False
        self.gm = [0.0, 0.0, 0.0]
        self.commands = 0
        self.clamped = 0              # commands beyond thrusters.max_force, clamped
        if getattr(self, "azimuths", None) is not None:
            self.azimuths.reset()
            self.thruster_out = None
        self.diverged: str | None = None

    # ------------------------------------------------------------------ thrusters
    def command(self, tau_body, t_s: float):
        """A new thrust command (held until the next one). Non-finite values are refused."""
        if self.six:
            raise ValueError("this plant has six thrusters (thrusters.model six): it takes "
                             "per-thruster commands (command_thrusters), not a generalized "
                             "force")
        tx, ty, tn = float(tau_body[0]), float(tau_body[1]), float(tau_body[2])
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tn)):
            raise ValueError(f"non-finite thrust command {(tx, ty, tn)} refused; last valid "
                             f"thrust held")
        bx, by, bn = self.config.thrusters.max_force
        if abs(tx) > bx or abs(ty) > by or abs(tn) > bn:
            # beyond any thruster of the vessel: clamped to the physical bound, counted
            self.clamped += 1
            tx = max(-bx, min(bx, tx))
            ty = max(-by, min(by, ty))
            tn = max(-bn, min(bn, tn))
        lx, ly, ln = self.config.thrusters.limit
        if lx > 0.0:
            tx = -lx if tx < -lx else (lx if tx > lx else tx)
        if ly > 0.0:
            ty = -ly if ty < -ly else (ly if ty > ly else ty)
        if ln > 0.0:
            tn = -ln if tn < -ln else (ln if tn > ln else tn)
        self.tau_cmd = (tx, ty, tn)
        self.t_last_cmd = t_s
        self.timed_out = False
        self.commands += 1

    def command_thrusters(self, thrust_n, alpha_rad, t_s: float):
        """Per-thruster commands (``thrusters.model: six``): open-water thrust (N, signed) and
        azimuth (rad) per thruster, held until the next. Non-finite values are refused."""
        if not self.six:
            raise ValueError("per-thruster commands need thrusters.model six; this plant takes "
                             "the generalized force")
        self.azimuths.command(thrust_n, alpha_rad)
        pc = self.config.azimuths.thrusters.propeller
        lo, hi = pc.thrust_min_n, pc.thrust_max_n
        for f in thrust_n:
            if not lo <= float(f) <= hi:
                # beyond what a thruster gives: the thruster saturates it (its dynamics), and a
                # command no allocator sends is counted (clamped_max_force, WARN), as a
                # generalized force beyond the vessel's bound is
                self.clamped += 1
                break
        self.t_last_cmd = t_s
        self.timed_out = False
        self.commands += 1

    def _thrust(self):
        th = self.config.thrusters
        if self.six:
            if self.t_last_cmd is None or self.t - self.t_last_cmd > th.timeout_s:
                if self.t_last_cmd is not None:
                    self.timed_out = True
                self.azimuths.command([0.0] * 6)
            out = self.thruster_out = self.azimuths.step(self.dt)
            self.tau_thrust = out.tau_body
            return self.tau_thrust
        target = self.tau_cmd
        if self.t_last_cmd is not None and self.t - self.t_last_cmd > th.timeout_s:
            target = (0.0, 0.0, 0.0)
            self.timed_out = True
        elif self.t_last_cmd is None:
            target = (0.0, 0.0, 0.0)
        if th.lag_s > 0.0:
            a = self.dt / (th.lag_s + self.dt)
            f = self.tau_thrust
            self.tau_thrust = (f[0] + a * (target[0] - f[0]), f[1] + a * (target[1] - f[1]),
                               f[2] + a * (target[2] - f[2]))
        else:
            self.tau_thrust = target
        return self.tau_thrust

    def _disturbance_ned(self):
        dc = self.config.disturbance
        if self._gm_on:
            a = math.exp(-self.dt / dc.gm_tau_s)
            b = math.sqrt(1.0 - a * a)
            for i in range(3):
                self.gm[i] = a * self.gm[i] + b * dc.gm_sigma[i] * self._dist_n()
            return tuple(dc.constant[i] + self.gm[i] for i in range(3))
        return dc.constant

    # ------------------------------------------------------------------ the step
    def measure(self):
        """The measurement at the present time (call once per sample, before ``advance``)."""
        return self.mocap.sample(self.t, self.state[:3], self.state[3:])

    def _check_state(self, st) -> str | None:
        if not all(math.isfinite(v) for v in st):
            return f"non-finite state {tuple(st)}"
        u, v, r = st[3], st[4], st[5]
        mu, mv, mr = self.MAX_SPEED
        if abs(u) > mu or abs(v) > mv or abs(r) > mr:
            return f"velocity ({u:.3g}, {v:.3g}, {r:.3g}) beyond any ship's ({mu}, {mv}, {mr})"
        return None

    def advance(self):
        """Integrate one sample with the thrust held over it. A step that would leave the state
        non-finite (or beyond MAX_SPEED) is not taken: ``diverged`` says why, the state stays
        the last good one and no further step is integrated."""
        if self.diverged is not None:
            return self.state
        d = self.config.dynamics
        tau = self._thrust()
        wn = self._disturbance_ned()
        st = self.state
        if wn[0] or wn[1] or wn[2]:
            w_body = (*ned_to_body(st[2], wn[0], wn[1]), wn[2])
        else:
            w_body = (0.0, 0.0, 0.0)
        if d.substeps == 1:
            st = self._step_fn(self.model, st, tau, self.dt, self._unc, w_body)
        else:
            h = self.dt / d.substeps
            for _ in range(d.substeps):
                st = self._step_fn(self.model, st, tau, h, self._unc, w_body)
        mu, mv, mr = self.MAX_SPEED
        # comparisons with NaN are false: one chain catches NaN, inf and a runaway
        if not (abs(st[3]) <= mu and abs(st[4]) <= mv and abs(st[5]) <= mr
                and abs(st[0]) < 1e9 and abs(st[1]) < 1e9 and abs(st[2]) < 1e9):
            why = self._check_state(st) or f"state {tuple(st)} out of range"
            self.diverged = f"at t = {self.t:.3f} s: {why}"
            return self.state
        self.state = (st[0], st[1], ssa(st[2]), st[3], st[4], st[5])
        self.k += 1
        self.t = ns_to_s(self.k * self.dt_ns)
        return self.state

    @property
    def eta(self):
        return self.state[:3]

    @property
    def nu(self):
        return self.state[3:]


def simulate_open_loop(plant: Plant, tau_body, duration_s: float):
    """Run the plant under a constant command; returns (measurements, final state)."""
    n = int(round(duration_s / plant.dt))
    meas = []
    plant.command(tau_body, 0.0)
    for _ in range(n):
        m, _ = plant.measure()
        meas.append(m)
        plant.command(tau_body, plant.t)
        plant.advance()
    return meas, plant.state


__all__ = ["BandPass", "Draws", "Fault", "Measurement", "Mocap", "Plant", "ShapedNoise",
           "quat_to_yaw", "simulate_open_loop", "rk4_step"]
