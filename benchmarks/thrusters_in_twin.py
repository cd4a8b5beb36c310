"""Preview of the single-failure study (issue 17) before the plant integration: the offline
twin with the plant's generalized-force thrusters replaced by the allocation and the thruster
model of csad_thrusters (a subclass of csad_plant.core.Plant set into csad_bringup.twin for
this process only; no project file changes).

The controller's force goes through ``Allocator`` (pinv, losses compensated) to
``ThrusterModel`` (speed and rate limits, losses, failures); the ship integrates the thrusters'
tau. A scripted ``lost`` failure of one thruster starts at ``--at`` seconds; with
reconfiguration (default) the allocator leaves the lost thruster out from the next sample on,
as the allocator node does from the plant's csad/thrusters status. The controller still sees
its own applied force (L1 and I&I on the attained force are phase-2 work).

Columns: completed, test time, IAE (target, estimated pose), largest cross-track excursion of
the true position from the leg's straight segment after the failure, and energy.

Run: python benchmarks/thrusters_in_twin.py [--profile lab2] [--at 80] [--thrusters 0,1,...,6]
     [--no-reconfigure]      (thruster 0 = no failure)
"""
import argparse
import math
import time
from dataclasses import replace

import numpy as np

import csad_bringup.twin as twin
from csad_plant.core import Plant
from csad_thrusters.allocation import Allocator
from csad_thrusters.config import AllocatorConfig, FailureConfig, NAMES, ThrusterModelConfig
from csad_thrusters.dynamics import ThrusterModel, failed_for_allocation


def make_plant(script, reconfigure):
    class ThrusterPlant(Plant):
        def reset(self, initial_pose=None):
            super().reset(initial_pose)
            self.alloc = Allocator(AllocatorConfig())
            self.thr = ThrusterModel(ThrusterModelConfig(
                failures=replace(FailureConfig(), scripted=tuple(script))))
            self.failed_seen = ()

        def command(self, tau_body, t_s):
            super().command(tau_body, t_s)            # the plant's checks, limits, timeout
            a = self.alloc.allocate(self.tau_cmd)
            self.thr.command(a.command_n, a.alpha_rad)

        def _thrust(self):
            out = self.thr.step(self.dt)
            failed = failed_for_allocation(out.active)
            if reconfigure and failed != self.failed_seen:
                self.failed_seen = failed
                self.alloc = Allocator(replace(AllocatorConfig(), failed=failed))
            self.tau_thrust = out.tau_body
            return out.tau_body
    return ThrusterPlant


def cross_track(log, t_from):
    """Largest distance of the true position from the straight segment of its leg, after
    t_from (the target column holds the corner the leg goes to)."""
    t, x, y, xt, yt, leg = log[:, 0], log[:, 1], log[:, 2], log[:, 13], log[:, 14], log[:, 25]
    corners = {}
    for k in range(len(t)):
        corners.setdefault(int(leg[k]), (xt[k], yt[k]))
    worst = 0.0
    for k in np.flatnonzero(t >= t_from):
        lg = int(leg[k])
        b = np.array(corners[lg])
        a = np.array(corners.get(lg - 1, (0.0, 0.0)))
        p = np.array((x[k], y[k]))
        d = b - a
        if d @ d < 1e-12:
            dist = float(np.hypot(*(p - b)))
        else:
            s = min(max((p - a) @ d / (d @ d), 0.0), 1.0)
            dist = float(np.hypot(*(p - a - s * d)))
        worst = max(worst, dist)
    return worst


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--at", type=float, default=80.0)
    ap.add_argument("--thrusters", default="0,1,2,3,4,5,6")
    ap.add_argument("--no-reconfigure", action="store_true")
    args = ap.parse_args()
    print(f"profile {args.profile}, thruster lost at t = {args.at} s, allocator "
          f"{'not ' if args.no_reconfigure else ''}reconfigured")
    print("| lost | completed | time (s) | IAE | largest cross-track (m) | energy (J) |")
    print("|---|---|---|---|---|---|")
    for i in (int(v) for v in args.thrusters.split(",")):
        script = () if i == 0 else (1, i, args.at, 0.0, 0.0)
        twin.Plant = make_plant(script, not args.no_reconfigure)
        t0 = time.perf_counter()
        r = twin.run(args.profile)
        tot = r.metrics["total"]
        name = "none" if i == 0 else f"{i} {NAMES[i - 1]}"
        print(f"| {name} | {'yes' if r.completed else 'no'} | {r.sim_time_s:.1f} | "
              f"{tot['iae']:.2f} | {cross_track(r.log, args.at):.3f} | "
              f"{tot.get('energy', math.nan):.3f} |  ({time.perf_counter() - t0:.0f} s)",
              flush=True)


if __name__ == "__main__":
    main()
