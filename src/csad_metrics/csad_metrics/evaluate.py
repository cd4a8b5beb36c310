"""``ros2 run csad_metrics evaluate <bag or run dir> [--summary summary.json]``

Recomputes IAE, IAEW, IADC (total and per leg) from a recorded bag with the live node's join and
core, prints them, and, where the run's ``summary.json`` is there, checks that they agree to
1e-9 (relative). Exit code 0 when they agree (or there is nothing to compare), 2 when not.
With the allocator's ``thrusters/command`` in the bag, the per-thruster thrust and azimuth IADC
and shaft energy (total and per leg, per thruster and summed) are recomputed and checked too
(unless the run's summary.json shows that the live node ran without ``node.thrusters``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csad_common.bag import BagError
from csad_common.cli import user_args

from .core import THRUSTER_KEYS
from .runlog import load_run

KEYS = ("iae", "iaew", "iadc", "energy")


def _differs(x, y, rel):
    return abs(x - y) > rel * max(abs(x), abs(y), 1e-300)


def _compare_thrusters(a: dict, b: dict, where: str, rel: float, out: list):
    """Per-thruster figures of two ThrusterTotals dicts (lists of six and their sums)."""
    for k in THRUSTER_KEYS:
        xs, ys = a[k], b[k]
        if len(xs) != len(ys):
            out.append((f"{where}.{k}", xs, ys))
            continue
        for i, (x, y) in enumerate(zip(xs, ys)):
            if _differs(x, y, rel):
                out.append((f"{where}.{k}[{i + 1}]", x, y))
        if _differs(a[k + "_total"], b[k + "_total"], rel):
            out.append((f"{where}.{k}_total", a[k + "_total"], b[k + "_total"]))


def compare(a: dict, b: dict, rel: float = 1e-9):
    """Differences between two metrics summaries beyond ``rel``: list of (key, a, b). The
    per-thruster figures (``thrusters``) are compared when either summary has them."""
    out = []
    for k in KEYS:
        x, y = a["total"][k], b["total"][k]
        if _differs(x, y, rel):
            out.append((f"total.{k}", x, y))
    for leg, la in a.get("legs", {}).items():
        lb = b.get("legs", {}).get(leg)
        if lb is None:
            out.append((f"legs.{leg}", "present", "missing"))
            continue
        for k in KEYS:
            x, y = la[k], lb[k]
            if _differs(x, y, rel):
                out.append((f"legs.{leg}.{k}", x, y))
    ta, tb = a.get("thrusters"), b.get("thrusters")
    if ta is None and tb is None:
        return out
    if ta is None or tb is None:
        out.append(("thrusters", "present" if ta else "missing", "present" if tb else "missing"))
        return out
    _compare_thrusters(ta["total"], tb["total"], "thrusters.total", rel, out)
    for leg, la in ta.get("legs", {}).items():
        lb = tb.get("legs", {}).get(leg)
        if lb is None:
            out.append((f"thrusters.legs.{leg}", "present", "missing"))
            continue
        _compare_thrusters(la, lb, f"thrusters.legs.{leg}", rel, out)
    return out


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="evaluate", description=__doc__.split("\n\n")[1])
    ap.add_argument("bag")
    ap.add_argument("--summary", default=None, help="summary.json to compare with")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    try:
        run = load_run(Path(args.bag))
    except BagError as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 1
    if run.error:
        print(f"evaluate: warning: {run.error}; evaluated what was readable", file=sys.stderr)
    s = run.join.summary()
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        t = s["metrics"]["total"]
        print(f"{run.name}: {'complete' if s['completed'] else 'incomplete'}, "
              f"{t['time_s']:.2f} s, IAE {t['iae']:.4f}, IAEW {t['iaew']:.4f}, "
              f"IADC {t['iadc']:.4f}, energy {t['energy']:.4f} J")
        for leg, lt in s["metrics"]["legs"].items():
            print(f"  leg {int(leg) + 1}: {lt['time_s']:7.2f} s  IAE {lt['iae']:8.4f}  "
                  f"IAEW {lt['iaew']:9.4f}  IADC {lt['iadc']:8.4f}")
        th = s["metrics"].get("thrusters")
        if th is not None:
            d = th["total"]
            print(f"  per thruster (ours, not the thesis'): thrust IADC "
                  f"{d['thrust_iadc_n_total']:.4f} N, azimuth IADC "
                  f"{d['azimuth_iadc_rad_total']:.4f} rad, shaft energy "
                  f"{d['shaft_energy_j_total']:.4f} J")
            for i in range(len(d["thrust_iadc_n"])):
                print(f"    thruster {i + 1}: thrust IADC {d['thrust_iadc_n'][i]:9.4f} N  "
                      f"azimuth IADC {d['azimuth_iadc_rad'][i]:7.4f} rad  "
                      f"shaft energy {d['shaft_energy_j'][i]:9.4f} J")
        if run.join.refused_future_total:
            print(f"  refused {run.join.refused_future_total} messages stamped ahead of the "
                  f"recorder's clock (last: {run.join.last_refusal})")
        if run.join.refused_invalid_total:
            print(f"  refused {run.join.refused_invalid_total} invalid messages (last: "
                  f"{run.join.last_refusal})")
    ref = None
    if args.summary:
        ref = json.loads(Path(args.summary).read_text())
    elif run.summary is not None:
        ref = run.summary
    if ref is None:
        return 0
    diffs = compare(s["metrics"], ref["metrics"])
    if diffs:
        print("evaluate: DISAGREES with the live summary:", file=sys.stderr)
        for k, a, b in diffs:
            print(f"  {k}: bag {a!r} vs live {b!r}", file=sys.stderr)
        return 2
    print("agrees with the live summary to 1e-9 (relative)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
