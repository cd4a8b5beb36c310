"""Single-failure study (issue 17, the DP class-2 question: does one failure cause a drift-off?)
with the offline twin and CSAD's six thrusters: the test-only profile
tests/thrusters/lab2_six.yaml (lab2 with ``thrusters.model: six``; every shipped profile keeps
the generalized force), each thruster lost for good at ``--at`` seconds (mid-leg 2 at 80 s),
for each law with MRS; the allocator is reconfigured from the plant's failure report (as the
allocator node is from ``csad/thrusters``), or not with ``--no-reconfigure``.

The study itself is ``ros2 run csad_bringup campaign --study thruster-failure`` (the Dask
study engine, csad_bringup/study_failure.py, the same measures); this script runs the same
cases one after the other in one process, and adds ``--no-reconfigure`` (the allocator is not
told of the failure: what reconfiguration buys).

Columns: completed, test time, time lost against the same law without a failure, IAE (target,
estimated pose), largest excursion of the true pose from its leg's track after the failure
(study_failure.excursion; the no-failure row gives the baseline), recovery time
(study_failure.recovery_time), energy. ``--figure`` writes the six paths of the first law
(thruster_failure_paths.png).

Run: python benchmarks/thrusters_in_twin.py [--laws npnv,l1,ii] [--at 80]
     [--thrusters 0,1,2,3,4,5,6] [--no-reconfigure] [--figure DIR]     (thruster 0 = none)
"""
import argparse
import time
from pathlib import Path

from csad_bringup import twin
from csad_bringup.study_failure import LAWS, log_outcome
from csad_thrusters.config import NAMES

SIX = str(Path(__file__).resolve().parents[1] / "tests" / "thrusters" / "lab2_six.yaml")


def run(law, thruster, at_s, reconfigure):
    plant = {}
    if thruster:
        plant["azimuths.failures.scripted"] = [1, thruster, at_s, 0.0, 0.0]
    handling = next((h for _, lw, h in LAWS if lw == law), "mrs")   # the study's: NP-NV none
    ov = {"plant": plant, "controller": {"law": law, "handling": handling}}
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
    ap.add_argument("--laws", default="npnv,l1,ii")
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
    print("| law | lost | completed | time (s) | time lost (s) | IAE | largest excursion (m) "
          "| heading (deg) | recovery (s) | energy |")
    print("|---|---|---|---|---|---|---|---|---|---|")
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
            lo = log_outcome(r.log, args.at)
            rec = "-" if lo["recovery_s"] is None else f"{lo['recovery_s']:.1f}"
            print(f"| {law} | {name} | {'yes' if r.completed else 'no'} | {r.sim_time_s:.1f} | "
                  f"{r.sim_time_s - base:+.1f} | {tot['iae']:.2f} | {lo['excursion_m']:.3f} | "
                  f"{lo['excursion_deg']:.2f} | {rec} | {tot['energy']:.3f} |  "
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
