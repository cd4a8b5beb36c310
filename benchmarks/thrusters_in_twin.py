"""Single-failure study (issue 17, the DP class-2 question: does one failure cause a drift-off?)
with the offline twin and CSAD's six thrusters: the test-only profile
tests/thrusters/lab2_six.yaml (lab2 with ``thrusters.model: six``; every shipped profile keeps
the generalized force), each thruster lost for good at ``--at`` seconds (mid-leg 2 at 80 s),
for each law with MRS; the allocator is reconfigured from the plant's failure report (as the
allocator node is from ``csad/thrusters``), or not with ``--no-reconfigure``.

Columns: completed, test time, time lost against the same law without a failure, IAE (target,
estimated pose), largest cross-track excursion of the true position from its leg's straight
segment after the failure (the no-failure row gives the baseline), energy. ``--figure`` writes
the six paths of the first law (thruster_failure_paths.png).

Note: the controllers still see their own applied force; L1 and I&I on the attained force
(control/tau_attained) are not wired (the control package was not free in this change).

Run: python benchmarks/thrusters_in_twin.py [--laws l1,npnv,nplv,ii] [--at 80]
     [--thrusters 0,1,2,3,4,5,6] [--no-reconfigure] [--figure DIR]     (thruster 0 = none)
"""
import argparse
import time
from pathlib import Path

import numpy as np

from csad_bringup import twin
from csad_thrusters.config import NAMES

SIX = str(Path(__file__).resolve().parents[1] / "tests" / "thrusters" / "lab2_six.yaml")


def cross_track(log, t_from):
    """Largest distance of the true position from the straight segment of its leg after
    t_from (the target columns hold the corner the leg goes to)."""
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


def run(law, thruster, at_s, reconfigure):
    plant = {}
    if thruster:
        plant["azimuths.failures.scripted"] = [1, thruster, at_s, 0.0, 0.0]
    ov = {"plant": plant, "controller": {"law": law, "handling": "mrs"}}
    if not reconfigure:
        # the allocator is told nothing: it keeps commanding the lost thruster
        import csad_bringup.twin as tw
        orig = tw.failed_for_allocation
        tw.failed_for_allocation = lambda active: ()
        try:
            return twin.run(SIX, overrides=ov)
        finally:
            tw.failed_for_allocation = orig
    return twin.run(SIX, overrides=ov)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--laws", default="l1,npnv,nplv,ii")
    ap.add_argument("--at", type=float, default=80.0)
    ap.add_argument("--thrusters", default="0,1,2,3,4,5,6")
    ap.add_argument("--no-reconfigure", action="store_true")
    ap.add_argument("--figure", default=None, help="directory for thruster_failure_paths.png")
    args = ap.parse_args()
    thrusters = [int(v) for v in args.thrusters.split(",")]
    if 0 not in thrusters:
        thrusters = [0] + thrusters
    print(f"lab2 with six thrusters (twin), one thruster lost at t = {args.at} s, MRS, "
          f"allocator {'not ' if args.no_reconfigure else ''}reconfigured")
    print("| law | lost | completed | time (s) | time lost (s) | IAE | largest cross-track (m) "
          "| energy (J) |")
    print("|---|---|---|---|---|---|---|---|")
    paths = {}
    for li, law in enumerate(args.laws.split(",")):
        base = None
        for i in thrusters:
            t0 = time.perf_counter()
            r = run(law, i, args.at, not args.no_reconfigure)
            tot = r.metrics["total"]
            if i == 0:
                base = r.sim_time_s
            name = "none" if i == 0 else f"{i} {NAMES[i - 1]}"
            print(f"| {law} | {name} | {'yes' if r.completed else 'no'} | {r.sim_time_s:.1f} | "
                  f"{r.sim_time_s - base:+.1f} | {tot['iae']:.2f} | "
                  f"{cross_track(r.log, args.at):.3f} | {tot['energy']:.3f} |  "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
            if li == 0:
                paths[i] = r.log[:, 1:3].copy()
    if args.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axs = plt.subplots(2, 3, figsize=(12, 8), sharex=True, sharey=True)
        law = args.laws.split(",")[0]
        for ax, i in zip(axs.flat, [t for t in thrusters if t][:6]):
            ax.plot(paths[0][:, 1], paths[0][:, 0], color="0.7", lw=1.0, label="no failure")
            ax.plot(paths[i][:, 1], paths[i][:, 0], lw=1.0, label=f"{i} {NAMES[i - 1]} lost")
            ax.set_title(f"thruster {i} ({NAMES[i - 1]}) lost at {args.at:g} s")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        for ax in axs[-1]:
            ax.set_xlabel("y East (m)")
        for ax in axs[:, 0]:
            ax.set_ylabel("x North (m)")
        fig.suptitle(f"4-corner test, {law} with MRS, six thrusters (twin)")
        out = Path(args.figure)
        out.mkdir(parents=True, exist_ok=True)
        fig.savefig(out / "thruster_failure_paths.png", dpi=110, bbox_inches="tight")
        print(f"wrote {out / 'thruster_failure_paths.png'}")


if __name__ == "__main__":
    main()
