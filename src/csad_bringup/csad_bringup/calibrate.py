"""``ros2 run csad_bringup calibrate [--profile lab2] [--logs DIR]``

Compares the emulated Qualisys stream of a profile with the real 2017 logs, side by side: the
fraction of repeated samples, the distribution of freeze lengths (identical runs longer than a
capture hold), single-sample position steps, and the high-frequency noise (std of the second
difference of the distinct samples / sqrt(6)). The ``lab2`` profile's mocap defaults
(50 Hz capture, freeze rate and lengths, jump size) were set from this comparison.
"""
from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path

import numpy as np


def stream_stats(eta: np.ndarray, hold: int) -> dict:
    from csad_common.mclab import identical_runs
    same = np.all(np.abs(np.diff(eta, axis=0)) <= 1e-8, axis=1)
    runs = np.array(identical_runs(eta))
    freezes = runs[runs > hold + 1]
    distinct = eta[np.concatenate([[True], ~same])]
    steps = np.linalg.norm(np.diff(distinct[:, :2], axis=0), axis=1)
    d2 = np.diff(distinct[:, :2], n=2, axis=0)
    noise = np.std(d2, axis=0) / np.sqrt(6.0)
    return {"samples": len(eta), "repeated": float(same.mean()),
            "freezes_per_min": len(freezes) / (len(eta) / 6000.0),
            "freeze_len": (float(np.median(freezes)) if len(freezes) else 0.0,
                           int(freezes.max()) if len(freezes) else 0),
            "step_p99_mm": float(np.percentile(steps, 99) * 1000),
            "step_max_mm": float(steps.max() * 1000),
            "noise_mm": tuple(float(x) * 1000 for x in noise)}


def main(argv=None):
    from csad_common.cli import user_args
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="calibrate", description=__doc__.split("\n\n")[1])
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--logs", default=None, help="directory of the 2017 logs")
    ap.add_argument("--minutes", type=float, default=20.0, help="emulated stream length")
    args = ap.parse_args(argv)
    from csad_bringup.profiles import load_profile
    from csad_common.mclab import read_log

    from csad_plant.core import Plant
    logs_dir = Path(args.logs) if args.logs else next(
        (p / "shared/data/mclab_2017" for p in Path(__file__).resolve().parents
         if (p / "shared/data/mclab_2017").is_dir()), None)
    if logs_dir is None or not logs_dir.is_dir():
        print("calibrate: the 2017 logs were not found; give --logs DIR", file=sys.stderr)
        return 1
    real = [read_log(f).eta_ned for f in sorted(glob.glob(str(logs_dir / "*.tsv")))]
    prof = load_profile(args.profile)
    hold = max(1, round(prof.plant.dynamics.rate_hz / prof.plant.mocap.capture_rate_hz))
    r = stream_stats(np.vstack(real), 2)
    p = Plant(prof.plant)
    alloc = None
    if p.six:
        # CSAD's six thrusters (lab2): the generalized force through the profile's allocator
        from csad_thrusters.allocation import Allocator

        from csad_bringup.twin import allocator_config
        alloc = Allocator(allocator_config(prof.path))
    out = []
    n = int(args.minutes * 6000)
    for k in range(n):
        m, _ = p.measure()
        if m is not None:
            out.append(m.eta_ned)
        # a slow 4-corner-like motion: surge, then sway
        tau = (1.0 if (k // 6000) % 2 == 0 else 0.0, 0.6 if (k // 6000) % 2 else 0.0, 0.0)
        if alloc is None:
            p.command(tau, p.t)
        else:
            a = alloc.allocate(tau)
            p.command_thrusters(a.command_n, a.alpha_rad, p.t)
        p.advance()
    e = stream_stats(np.array(out), hold)
    rows = [("samples", r["samples"], e["samples"]),
            ("fraction of repeated samples", f"{r['repeated']:.3f}", f"{e['repeated']:.3f}"),
            ("freezes per minute", f"{r['freezes_per_min']:.2f}", f"{e['freezes_per_min']:.2f}"),
            ("freeze length (median, max samples)", r["freeze_len"], e["freeze_len"]),
            ("single-sample step p99 / max (mm)", f"{r['step_p99_mm']:.2f} / "
             f"{r['step_max_mm']:.2f}", f"{e['step_p99_mm']:.2f} / {e['step_max_mm']:.2f}"),
            ("noise std x, y (mm)", "%.3f, %.3f" % r["noise_mm"], "%.3f, %.3f" % e["noise_mm"])]
    print(f"{'':40s} {'real 2017 logs':>22s} {'emulated (' + args.profile + ')':>22s}")
    for name, a, b in rows:
        print(f"{name:40s} {str(a):>22s} {str(b):>22s}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
