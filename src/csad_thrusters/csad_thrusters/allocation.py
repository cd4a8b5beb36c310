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
- ``qp_azimuth``: rotatable azimuths, one linearised QP per step in (f, d_alpha) (Johansen,
  Fossen and Berge 2004, "Constrained nonlinear control allocation with singularity avoidance
  using sequential quadratic programming"): B(a0 + da) f ~ B(a0) f + J da with
  J[:, i] = f0_i dB/da_i, |da| <= alpha_dot_max dt, forward thrust only (the lab's azimuth
  driver turns a force into angle and magnitude), and the azimuths kept out of the ABS
  forbidden sectors when ``forbidden_zones`` is on. The azimuth step is drawn towards the
  angles of the unconstrained extended pseudo-inverse (the cRIO's T_e form), which also turns
  a thruster that carries no thrust. The attained force is B(a0 + da) f, not the linearisation.

Every method: failed thrusters are never commanded (their bounds are [0, 0] and they leave the
problem), the attained force after the limits is reported with the residual tau - attained.
With ``compensate_losses`` the allocation is in effective thrust (loss model of
``LossConfig``) and the command per thruster is effective / loss factor.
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


def db_dalpha(lx_m, ly_m, alpha_rad) -> np.ndarray:
    """Column-wise derivative dB/dalpha_i (3 x n) of eq. (1)."""
    a = np.asarray(alpha_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    return np.vstack([-s, c, np.asarray(lx_m) * c + np.asarray(ly_m) * s])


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


# ---------------------------------------------------------------- the box-constrained QP
def solve_box_qp(H, c, lo, hi, x0=None, *, max_iter: int = 100, tol: float = 1e-12):
    """Exact minimiser of 0.5 x^T H x + c^T x subject to lo <= x <= hi (H positive definite).

    Primal active-set method (Nocedal and Wright 2006, Algorithm 16.3) specialised to bounds:
    the working set W holds variables at a bound; the free ones solve the equality-constrained
    problem; a step that would leave the box stops at the first bound (added to W); at a
    stationary point a bound whose multiplier has the wrong sign leaves W. Strictly convex, so
    it ends in finitely many steps at the KKT point. Variables with lo == hi stay fixed.
    Returns (x, iterations).
    """
    H = np.asarray(H, dtype=float)
    c = np.asarray(c, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    n = len(c)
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
    for it in range(1, max_iter + 1):
        free = at == 0
        if free.any():
            Hf = H[np.ix_(free, free)]
            rhs = -(c[free] + H[np.ix_(free, ~free)] @ x[~free])
            xf = np.linalg.solve(Hf, rhs)
            p = xf - x[free]
        else:
            p = np.zeros(0)
        if p.size == 0 or np.max(np.abs(p)) <= 1e-15 * (1.0 + np.max(np.abs(x))):
            g = H @ x + c
            lam = np.where(at == -1, g, -g)       # >= 0 at the optimum for bound variables
            lam[(at == 0) | fixed] = 0.0
            k = int(np.argmin(lam))
            if lam[k] >= -tol * scale:
                return x, it
            at[k] = 0
            continue
        idx = np.flatnonzero(free)
        xF = x[free]
        t, block, side = 1.0, -1, 0
        for m, (xi, pi) in enumerate(zip(xF, p)):
            j = idx[m]
            if pi < 0.0 and xi + pi < lo[j]:
                tj = (lo[j] - xi) / pi
                if tj < t:
                    t, block, side = tj, j, -1
            elif pi > 0.0 and xi + pi > hi[j]:
                tj = (hi[j] - xi) / pi
                if tj < t:
                    t, block, side = tj, j, 1
        x[free] = xF + t * p
        if block >= 0:
            at[block] = side
            x[block] = lo[block] if side < 0 else hi[block]
    raise RuntimeError(f"box QP did not converge in {max_iter} iterations")


# ---------------------------------------------------------------- the allocator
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
        self.sectors = forbidden_sectors(th) if config.forbidden_zones else [[]] * N_THRUSTERS
        self.alpha = (self.delta.copy() if alpha_rad is None
                      else np.asarray(alpha_rad, dtype=float).copy())
        self.f = np.zeros(N_THRUSTERS)
        self._B = b_matrix(self.lx, self.ly, self.delta)
        self._pinv_cache: dict = {}
        self._P_alive = self._pinv(tuple(np.flatnonzero(alive)))
        self._H_fixed = None
        if config.method == "qp":
            idx = np.flatnonzero(alive)
            B = self._B[:, idx]
            self._qp_idx = idx
            self._H_fixed = np.diag(self.W[idx]) + B.T @ (self.Q[:, None] * B)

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
        lo, hi = self.lo, self.hi
        free = [i for i in range(N_THRUSTERS) if self.alive[i]]
        f = np.zeros(N_THRUSTERS)
        f[free] = self._P_alive @ tau
        if np.all(f <= hi + 1e-12) and np.all(f >= lo - 1e-12):
            return f, 1
        mode = self.config.saturation
        if mode == "clip":
            return np.clip(f, lo, hi), 1
        if mode == "scale":
            s = 1.0
            for i in free:
                if f[i] > hi[i]:
                    s = max(s, f[i] / hi[i])
                elif f[i] < lo[i]:
                    s = max(s, f[i] / lo[i])
            return f / s, 1
        # redistribute: fix the thrusters beyond their bounds, re-solve the rest
        fixed = np.zeros(N_THRUSTERS)
        it = 1
        while True:
            over = [i for i in free if f[i] > hi[i] + 1e-12 or f[i] < lo[i] - 1e-12]
            if not over:
                break
            for i in over:
                fixed[i] = hi[i] if f[i] > hi[i] else lo[i]
                free.remove(i)
            it += 1
            f = fixed.copy()
            if not free:
                break
            rest = tau - self._B[:, [i for i in range(N_THRUSTERS) if i not in free]] @ \
                fixed[[i for i in range(N_THRUSTERS) if i not in free]]
            f[free] = self._pinv(tuple(free)) @ rest
        return np.clip(f, lo, hi), it

    # -- qp (fixed angles) ------------------------------------------------------------------
    def _alloc_qp(self, tau):
        idx = self._qp_idx
        B = self._B[:, idx]
        c = -(B.T @ (self.Q * tau))
        x, it = solve_box_qp(self._H_fixed, c, self.lo[idx], self.hi[idx], self.f[idx])
        f = np.zeros(N_THRUSTERS)
        f[idx] = x
        return f, it

    # -- qp with rotatable azimuths -----------------------------------------------------------
    def _extended_angles(self, tau):
        """Azimuths of the unconstrained weighted extended pseudo-inverse: per live thruster
        (Fx, Fy) of least weighted size with sum = tau (the cRIO's T_e form)."""
        idx = np.flatnonzero(self.alive)
        n = len(idx)
        Te = np.zeros((3, 2 * n))
        for k, i in enumerate(idx):
            Te[:, 2 * k] = (1.0, 0.0, -self.ly[i])
            Te[:, 2 * k + 1] = (0.0, 1.0, self.lx[i])
        wi = np.repeat(1.0 / np.sqrt(self.W[idx]), 2)
        u = wi * (np.linalg.pinv(Te * wi[None, :]) @ tau)
        target = self.alpha.copy()
        for k, i in enumerate(idx):
            fx, fy = u[2 * k], u[2 * k + 1]
            if math.hypot(fx, fy) > 1e-9:
                target[i] = math.atan2(fy, fx)
        return target

    def _alloc_qp_azimuth(self, tau):
        cfg = self.config
        idx = np.flatnonzero(self.alive)
        n = len(idx)
        a0 = self.alpha[idx]
        B = b_matrix(self.lx[idx], self.ly[idx], a0)
        J = db_dalpha(self.lx[idx], self.ly[idx], a0) * self.f[idx][None, :]
        A = np.hstack([B, J])                                # tau ~ A [f; da]
        omega = max(cfg.azimuth_weight, 1e-3)
        H = A.T @ (self.Q[:, None] * A)
        H[:n, :n] += np.diag(self.W[idx])
        H[n:, n:] += omega * np.eye(n)
        pull = np.array([ssa(t - a) for t, a in zip(self._extended_angles(tau)[idx], a0)])
        c = -(A.T @ (self.Q * tau))
        c[n:] -= omega * pull
        step = cfg.thrusters.propeller.alpha_dot_max_rad_s * cfg.dt_s
        dlo, dhi = np.full(n, -step), np.full(n, step)
        for k, i in enumerate(idx):
            for cen, hw in self.sectors[i]:
                dc = ssa(cen - a0[k])
                if abs(dc) <= hw:
                    continue                      # inside already: free to leave
                # a margin of 1e-9 rad: rounding never puts an azimuth on the inside
                if dc > 0.0:
                    dhi[k] = min(dhi[k], dc - hw - 1e-9)
                else:
                    dlo[k] = max(dlo[k], dc + hw + 1e-9)
            dhi[k] = max(dhi[k], 0.0)
            dlo[k] = min(dlo[k], 0.0)
        lo = np.concatenate([self.lo[idx], dlo])
        hi = np.concatenate([self.hi[idx], dhi])
        x0 = np.concatenate([self.f[idx], np.zeros(n)])
        x, it = solve_box_qp(H, c, lo, hi, x0)
        f = np.zeros(N_THRUSTERS)
        f[idx] = x[:n]
        alpha = self.alpha.copy()
        alpha[idx] = [ssa(a + d) for a, d in zip(a0, x[n:])]
        self.alpha = alpha
        return f, it

    # -- the public step ------------------------------------------------------------------
    def allocate(self, tau_body) -> Allocation:
        """Allocate the generalized force ``tau_body`` = [X, Y, N] (body frame)."""
        tau = np.asarray(tau_body, dtype=float).reshape(3)
        if not np.all(np.isfinite(tau)):
            raise ValueError(f"non-finite force {tuple(tau)} refused; expected finite "
                             "[X, Y, N]")
        method = self.config.method
        if method == "pinv":
            f, it = self._alloc_pinv(tau)
        elif method == "qp":
            f, it = self._alloc_qp(tau)
        else:
            f, it = self._alloc_qp_azimuth(tau)
        f[~self.alive] = 0.0
        self.f = f
        B = self._B if method != "qp_azimuth" else b_matrix(self.lx, self.ly, self.alpha)
        att = B @ f
        cmd = np.where(f >= 0.0, f / self.k_fwd if self.k_fwd > 0 else 0.0,
                       f / self.k_rev if self.k_rev > 0 else 0.0)
        tol = 1e-9
        sat = tuple(bool(self.alive[i] and (f[i] >= self.hi[i] - tol or
                                            (self.lo[i] < 0.0 and f[i] <= self.lo[i] + tol)))
                    for i in range(N_THRUSTERS))
        return Allocation(tuple(f.tolist()), tuple(cmd.tolist()), tuple(self.alpha.tolist()),
                          tuple(att.tolist()), tuple((tau - att).tolist()), sat, it)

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


__all__ = ["Allocation", "Allocator", "abs_sector_deg", "b_matrix", "db_dalpha",
           "forbidden_sectors", "in_sector", "max_force", "solve_box_qp"]
