"""The fast allocator and thruster step equal their plain forms bit for bit.

``Allocator.allocate`` and ``ThrusterModel.step`` keep what does not change between steps,
skip the failure bookkeeping while no failure is about and work on scalars around numpy's
products (allocation.py, dynamics.py: "Speed"). The plain forms they replaced are kept here,
as they were, as the reference: every output of many allocations (every method and saturation
mode, failures, forces within and far beyond reach, redistribution active) and thruster steps
(fixed and rotatable azimuths, every failure kind scripted and random, the interaction loss
acting, commands beyond the limits) must be the same float, not merely close.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from csad_model import ssa
from csad_thrusters.allocation import Allocation, Allocator, b_matrix, in_sector
from csad_thrusters.config import (N_THRUSTERS, AllocatorConfig, FailureConfig, LossConfig,
                                   ThrusterModelConfig, ThrusterSetConfig)
from csad_thrusters.dynamics import ThrusterModel, ThrusterOutput

pytestmark = pytest.mark.core


# ---------------------------------------------------------------- the plain forms (reference)
class PlainAllocator(Allocator):
    """allocate and the pinv path as they were before the speed work."""

    def _plain_pinv(self, tau):
        lo, hi = self._lo_l, self._hi_l
        f = self._P_full @ tau
        fl = f.tolist()
        if all(lo[i] - 1e-12 <= fl[i] <= hi[i] + 1e-12 for i in range(N_THRUSTERS)):
            return f, 1
        mode = self.config.saturation
        if mode == "clip":
            return np.clip(f, self.lo, self.hi), 1
        if mode == "scale":
            s = 1.0
            for i in range(N_THRUSTERS):
                if fl[i] > hi[i]:
                    s = max(s, fl[i] / hi[i])
                elif fl[i] < lo[i]:
                    s = max(s, fl[i] / lo[i])
            return f / s, 1
        free = [i for i in range(N_THRUSTERS) if self._alive_l[i]]
        fixed = np.zeros(N_THRUSTERS)
        it = 1
        while True:
            over = [i for i in free if fl[i] > hi[i] + 1e-12 or fl[i] < lo[i] - 1e-12]
            if not over:
                break
            for i in over:
                fixed[i] = hi[i] if fl[i] > hi[i] else lo[i]
                free.remove(i)
            it += 1
            f = fixed.copy()
            if not free:
                break
            f[free] = self._pinv(tuple(free)) @ (tau - self._B @ fixed)
            fl = f.tolist()
        return np.clip(f, self.lo, self.hi), it

    def allocate(self, tau_body):
        tx, ty, tn = (float(v) for v in tau_body)
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tn)):
            raise ValueError("non-finite")
        tau = np.array((tx, ty, tn))
        method = self.config.method
        if method == "pinv":
            f, it = self._plain_pinv(tau)
        elif method == "qp":
            f, _, it = self._alloc_qp(tau)
        else:
            f, _, it = self._alloc_qp_azimuth(tau)
        if self.failed:
            f[~self.alive] = 0.0
        self.f = f
        B = self._B if method != "qp_azimuth" else b_matrix(self.lx, self.ly, self.alpha)
        ax, ay, an = (B @ f).tolist()
        fl = f.tolist()
        hi, lo, alive = self._hi_l, self._lo_l, self._alive_l
        kf, kr = self._inv_fwd, self._inv_rev
        cmd = tuple(v * kf if v >= 0.0 else v * kr for v in fl)
        tol = 1e-9
        sat = tuple(alive[i] and (fl[i] >= hi[i] - tol or (lo[i] < 0.0 and fl[i] <= lo[i] + tol))
                    for i in range(N_THRUSTERS))
        return Allocation(tuple(fl), cmd, tuple(self.alpha.tolist()), (ax, ay, an),
                          (tx - ax, ty - ay, tn - an), sat, it)


class PlainModel(ThrusterModel):
    """command and step as they were before the speed work."""

    def command(self, thrust_n, alpha_rad=None):
        t = [float(x) for x in thrust_n]
        if len(t) != N_THRUSTERS or not all(math.isfinite(x) for x in t):
            raise ValueError("refused")
        if alpha_rad is not None:
            a = [float(x) for x in alpha_rad]
            if len(a) != N_THRUSTERS or not all(math.isfinite(x) for x in a):
                raise ValueError("refused")
            self.cmd_alpha = a
        self.cmd_thrust = t
        self.commands += 1

    def step(self, dt_s):
        self._random_failures(dt_s)
        active = self.active_failures()
        now = {(f.kind, f.thruster, f.start_s) for f in active}
        started = [f for f in active if (f.kind, f.thruster, f.start_s) not in self._active_prev]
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
        for i in list(self._held):
            if i not in ignore:
                del self._held[i]
        for i in ignore:
            self._held.setdefault(i, self._taken[i])
        p, loss, geo = self.prop, self.loss, self.geo
        dn = p.n_dot_max_rps2 * dt_s
        da = p.alpha_dot_max_rad_s * dt_s
        X = Y = N = 0.0
        thrust, power = [0.0] * N_THRUSTERS, [0.0] * N_THRUSTERS
        for i in range(N_THRUSTERS):
            cmd_t, cmd_a = self._held.get(i, (self.cmd_thrust[i], self.cmd_alpha[i]))
            self._taken[i] = (cmd_t, cmd_a)
            if i in lost:
                n_tgt = 0.0
            else:
                cmd_t = min(max(cmd_t, p.thrust_min_n), p.thrust_max_n)
                n_tgt = math.copysign(math.sqrt(abs(cmd_t) / self._c_t[i]), cmd_t)
            n = self.n[i]
            n += min(max(n_tgt - n, -dn), dn)
            self.n[i] = n
            if self.rotatable and i not in stuck:
                a = self.alpha[i]
                self.alpha[i] = ssa(a + min(max(ssa(cmd_a - a), -da), da))
            a = self.alpha[i]
            t_ow = self._c_t[i] * n * abs(n)
            k = loss.forward_factor if t_ow >= 0.0 else loss.reverse_factor
            if loss.interaction and t_ow != 0.0:
                if in_sector(a if t_ow > 0.0 else a + math.pi, self.sectors[i]):
                    k *= loss.interaction_factor
            t_eff = 0.0 if i in lost else k * factor[i] * t_ow
            thrust[i] = t_eff
            power[i] = self._c_p[i] * abs(n) ** 3
            c, s = math.cos(a), math.sin(a)
            X += c * t_eff
            Y += s * t_eff
            N += (geo.lx_m[i] * s - geo.ly_m[i] * c) * t_eff
        self.t_s += dt_s
        return ThrusterOutput((X, Y, N), tuple(thrust), tuple(self.n), tuple(self.alpha),
                              tuple(power), tuple(active), started, ended)


# ---------------------------------------------------------------- exact comparison
def _exact(x):
    """A value as text that tells every float apart (repr round-trips; -0.0 is not 0.0)."""
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, (tuple, list)):
        return [_exact(v) for v in x]
    if hasattr(x, "as_dict"):
        return sorted(x.as_dict().items())
    return repr(x)


def _walk(n, seed, scale=0.05, bound=4.0):
    rng = np.random.default_rng(seed)
    x, out = np.zeros(3), []
    for _ in range(n):
        x = np.clip(x + rng.normal(0.0, scale, 3), -bound, bound)
        out.append(x.tolist())
    return out


TAUS = (_walk(1500, 3) + np.random.default_rng(11).normal(0.0, 6.0, (1500, 3)).tolist()
        + np.random.default_rng(12).normal(0.0, 1e-3, (100, 3)).tolist()
        + [[0.0, 0.0, 0.0], [-0.0, 0.0, -0.0], [1.0, 0.0, 0.0], [0.0, -3.0, 0.0]] * 2
        + [np.array([0.3, -0.2, 0.1]), (1, 2, 0)]
        # finite forces whose products overflow (inf, inf - inf = nan inside)
        + [[1e308, 1e308, -1e308], [1.7e308, 0.0, 0.0], [-1e300, 1e300, 1e300]])
BASE = AllocatorConfig()
ALLOCATORS = {
    "pinv-redistribute": BASE, "pinv-scale": replace(BASE, saturation="scale"),
    "pinv-clip": replace(BASE, saturation="clip"),
    "pinv-weights": replace(BASE, weights=(1.0, 2.0, 0.5, 1.0, 3.0, 1.0)),
    "pinv-no-losses": replace(BASE, compensate_losses=False),
    "pinv-failed-1": replace(BASE, failed=(1,)), "pinv-failed-2-5": replace(BASE, failed=(2, 5)),
    "pinv-failed-all": replace(BASE, failed=(1, 2, 3, 4, 5, 6)),
    "pinv-scale-failed-4": replace(BASE, saturation="scale", failed=(4,)),
    "pinv-clip-failed-3": replace(BASE, saturation="clip", failed=(3,)),
    "qp": replace(BASE, method="qp"), "qp-failed-3": replace(BASE, method="qp", failed=(3,)),
    "qp_azimuth": replace(BASE, method="qp_azimuth"),
    "qp_azimuth-failed-6": replace(BASE, method="qp_azimuth", failed=(6,)),
}


@pytest.mark.parametrize("name", list(ALLOCATORS))
def test_allocation_is_bit_identical_to_the_plain_form(name):
    cfg = ALLOCATORS[name]
    fast, plain = Allocator(cfg), PlainAllocator(cfg)
    redistributed = 0
    taus = TAUS if not name.startswith("qp") else TAUS[:600] + TAUS[1500:1700]
    for tau in taus:
        a, b = fast.allocate(tau), plain.allocate(tau)
        for field in Allocation.__slots__:
            assert _exact(getattr(a, field)) == _exact(getattr(b, field)), (name, tau, field)
        assert _exact(fast.f.tolist()) == _exact(plain.f.tolist())
        assert _exact(fast.alpha.tolist()) == _exact(plain.alpha.tolist())
        redistributed += a.iterations > 1
    if name in ("pinv-redistribute", "pinv-failed-1", "pinv-weights"):
        assert redistributed > 300                   # the redistribution ran, many times


def test_allocation_with_a_starting_angle_reports_it_as_before():
    alpha = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    a = Allocator(BASE, alpha).allocate((0.2, 0.1, 0.0))
    b = PlainAllocator(BASE, alpha).allocate((0.2, 0.1, 0.0))
    assert a.alpha_rad == b.alpha_rad == tuple(alpha)
    al = Allocator(BASE)
    al.allocate((0.1, 0.0, 0.0))
    al.reset(alpha)
    assert al.allocate((0.1, 0.0, 0.0)).alpha_rad == tuple(alpha)


SCRIPTED = (1, 1, 0.5, 0.0, 0.0, 2, 2, 0.3, 0.6, 0.0, 3, 3, 0.2, 1.0, 0.4,
            4, 4, 0.4, 0.5, 0.0, 3, 5, 1.0, 0.0, 0.7, 4, 6, 1.5, 0.0, 0.0)
M_BASE = ThrusterModelConfig()
MODELS = {
    "fixed": M_BASE, "rotatable": replace(M_BASE, azimuth="rotatable"),
    "fixed-scripted": replace(M_BASE, failures=FailureConfig(scripted=SCRIPTED)),
    "rotatable-scripted": replace(M_BASE, azimuth="rotatable",
                                  failures=FailureConfig(scripted=SCRIPTED)),
    # failures that end: the bookkeeping stops and starts again
    "fixed-ends": replace(M_BASE, failures=FailureConfig(
        scripted=(4, 2, 0.2, 0.3, 0.0, 1, 5, 0.6, 0.2, 0.0, 4, 3, 1.2, 0.1, 0.0))),
    "rotatable-random": replace(M_BASE, azimuth="rotatable", seed=4,
                                failures=FailureConfig(rate_per_s=0.5, min_s=0.05, max_s=0.4)),
    "rotatable-no-interaction": replace(M_BASE, azimuth="rotatable", thrusters=replace(
        ThrusterSetConfig(), loss=LossConfig(interaction=False, reverse_factor=0.5))),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_thruster_step_is_bit_identical_to_the_plain_form(name):
    cfg = MODELS[name]
    fast, plain = ThrusterModel(cfg), PlainModel(cfg)
    rng = np.random.default_rng(12)
    interacted = 0
    for k in range(2500):
        if k % 7 == 0:
            thrust = rng.uniform(-1.2, 2.0, 6).tolist()       # beyond both limits
            alpha = rng.uniform(-4.0, 4.0, 6).tolist()
            if k % 3 == 0:
                thrust[k % 6] = 0.0
            if k % 5 == 0:
                fast.command(thrust)                      # thrust only: the angles held
                plain.command(thrust)
            else:
                fast.command(thrust, alpha)
                plain.command(thrust, alpha)
        a, b = fast.step(0.01), plain.step(0.01)
        for field in ThrusterOutput.__slots__:
            assert _exact(getattr(a, field)) == _exact(getattr(b, field)), (name, k, field)
        interacted += any(in_sector(al if t > 0 else al + math.pi, s)
                          for al, t, s in zip(a.alpha_rad, a.thrust_n, fast.sectors) if t)
    if name.startswith("rotatable") and "no-interaction" not in name:
        assert interacted > 50                        # the interaction loss acted
    fast.reset()
    plain.reset()
    fast.command([0.5] * 6)
    plain.command([0.5] * 6)
    assert _exact(fast.step(0.01).thrust_n) == _exact(plain.step(0.01).thrust_n)


def test_a_failure_added_after_quiet_steps_holds_the_command_taken_last():
    """An ignoring failure appended while the step ran without bookkeeping holds the command
    the thruster acted on in the step before, as the plain form does."""
    from csad_thrusters.dynamics import Failure
    fast, plain = ThrusterModel(M_BASE), PlainModel(M_BASE)
    for m in (fast, plain):
        m.command([0.4, 0.3, 0.2, 0.1, 0.0, -0.1])
        for _ in range(5):
            m.step(0.01)
        m.command([1.0] * 6)                          # not yet acted on
        m.failures.append(Failure("ignore", 2, m.t_s, 0.0))
    for _ in range(30):
        a, b = fast.step(0.01), plain.step(0.01)
        assert _exact(a.thrust_n) == _exact(b.thrust_n)
        assert _exact([f.as_dict() for f in a.active]) == _exact([f.as_dict() for f in b.active])
    assert fast._held[2] == plain._held[2] and fast._held[2][0] == 0.2
