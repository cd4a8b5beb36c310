"""``ros2 run csad_bringup campaign [--seeds N] [--jobs J] [--out DIR]``: the thesis campaign.

Runs, with the offline twin, Monte Carlo over N seeds:

* Table 3.3 (simulation, profile ``thesis_sim``): NP-NV, L1, L1-MRS, I&I, I&I-MRS;
* Table 4.7 (lab session 2, profile ``lab2``, estimator in the loop, lab-like mocap faults):
  NP-NV, L1, L1-MRS, L1-MRS with high limits [5, 5, 3], L1-CG (against the target, the
  headline, and against the governed reference);

and writes ``campaign.md`` and ``campaign.csv`` (mean and standard deviation) beside the
thesis' figures, with a comparison plot. Uses J processes (default: the cores).
"""
from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

# (table, label, profile, law, handling, controller overrides, thesis IAE, IAEW, IADC)
CASES = [
    ("3.3", "NP-NV", "thesis_sim", "npnv", "none", {}, (101, 1149, 43)),
    ("3.3", "L1 unconstr.", "thesis_sim", "l1", "none", {}, (85, 1352, 62)),
    ("3.3", "L1 MRS", "thesis_sim", "l1", "mrs", {}, (86, 1442, 41)),
    ("3.3", "I&I unconstr.", "thesis_sim", "ii", "none", {}, (70, 1410, 61)),
    ("3.3", "I&I MRS", "thesis_sim", "ii", "mrs", {}, (75, 2052, 46)),
    ("4.7", "NP-NV", "lab2", "npnv", "none", {}, (79, 505, 107)),
    ("4.7", "L1 unconstr.", "lab2", "l1", "none", {}, (76, 614, 127)),
    ("4.7", "L1 MRS", "lab2", "l1", "mrs", {}, (81, 562, 97)),
    ("4.7", "L1 MRS high", "lab2", "l1", "mrs", {"mrs.sat_m": [5.0, 5.0, 3.0]}, (78, 729, 115)),
    ("4.7", "L1 CG", "lab2", "l1", "cg", {}, (23, 64, 153)),
]


def _one(args):
    idx, seed, max_time = args
    from .twin import run
    table, label, profile, law, handling, ctl, _ = CASES[idx]
    r = run(profile, law=law, handling=handling, seed=seed, max_time_s=max_time, log=False,
            overrides={"controller": dict(ctl)} if ctl else None)
    t = r.metrics["total"]
    ref = r.metrics_reference["total"] if r.metrics_reference else None
    return {"idx": idx, "seed": seed, "completed": r.completed, "time_s": r.sim_time_s,
            "iae": t["iae"], "iaew": t["iaew"], "iadc": t["iadc"],
            "iae_ref": ref["iae"] if ref else None, "iaew_ref": ref["iaew"] if ref else None,
            "wall_s": r.wall_time_s}


def _ms(vals):
    vals = [v for v in vals if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return f"{vals[0]:.1f}"
    return f"{statistics.mean(vals):.1f} ± {statistics.stdev(vals):.1f}"


def run_campaign(seeds, jobs, out: Path, max_time=1500.0, cases=None, progress=print):
    out.mkdir(parents=True, exist_ok=True)
    idxs = cases if cases is not None else list(range(len(CASES)))
    work = [(i, s, max_time) for i in idxs for s in seeds]
    results = []
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = [ex.submit(_one, w) for w in work]
        for n, f in enumerate(as_completed(futs), 1):
            r = f.result()
            results.append(r)
            c = CASES[r["idx"]]
            progress(f"[{n}/{len(work)}] Table {c[0]} {c[1]:14s} seed {r['seed']}: IAE "
                     f"{r['iae']:.1f} IAEW {r['iaew']:.1f} IADC {r['iadc']:.1f} "
                     f"({'complete' if r['completed'] else 'INCOMPLETE'}, {r['time_s']:.0f} s) "
                     f"[{time.monotonic() - t0:.0f} s]")
    with open(out / "campaign.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["table", "controller", "profile", "law", "handling", "seed", "completed",
                    "time_s", "iae", "iaew", "iadc", "iae_vs_eta_i", "iaew_vs_eta_i"])
        for r in sorted(results, key=lambda r: (r["idx"], r["seed"])):
            c = CASES[r["idx"]]
            w.writerow([c[0], c[1], c[2], c[3], c[4], r["seed"], r["completed"],
                        f"{r['time_s']:.2f}", f"{r['iae']:.4f}", f"{r['iaew']:.4f}",
                        f"{r['iadc']:.4f}", r["iae_ref"] or "", r["iaew_ref"] or ""])
    lines = [f"Monte Carlo over seeds {', '.join(map(str, seeds))} (mean ± standard deviation); "
             "thesis values in parentheses.", ""]
    for table in ("3.3", "4.7"):
        lines += [f"### Table {table}", "",
                  "| controller | completed | time (s) | IAE | IAEW | IADC | IAE vs eta_i | "
                  "IAEW vs eta_i |", "|---|---|---|---|---|---|---|---|"]
        for i in idxs:
            c = CASES[i]
            if c[0] != table:
                continue
            rs = [r for r in results if r["idx"] == i]
            done = sum(r["completed"] for r in rs)
            th = c[6]
            lines.append(
                f"| {c[1]} | {done}/{len(rs)} | {_ms([r['time_s'] for r in rs])} | "
                f"{_ms([r['iae'] for r in rs])} ({th[0]}) | {_ms([r['iaew'] for r in rs])} "
                f"({th[1]}) | {_ms([r['iadc'] for r in rs])} ({th[2]}) | "
                f"{_ms([r['iae_ref'] for r in rs])} | {_ms([r['iaew_ref'] for r in rs])} |")
        lines.append("")
    md = "\n".join(lines)
    (out / "campaign.md").write_text(md)
    _plot(results, out)
    return md


def _plot(results, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.5))
    idxs = sorted({r["idx"] for r in results})
    labels = [f"{CASES[i][0]} {CASES[i][1]}" for i in idxs]
    for ax, key, k in zip(axs, ("iae", "iaew", "iadc"), range(3)):
        ours = [statistics.mean([r[key] for r in results if r["idx"] == i]) for i in idxs]
        theirs = [CASES[i][6][k] for i in idxs]
        x = range(len(idxs))
        ax.bar([v - 0.2 for v in x], ours, 0.4, label="csad-dp (mean)")
        ax.bar([v + 0.2 for v in x], theirs, 0.4, label="thesis")
        ax.set_xticks(list(x))
        ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=8)
        ax.set_title(key.upper())
        ax.grid(True, axis="y", alpha=0.3)
    axs[0].legend()
    fig.tight_layout()
    fig.savefig(out / "campaign.png", dpi=110)
    plt.close(fig)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    ap = argparse.ArgumentParser(prog="campaign", description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=int, default=5, help="Monte Carlo seeds (1..N)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="runs/campaign")
    ap.add_argument("--max-time", type=float, default=1500.0)
    args = ap.parse_args(argv)
    md = run_campaign(list(range(1, args.seeds + 1)), args.jobs, Path(args.out), args.max_time)
    print()
    print(md)
    print(f"written: {args.out}/campaign.md, campaign.csv, campaign.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
