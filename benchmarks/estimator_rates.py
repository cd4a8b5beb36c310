"""Lab-style pose streams at 20, 50, 100 and 200 Hz capture, replayed with no flags.

Each stream is the Qualisys emulation of a closed-loop 4-corner run on the lab2 profile (the
twin; the run's own estimator knows the rate), 200 s, with one kind of fault or all of them:
freezes of 0.2-3 s, 2 cm single-capture jumps, one 0.5 s drop-out at 100 s. The recorded
stream then goes through a fresh estimator of kind thesis with no other configuration
(``capture_rate_hz: auto``), as ``ros2 run csad_estimator replay BAG`` does, once per derivative
filter (``--derivative``; both by default, one table each: ``tracking``, the default per-capture
tracking filter, and ``smoothing``, the thesis' eqs. 4.4-4.7), and is compared with the truth
after the first 10 s. Printed per row: the learned capture rate, the worst velocity error over the
seeds (surge and sway mm/s, yaw mrad/s), the largest velocity change per 100 Hz sample against
Table 4.3's limits, freezes detected against injected, and the same stream with the capture rate
pinned at 50 Hz (the old replay default, locked) for contrast.

Run: python benchmarks/estimator_rates.py [--seeds N] [--derivative tracking|smoothing|both]
"""
import argparse

import numpy as np

from csad_bringup import twin
from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_model.config import build

KINDS = {
    "freezes": {"freeze_rate": 0.05, "freeze_min_s": 0.2, "freeze_max_s": 3.0},
    "jumps": {"jump_rate": 0.1, "jump_size_m": 0.02},
    "dropout": {"scripted": [3, 100.0, 0.5, 0.0]},
}
KINDS["all"] = {**KINDS["freezes"], **KINDS["jumps"], **KINDS["dropout"]}
BASE = {"freeze_rate": 0.0, "jump_rate": 0.0, "dropout_rate": 0.0}


def lab_stream(capture, faults, seed, t_end=200.0):
    rec = []
    counts = {}

    def hook(_k, parts):
        p = parts["plant"]
        orig = p.measure

        def measure():
            r = orig()
            rec.append((p.t, None if r[0] is None else r[0].eta_ned, p.nu))
            return r
        p.measure = measure
        counts["mocap"] = p.mocap
    ov = {"plant": {"seed": seed, "mocap.capture_rate_hz": capture,
                    **{f"mocap.faults.{k}": v for k, v in {**BASE, **faults}.items()}},
          "estimator": {"capture_rate_hz": capture}}
    twin.run("lab2", max_time_s=t_end, log=False, hooks={0: hook}, overrides=ov)
    return rec, dict(counts["mocap"].counts)


def replay(data, overrides):
    est = make_estimator(build(EstimatorConfig, overrides))
    err, step, prev = [], [], None
    for t, m, nu in data:
        if m is None:
            continue
        e = est.step(t, m)
        if not e.answered:
            continue
        v = np.array(e.nu_body)
        if t > 10.0:
            err.append(np.abs(v - nu))
        if prev is not None:
            step.append(np.abs(v - prev[1]) * 0.01 / (t - prev[0]))
        prev = (t, v)
    return est, np.max(err, axis=0), np.max(step, axis=0)


def main():
    ap = argparse.ArgumentParser(description="estimator: max velocity error at 20/50/100/200 Hz "
                                 "capture, every fault kind, no flags")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--derivative", choices=("tracking", "smoothing", "both"), default="both",
                    help="derivative filter of kind thesis (default: both, a table each)")
    args = ap.parse_args()
    derivs = ("tracking", "smoothing") if args.derivative == "both" else (args.derivative,)
    lim = np.array(EstimatorConfig().accel_limit)
    rows = {d: [] for d in derivs}
    worst = {d: np.zeros(3) for d in derivs}
    for capture in (20.0, 50.0, 100.0, 200.0):
        for kind, faults in KINDS.items():
            acc = {d: dict(e=np.zeros(3), s=np.zeros(3), p=np.zeros(3), learned=[], found=0)
                   for d in derivs}
            injected = 0
            for seed in range(1, args.seeds + 1):
                data, counts = lab_stream(capture, faults, seed)
                injected += counts["freeze"]
                for d in derivs:
                    a = acc[d]
                    est, err, step = replay(data, {"derivative": d})
                    _, err_p, _ = replay(data, {"derivative": d, "capture_rate_hz": 50.0,
                                                "capture_rate_lock": True})
                    a["e"], a["s"] = np.maximum(a["e"], err), np.maximum(a["s"], step)
                    a["p"] = np.maximum(a["p"], err_p)
                    a["learned"].append(est.learner.stream_rate_hz or float("nan"))
                    a["found"] += est.counters.freezes
            for d in derivs:
                a = acc[d]
                worst[d] = np.maximum(worst[d], a["e"])
                r = a["s"] / lim
                e, p = a["e"] * 1e3, a["p"] * 1e3
                row = (f"| {capture:.0f} | {kind} | {min(a['learned']):.1f}-"
                       f"{max(a['learned']):.1f} | {e[0]:.1f}, {e[1]:.1f}, {e[2]:.1f} | "
                       f"{r[0]:.3f}, {r[1]:.3f}, {r[2]:.3f} | {a['found']} / {injected} | "
                       f"{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f} |")
                rows[d].append(row)
                print(f"[{d}] {row}", flush=True)
    for d in derivs:
        print(f"\nderivative {d}: seeds 1..{args.seeds}, 200 s each; errors: worst over the "
              "seeds after 10 s")
        print("| capture (Hz) | faults | learned (Hz) | max error u, v (mm/s), r (mrad/s) | "
              "max change per sample / Table 4.3 limit (u, v, r) | freezes found / injected | "
              "pinned 50 Hz: max error u, v, r |")
        print("|---|---|---|---|---|---|---|")
        print("\n".join(rows[d]))
        w = worst[d] * 1e3
        print(f"worst over every row ({d}): {w[0]:.1f} mm/s surge, {w[1]:.1f} mm/s sway, "
              f"{w[2]:.1f} mrad/s yaw (aim: 12, 12, 12)")


if __name__ == "__main__":
    main()
