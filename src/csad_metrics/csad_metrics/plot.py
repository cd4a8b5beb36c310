"""``ros2 run csad_metrics plot <bag or run dir> [more ...] [-o DIR]``: PNG figures.

* ``path.png``: the 4-corner path (truth, or the estimate) with the ship's outline drawn along it
  (as the thesis' Figs. 3.4 and 4.3; outline scaled down to 1/6 so the square stays readable),
  the corners, every run on one figure;
* ``errors.png``: pose errors per DOF against the target;
* ``metrics.png``: the evolution of IAE, IAEW, IADC (Fig. 3.5);
* ``inputs.png``: applied (and desired) control inputs (Fig. 3.6).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from csad_common.bag import BagError
from csad_common.cli import user_args
from csad_model import ssa
from csad_model.frames import body_to_ned
from csad_model.timebase import ns_to_s

from .runlog import load_run

SHIP_L, SHIP_B = 2.578, 0.44


def ship_outline(x, y, psi, scale):
    """A drillship-like outline (bow pointed) at (x, y, psi) in NED, for a plot with East right
    and North up: returns (east, north) arrays."""
    L, B = SHIP_L * scale, SHIP_B * scale
    pts = np.array([[0.5 * L, 0.0], [0.3 * L, 0.5 * B], [-0.5 * L, 0.5 * B],
                    [-0.5 * L, -0.5 * B], [0.3 * L, -0.5 * B], [0.5 * L, 0.0]])
    dn, de = body_to_ned(psi, pts[:, 0], pts[:, 1])       # R(psi) on the outline's points
    return y + de, x + dn


def _t(ns):
    """Seconds of an array of integer-nanosecond stamps (csad_model.timebase.ns_to_s)."""
    return np.fromiter((ns_to_s(int(n)) for n in ns), dtype=float, count=len(ns))


def _panels(plt, ylabels):
    """A figure of three stacked time axes, labelled and gridded."""
    fig, axs = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for a, name in zip(axs, ylabels):
        a.set_ylabel(name)
        a.grid(True, alpha=0.3)
    axs[-1].set_xlabel("t (s)")
    return fig, axs


def _finish(plt, fig, axs, title, path, files):
    axs[0].legend(fontsize=8)
    axs[0].set_title(title)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    files.append(path)


def plot_runs(runs, out_dir: Path, labels=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out_dir.mkdir(parents=True, exist_ok=True)
    labels = labels or [r.name for r in runs]
    files = []
    # path
    fig, ax = plt.subplots(figsize=(7, 7))
    for run, lab in zip(runs, labels):
        key = "truth" if "truth" in run.series else "estimate"
        t, v = run.get(key)
        if not len(t):
            continue
        line, = ax.plot(v[:, 1], v[:, 0], lw=1.2, label=f"{lab} ({key})")
        step = max(1, len(t) // 40)
        for i in range(0, len(t), step):
            e, n = ship_outline(v[i, 0], v[i, 1], v[i, 2], 1 / 6)
            ax.plot(e, n, color=line.get_color(), lw=0.6, alpha=0.6)
        tt, tv = run.get("target")
        if len(tt):
            ax.plot(tv[:, 1], tv[:, 0], "k+", ms=12, mew=1.5)
    ax.set_xlabel("East y (m)")
    ax.set_ylabel("North x (m)")
    ax.set_title("4-corner test (ship outline scaled 1:6)")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    files.append(out_dir / "path.png")
    fig.savefig(files[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    # errors
    fig, axs = _panels(plt, ("x~ (m)", "y~ (m)", "psi~ (deg)"))
    for run, lab in zip(runs, labels):
        te, ve = run.get("estimate")
        tt, tv = run.get("target")
        if not len(te) or not len(tt):
            continue
        idx = np.searchsorted(tt, te, side="right") - 1
        ok = idx >= 0
        err = ve[ok, :3] - tv[idx[ok], :3]
        err[:, 2] = np.degrees(ssa(err[:, 2]))
        for i, a in enumerate(axs):
            a.plot(_t(te[ok]), err[:, i], lw=0.8, label=lab)
    _finish(plt, fig, axs, "Pose error against the target (estimated pose)",
            out_dir / "errors.png", files)
    # metrics
    fig, axs = _panels(plt, ("IAE", "IAEW", "IADC"))
    for run, lab in zip(runs, labels):
        if not (run.join and run.join.rows):
            continue
        rows = np.array(run.join.rows)
        for a, col in zip(axs, (2, 3, 4)):
            a.plot(rows[:, 0], rows[:, col], label=lab)
    _finish(plt, fig, axs, "Performance metrics (eqs. 2.89-2.91)", out_dir / "metrics.png",
            files)
    # inputs
    fig, axs = _panels(plt, ("X (N)", "Y (N)", "N (N m)"))
    for run, lab in zip(runs, labels):
        t, v = run.get("tau")
        td, vd = run.get("tau_desired")
        for i, a in enumerate(axs):
            if len(td) and len(runs) == 1:
                a.plot(_t(td), vd[:, i], lw=0.6, alpha=0.5, label=f"{lab} desired")
            if len(t):
                a.plot(_t(t), v[:, i], lw=0.9, label=f"{lab} applied")
    _finish(plt, fig, axs, "Control inputs", out_dir / "inputs.png", files)
    return files


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="plot", description="Plot recorded 4-corner runs.")
    ap.add_argument("runs", nargs="+", help="bags or run directories")
    ap.add_argument("-o", "--out", default=None, help="output directory (default: the first "
                    "run directory, or ./plots)")
    args = ap.parse_args(argv)
    runs = []
    for p in args.runs:
        try:
            r = load_run(Path(p))
        except BagError as exc:
            print(f"plot: {exc}", file=sys.stderr)
            return 1
        if r.error:
            print(f"plot: warning: {r.error}", file=sys.stderr)
        runs.append(r)
    first = Path(args.runs[0])
    out = Path(args.out) if args.out else (first if first.is_dir() and
                                            (first / "summary.json").exists() else Path("plots"))
    for f in plot_runs(runs, out):
        print(f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
