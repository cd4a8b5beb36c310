"""``ros2 run csad_thrusters topspeed``: the top-speed test of Section 4.3.2 through the
thrusters, and the fit of the loss factor.

"The tests were done by giving the ship maximum thrust and allowing it to reach constant
velocity" (Section 4.3.2): for each DOF the fixed-angle allocation asks for the largest pure
force (``allocation.max_force``), the thruster model (speed and rate limits, losses) turns the
commands into tau, and ``csad_model.step`` integrates the ship to its steady speed. Measured:
0.4142 m/s surge, 0.109 m/s sway, 6.327 deg/s yaw.

``--fit`` scans the one loss factor (forward = reverse, ``LossConfig``) and prints the value
that minimises the largest of the three relative errors.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

import csad_model
from csad_common.cli import user_args

from .allocation import Allocator
from .config import AllocatorConfig, LossConfig, ThrusterModelConfig, ThrusterSetConfig
from .dynamics import ThrusterModel

#: Section 4.3.2: surge (m/s), sway (m/s), yaw rate (rad/s).
MEASURED = (0.4142, 0.109, math.radians(6.327))


def top_speed(dof: int, thrusters: ThrusterSetConfig | None = None, *, vessel: str = "lab2",
              duration_s: float = 150.0, dt_s: float = 0.01):
    """Steady speed in DOF ``dof`` under the largest pure force of the allocation, through
    the thruster model. Returns (nu at the end, mean effective tau over the last 10 s)."""
    th = thrusters or ThrusterSetConfig()
    alloc = Allocator(AllocatorConfig(method="qp", thrusters=th))
    demand = np.zeros(3)
    demand[dof] = 100.0
    a = alloc.allocate(demand)
    plant = ThrusterModel(ThrusterModelConfig(thrusters=th))
    plant.command(a.command_n)
    model = csad_model.load(vessel)
    eta, nu = np.zeros(3), np.zeros(3)
    steps = int(round(duration_s / dt_s))
    tail = []
    for k in range(steps):
        out = plant.step(dt_s)
        eta, nu = csad_model.step(model, eta, nu, out.tau_body, dt_s)
        if k >= steps - int(10.0 / dt_s):
            tail.append(out.tau_body)
    return np.asarray(nu), np.mean(tail, axis=0)


def errors(thrusters: ThrusterSetConfig | None = None, **kw) -> list[float]:
    """Relative top-speed errors [surge, sway, yaw] against Section 4.3.2."""
    return [float(top_speed(k, thrusters, **kw)[0][k] / MEASURED[k] - 1.0) for k in range(3)]


def with_factor(factor: float) -> ThrusterSetConfig:
    return replace(ThrusterSetConfig(), loss=replace(LossConfig(), forward_factor=factor,
                                                     reverse_factor=factor))


def fit(lo: float = 0.55, hi: float = 0.70, step: float = 0.0025, dt_s: float = 0.02):
    """The loss factor on a grid that minimises the largest |relative error|."""
    best = None
    for k in range(int(round((hi - lo) / step)) + 1):
        f = round(lo + k * step, 6)
        e = errors(with_factor(f), dt_s=dt_s)
        worst = max(abs(x) for x in e)
        if best is None or worst < best[1]:
            best = (f, worst, e)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(prog="topspeed", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fit", action="store_true", help="scan the loss factor")
    args = ap.parse_args(user_args(argv))
    names = ("surge m/s", "sway m/s", "yaw deg/s")
    ideal = with_factor(1.0)
    print("largest pure force of the fixed-angle allocation, no losses (N, N, N m):")
    for k in range(3):
        tau = Allocator(AllocatorConfig(method="qp", thrusters=ideal)).allocate(
            np.eye(3)[k] * 100.0).tau_attained
        print(f"  {'XYN'[k]}: {tau[k]:.4f}")
    th = ThrusterSetConfig()
    print(f"loss factor {th.loss.forward_factor} (forward), {th.loss.reverse_factor} (reverse):")
    for k in range(3):
        nu, tau = top_speed(k, th)
        v = math.degrees(nu[k]) if k == 2 else nu[k]
        m = math.degrees(MEASURED[k]) if k == 2 else MEASURED[k]
        print(f"  {names[k]}: {v:.4f} (measured {m:.4f}, {100 * (v / m - 1):+.2f} %), "
              f"tau = [{tau[0]:.3f}, {tau[1]:.3f}, {tau[2]:.3f}]")
    if args.fit:
        f, worst, e = fit()
        print(f"fit: factor {f} gives errors {', '.join(f'{100 * x:+.2f} %' for x in e)} "
              f"(largest {100 * worst:.2f} %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
