"""Thrust allocation for CSAD's six azimuths (pure: no rclpy, no clock).

Frame and equation
------------------
Body frame ``base_link_frd`` (x forward, y starboard, z down); tau = [X, Y, N] (N, N, N m).
Thruster i at (lx_i, ly_i) pointing at azimuth alpha_i (from body x towards y) gives the force
f_i (cos alpha_i, sin alpha_i) and the yaw moment lx_i f_i sin alpha_i - ly_i f_i cos alpha_i, so

    tau = B(alpha) f,   B(alpha)[:, i] = [cos a_i, sin a_i, lx_i sin a_i - ly_i cos a_i]   (1)

(Fossen 2011, eq. 12.246 for azimuths; the cRIO's ``T_e`` with rows [1 0], [0 1], [-Ly Lx] is
the same with (f cos a, f sin a) as its variables).

Methods (``AllocatorConfig.method``)
------------------------------------
- ``pinv``: fixed angles, weighted pseudo-inverse f = W^-1 B^T (B W^-1 B^T)^-1 tau, the f of
  least f^T W f with B f = tau (Fossen 2011, eq. 12.252); what the lab ran (cRIO ``T_pinv``).
  Beyond the thrust limits: ``redistribute`` (the saturated thrusters are fixed at their bound
  and the rest re-solved for what is left, until none is beyond), ``scale`` (the whole f scaled
  back: the direction of tau kept, its size not) or ``clip`` (each thruster clipped).
- ``qp``: fixed angles, min f^T W f + (tau - B f)^T Q (tau - B f) subject to the thrust bounds,
  solved exactly by :func:`solve_box_qp` (a primal active-set method). With Q >> W the force
  error is least first, then the thrust.
- ``qp_azimuth``: rotatable azimuths, two stages per step: each azimuth turns towards the angle
  of the unconstrained weighted *extended* pseudo-inverse (per thruster (Fx, Fy), tau = T_e u,
  the cRIO's ``T_e`` / ``T_pinv`` form) by at most alpha_dot_max dt, and never into an ABS
  forbidden sector when ``forbidden_zones`` is on (the long way round when the short way
  crosses a sector); then the thrusts at the angles reached by
  the exact box QP above, forward thrust only (the lab's azimuth driver turns a force into
  angle and magnitude). A joint linearised QP in (f, d_alpha) (Johansen, Fossen and Berge
  2004) was tried first: badly conditioned (Q >> W and d_alpha ~ 0.02 rad) it took 2-26
  active-set iterations and about 1 ms a step here, against the 300 us aim.

Every method: failed thrusters are never commanded (their bounds are [0, 0] and they leave the
problem), the attained force after the limits is reported with the residual tau - attained.
With ``compensate_losses`` the allocation is in effective thrust (loss model of
``LossConfig``) and the command per thruster is effective / loss factor.

Speed (the twin allocates every control sample): the products with B and the pseudo-inverses
stay numpy's (its BLAS kernel fixes their rounding: a scalar sum of the same products differs
in the last bit), everything around them is scalar Python on precomputed bounds, and the
pseudo-inverse of every free set met is kept; bit-identical to the plain form
(tests/thrusters/test_thrusters_fast.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from csad_model import ssa

from .config import ABS_SECTOR_DEG, ABS_XD, N_THRUSTERS, AllocatorConfig, ThrusterSetConfig


# ---------------------------------------------------------------- the geometry, eq. (1)
def b_matrix(lx_m, ly_m, alpha_rad) -> np.ndarray:
    """B(alpha), 3 x n, eq. (1)."""
    a = np.asarray(alpha_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    return np.vstack([c, s, np.asarray(lx_m) * s - np.asarray(ly_m) * c])


def abs_sector_deg(x_over_d: float) -> float | None:
    """Forbidden-sector width (deg) of the ABS table (cRIO initfile), linear in between as its
    ``interp1``; None beyond the table (no interaction)."""
    if x_over_d < ABS_XD[0] or x_over_d > ABS_XD[-1]:
        return None
    return float(np.interp(x_over_d, ABS_XD, ABS_SECTOR_DEG))


def forbidden_sectors(thrusters: ThrusterSetConfig) -> list[list[tuple[float, float]]]:
    """Per thruster the (centre, half-width) in rad of the azimuths whose jet hits another
    thruster: the jet leaves opposite to the thrust, so thruster i's jet points at j when
    alpha_i = bearing from j to i; half the ABS width on each side (cRIO initfile: C_ij =
    atan2d(y_i - y_j, x_i - x_j) +- C/2 with C from the table at distance / D)."""
    g, p = thrusters.geometry, thrusters.propeller
    out: list[list[tuple[float, float]]] = [[] for _ in range(N_THRUSTERS)]
    for i in range(N_THRUSTERS):
        for j in range(N_THRUSTERS):
            if i == j:
                continue
            dx, dy = g.lx_m[i] - g.lx_m[j], g.ly_m[i] - g.ly_m[j]
            width = abs_sector_deg(math.hypot(dx, dy) / p.diameter_m)
            if width is not None:
                out[i].append((math.atan2(dy, dx), math.radians(width) / 2.0))
    return out


def in_sector(alpha_rad: float, sectors) -> bool:
    return any(abs(ssa(alpha_rad - c)) < hw for c, hw in sectors)


def _path_blocked(a0: float, d: float, sectors) -> bool:
    """Whether turning from a0 by d (rad, signed, |d| < 2 pi) meets a sector that a0 is not
    in."""
    two_pi = 2.0 * math.pi
    for cen, hw in sectors:
        if abs(ssa(a0 - cen)) <= hw:
            continue
        oc = ((cen - a0) if d >= 0.0 else (a0 - cen)) % two_pi
        if oc - hw < abs(d):
            return True
    return False


# ---------------------------------------------------------------- the box-constrained QP
def solve_box_qp(H, c, lo, hi, x0=None, *, cache: dict | None = None, max_iter: int = 100,
                 tol: float = 1e-12):
    """Exact minimiser of 0.5 x^T H x + c^T x subject to lo <= x <= hi (H positive definite).

    Primal active-set method (Nocedal and Wright 2006, Algorithm 16.3) specialised to bounds:
    the working set W holds variables at a bound; the free ones solve the equality-constrained
    problem; a step that would leave the box stops at the first bound (added to W); at a
    stationary point a bound whose multiplier has the wrong sign leaves W. Strictly convex, so
    it ends in finitely many steps at the KKT point. Variables with lo == hi stay fixed.
    ``cache`` (a dict kept by the caller for one constant H) keeps the inverse of H on each
    free set met. Returns (x, iterations); iterations > max_iter means it stopped early with
    a feasible x.
    """
    H = np.asarray(H, dtype=float)
    c = np.asarray(c, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    n = len(c)
    if n == 0:
        return np.zeros(0), 0
    if x0 is None:
        x = np.clip(np.linalg.solve(H, -c), lo, hi)
    else:
        x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    fixed = lo >= hi
    at = np.zeros(n, dtype=np.int8)               # -1 at lo, +1 at hi, 0 free
    at[x <= lo] = -1
    at[(x >= hi) & ~fixed] = 1
    at[fixed] = -1
    x[fixed] = lo[fixed]
    scale = max(1.0, float(np.abs(H).max()))
    inf = np.full(n, np.inf)
    for it in range(1, max_iter + 1):
        free = at == 0
        key = free.tobytes()
        entry = cache.get(key) if cache is not None else None
        if entry is None:
            fi = np.flatnonzero(free)
            wi = np.flatnonzero(~free)
            Hf = H[np.ix_(fi, fi)]
            entry = (fi, wi, np.linalg.inv(Hf) if len(fi) else Hf, H[np.ix_(fi, wi)])
            if cache is not None:
                cache[key] = entry
        fi, wi, Hinv, Hfw = entry
        if len(fi):
            xF = x[fi]
            p = -(Hinv @ (c[fi] + Hfw @ x[wi])) - xF
            lof, hif = lo[fi], hi[fi]
            t_lo = np.divide(lof - xF, p, out=inf[:len(fi)].copy(),
                             where=(p < 0.0) & (xF + p < lof))
            t_hi = np.divide(hif - xF, p, out=inf[:len(fi)].copy(),
                             where=(p > 0.0) & (xF + p > hif))
            t_all = np.minimum(t_lo, t_hi)
            m = int(np.argmin(t_all))
            t = float(t_all[m])
            if t < 1.0:
                # a bound blocks the step: go to it, the bound joins the working set
                x[fi] = xF + t * p
                j = fi[m]
                side = -1 if t_lo[m] <= t_hi[m] else 1
                at[j] = side
                x[j] = lo[j] if side < 0 else hi[j]
                continue
            x[fi] = xF + p                     # the minimiser on this face
        g = H @ x + c
        lam = np.where(at == -1, g, -g)           # >= 0 at the optimum for bound variables
        lam[(at == 0) | fixed] = 0.0
        k = int(np.argmin(lam))
        if lam[k] >= -tol * scale:
            return x, it
        at[k] = 0
    # not reached in the tests; x is feasible (every step stays in the box), so it is returned
    # and the caller reports the residual it leaves
    return x, max_iter + 1


# ---------------------------------------------------------------- the allocator
_NONE_SATURATED = (False,) * N_THRUSTERS


@dataclass(slots=True)
class Allocation:
    """One allocation. ``f_n``: effective thrust per thruster (N) after the limits;
    ``command_n``: the thrust to command (effective / loss factor when losses are compensated);
    ``alpha_rad``: the azimuths; ``tau_attained`` = B(alpha) f_n; ``residual`` = tau - attained;
    ``saturated``: per thruster at a bound (failed thrusters not counted)."""

    f_n: tuple
    command_n: tuple
    alpha_rad: tuple
    tau_attained: tuple
    residual: tuple
    saturated: tuple
    iterations: int = 1


class Allocator:
    """tau_body -> per-thruster thrust and azimuth by ``config.method`` (module docstring)."""

    def __init__(self, config: AllocatorConfig, alpha_rad=None):
        self.config = config
        th = config.thrusters
        g, p, loss = th.geometry, th.propeller, th.loss
        self.lx = np.asarray(g.lx_m, dtype=float)
        self.ly = np.asarray(g.ly_m, dtype=float)
        self.delta = np.asarray(g.delta_rad, dtype=float)
        self.W = np.asarray(config.weights, dtype=float)
        self.Q = np.asarray(config.residual_weights, dtype=float)
        if config.compensate_losses:
            self.k_fwd, self.k_rev = loss.forward_factor, loss.reverse_factor
        else:
            self.k_fwd = self.k_rev = 1.0
        self.failed = frozenset(int(i) - 1 for i in config.failed)
        alive = np.array([i not in self.failed for i in range(N_THRUSTERS)])
        self.alive = alive
        self.hi = np.where(alive, p.thrust_max_n * self.k_fwd, 0.0)
        rev = 0.0 if config.method == "qp_azimuth" else p.thrust_min_n * self.k_rev
        self.lo = np.where(alive, rev, 0.0)
        self._hi_l, self._lo_l = self.hi.tolist(), self.lo.tolist()
        self._alive_l = alive.tolist()
        self._alive_idx = [i for i in range(N_THRUSTERS) if self._alive_l[i]]
        self._dead_idx = np.flatnonzero(~alive)
        # the bounds as compared (the same floats as computed inline)
        self._hi_in = [h + 1e-12 for h in self._hi_l]      # within the limits
        self._lo_in = [lo - 1e-12 for lo in self._lo_l]
        self._hi_sat = [h - 1e-9 for h in self._hi_l]      # at a bound (saturated)
        self._lo_sat = [lo + 1e-9 if lo < 0.0 else None for lo in self._lo_l]
        # every live thruster has the same bounds: one comparison of the largest and the
        # smallest thrust with them tells "none saturated" (the common case) exactly
        if self._alive_idx:
            k = self._alive_idx[0]
            assert all(self._hi_l[i] == self._hi_l[k] and self._lo_l[i] == self._lo_l[k]
                       for i in self._alive_idx)
            self._sat_below = self._hi_sat[k]
            self._sat_above = self._lo_sat[k] if self._lo_sat[k] is not None else -math.inf
        else:
            self._sat_below, self._sat_above = -math.inf, math.inf   # never "none" by it
        self._inv_fwd = 1.0 / self.k_fwd if self.k_fwd > 0.0 else 0.0
        self._inv_rev = 1.0 / self.k_rev if self.k_rev > 0.0 else 0.0
        self.sectors = forbidden_sectors(th) if config.forbidden_zones else [[]] * N_THRUSTERS
        self.alpha = (self.delta.copy() if alpha_rad is None
                      else np.asarray(alpha_rad, dtype=float).copy())
        self.f = np.zeros(N_THRUSTERS)
        self._alpha_of, self._alpha_t = None, ()
        self._B = b_matrix(self.lx, self.ly, self.delta)
        self._pinv_cache: dict = {}
        idx = np.flatnonzero(alive)
        self._idx = idx
        self._P_full = np.zeros((N_THRUSTERS, 3))
        self._P_full[idx] = self._pinv(tuple(idx.tolist()))
        self._qp_cache: dict = {}
        if config.method == "qp":
            B = self._B[:, idx]
            self._H_fixed = np.diag(self.W[idx]) + B.T @ (self.Q[:, None] * B)
            self._BtQ = B.T * self.Q[None, :]
        if config.method == "qp_azimuth":
            n = len(idx)
            Te = np.zeros((3, 2 * n))
            for k, i in enumerate(idx):
                Te[:, 2 * k] = (1.0, 0.0, -self.ly[i])
                Te[:, 2 * k + 1] = (0.0, 1.0, self.lx[i])
            wi = np.repeat(1.0 / np.sqrt(self.W[idx]), 2)
            self._Te_pinv = wi[:, None] * np.linalg.pinv(Te * wi[None, :])

    # -- pinv --------------------------------------------------------------------------
    def _pinv(self, idx: tuple) -> np.ndarray:
        """W_F^-1 B_F^T (B_F W_F^-1 B_F^T)^-1 for the thrusters ``idx`` (least squares when
        they cannot span tau): 3 -> len(idx)."""
        P = self._pinv_cache.get(idx)
        if P is None:
            if not idx:
                P = np.zeros((0, 3))
            else:
                B = self._B[:, list(idx)]
                wi = 1.0 / np.sqrt(self.W[list(idx)])
                P = wi[:, None] * np.linalg.pinv(B * wi[None, :])
            self._pinv_cache[idx] = P
        return P

    def _alloc_pinv(self, tau):
        """(f array, f list, iterations) of the pseudo-inverse and the saturation mode."""
        f = self._P_full.dot(tau)       # ndarray.dot: the gemv of @, less overhead
        fl = f.tolist()
        for v, lo_in, hi_in in zip(fl, self._lo_in, self._hi_in):
            if not lo_in <= v <= hi_in:
                break
        else:
            return f, fl, 1
        lo, hi = self._lo_l, self._hi_l
        mode = self.config.saturation
        if mode == "clip":
            f = np.clip(f, self.lo, self.hi)
            return f, f.tolist(), 1
        if mode == "scale":
            s = 1.0
            for i in range(N_THRUSTERS):
                if fl[i] > hi[i]:
                    s = max(s, fl[i] / hi[i])
                elif fl[i] < lo[i]:
                    s = max(s, fl[i] / lo[i])
            f = f / s
            return f, f.tolist(), 1
        # redistribute: fix the thrusters beyond their bounds, re-solve the rest
        hi_in, lo_in = self._hi_in, self._lo_in
        free = self._alive_idx.copy()
        fixed = [0.0] * N_THRUSTERS
        it = 1
        while True:
            over = [i for i in free if fl[i] > hi_in[i] or fl[i] < lo_in[i]]
            if not over:
                break
            for i in over:
                fixed[i] = hi[i] if fl[i] > hi[i] else lo[i]
                free.remove(i)
            it += 1
            fl = fixed.copy()
            if not free:
                break
            rest = self._pinv(tuple(free)).dot(tau - self._B.dot(np.array(fixed))).tolist()
            for j, i in enumerate(free):
                fl[i] = rest[j]
        # np.clip(f, lo, hi): max then min, element by element
        fl = [min(max(v, lo[i]), hi[i]) for i, v in enumerate(fl)]
        return np.array(fl), fl, it

    # -- qp (fixed angles) ------------------------------------------------------------------
    def _alloc_qp(self, tau):
        idx = self._idx
        x, it = solve_box_qp(self._H_fixed, -(self._BtQ @ tau), self.lo[idx], self.hi[idx],
                             self.f[idx], cache=self._qp_cache)
        f = np.zeros(N_THRUSTERS)
        f[idx] = x
        return f, None, it

    # -- qp with rotatable azimuths -----------------------------------------------------------
    def _extended_angles(self, tau, a0):
        """Azimuths of the unconstrained weighted extended pseudo-inverse: per live thruster
        (Fx, Fy) of least weighted size with sum = tau (the cRIO's T_e form); a thruster given
        no force keeps its angle."""
        u = (self._Te_pinv @ tau).reshape(-1, 2)
        mag = np.hypot(u[:, 0], u[:, 1])
        return np.where(mag > 1e-9, np.arctan2(u[:, 1], u[:, 0]), a0)

    def _alloc_qp_azimuth(self, tau):
        """Rotatable azimuths in two stages: (1) each azimuth turns towards the angle of the
        unconstrained extended pseudo-inverse, at most alpha_dot_max dt, never into an ABS
        sector; (2) the thrusts at the angles reached by the exact box QP (forward only)."""
        cfg = self.config
        idx = self._idx
        a0 = self.alpha[idx]
        step = cfg.thrusters.propeller.alpha_dot_max_rad_s * cfg.dt_s
        d = ssa(self._extended_angles(tau, a0) - a0)
        if cfg.forbidden_zones:
            dl = d.tolist()
            a0l = a0.tolist()
            for k, i in enumerate(idx.tolist()):
                secs = self.sectors[i]
                if secs and _path_blocked(a0l[k], dl[k], secs):
                    # the short way crosses a sector: the long way round, when it is clear
                    other = dl[k] - math.copysign(2.0 * math.pi, dl[k])
                    if not _path_blocked(a0l[k], other, secs):
                        dl[k] = other
                dk = min(max(dl[k], -step), step)
                for cen, hw in secs:
                    dc = ssa(cen - a0l[k])
                    if abs(dc) <= hw:
                        continue                  # inside already: free to leave
                    # stop 1e-9 rad short of the edge: rounding never puts it inside
                    if dc > 0.0 and dk > dc - hw - 1e-9:
                        dk = max(0.0, dc - hw - 1e-9)
                    elif dc < 0.0 and dk < dc + hw + 1e-9:
                        dk = min(0.0, dc + hw + 1e-9)
                dl[k] = dk
            d = np.array(dl)
        else:
            d = np.clip(d, -step, step)
        a = ssa(a0 + d)
        c, s = np.cos(a), np.sin(a)
        B = np.vstack([c, s, self.lx[idx] * s - self.ly[idx] * c])
        BtQ = B.T * self.Q[None, :]
        H = BtQ @ B
        H[np.diag_indices_from(H)] += self.W[idx]
        x, it = solve_box_qp(H, -(BtQ @ tau), self.lo[idx], self.hi[idx], self.f[idx])
        f = np.zeros(N_THRUSTERS)
        f[idx] = x
        alpha = self.alpha.copy()
        alpha[idx] = a
        self.alpha = alpha
        return f, None, it

    # -- the public step ------------------------------------------------------------------
    def allocate(self, tau_body) -> Allocation:
        """Allocate the generalized force ``tau_body`` = [X, Y, N] (body frame)."""
        tx, ty, tn = map(float, tau_body)
        if not (math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tn)):
            raise ValueError(f"non-finite force {(tx, ty, tn)} refused; expected finite "
                             "[X, Y, N]")
        tau = np.array((tx, ty, tn))
        method = self.config.method
        if method == "pinv":
            f, fl, it = self._alloc_pinv(tau)
        elif method == "qp":
            f, fl, it = self._alloc_qp(tau)
        else:
            f, fl, it = self._alloc_qp_azimuth(tau)
        if self.failed:
            f[self._dead_idx] = 0.0
            fl = None
        self.f = f
        B = self._B if method != "qp_azimuth" else b_matrix(self.lx, self.ly, self.alpha)
        ax, ay, an = B.dot(f).tolist()
        if fl is None:
            fl = f.tolist()
        kf, kr = self._inv_fwd, self._inv_rev
        cmd = tuple([v * kf if v >= 0.0 else v * kr for v in fl])
        # at a bound: alive and (at the upper one, or at a negative lower one), 1e-9 N
        if self._sat_above < min(fl) and max(fl) < self._sat_below:
            sat = _NONE_SATURATED        # every thrust strictly inside: none at a bound
        else:
            sat = tuple([alive and (v >= h or (lo is not None and v <= lo))
                         for alive, v, h, lo in zip(self._alive_l, fl, self._hi_sat,
                                                    self._lo_sat)])
        if self.alpha is not self._alpha_of:
            self._alpha_of, self._alpha_t = self.alpha, tuple(self.alpha.tolist())
        return Allocation(tuple(fl), cmd, self._alpha_t, (ax, ay, an),
                          (tx - ax, ty - ay, tn - an), sat, it)

    def reset(self, alpha_rad=None):
        self.alpha = self.delta.copy() if alpha_rad is None else np.asarray(alpha_rad, float)
        self.f = np.zeros(N_THRUSTERS)


def max_force(config: AllocatorConfig, dof: int, sign: float = 1.0) -> np.ndarray:
    """The largest pure force along DOF ``dof`` (0 X, 1 Y, 2 N) the fixed-angle allocation can
    attain: the QP with a demand far beyond reach (Q >> W makes it the largest attainable
    force with the other two DOFs held near zero). Returns the attained tau."""
    from dataclasses import replace
    cfg = replace(config, method="qp")
    tau = np.zeros(3)
    tau[dof] = 100.0 * sign
    return np.asarray(Allocator(cfg).allocate(tau).tau_attained)


__all__ = ["Allocation", "Allocator", "abs_sector_deg", "b_matrix",
           "forbidden_sectors", "in_sector", "max_force", "solve_box_qp"]
