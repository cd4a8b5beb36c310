"""``ros2 run csad_metrics evaluate <bag or run dir> [--summary summary.json]``

Recomputes IAE, IAEW, IADC (total and per leg) from a recorded bag with the live node's join and
core, prints them, and, where the run's ``summary.json`` is there, checks that they agree to
1e-9 (relative). Exit code 0 when they agree (or there is nothing to compare), 2 when not.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csad_common.bag import BagError

from .runlog import load_run

KEYS = ("iae", "iaew", "iadc", "energy")


def compare(a: dict, b: dict, rel: float = 1e-9):
    """Differences between two metrics summaries beyond ``rel``: list of (key, a, b)."""
    out = []
    for k in KEYS:
        x, y = a["total"][k], b["total"][k]
        if abs(x - y) > rel * max(abs(x), abs(y), 1e-300):
            out.append((f"total.{k}", x, y))
    for leg, la in a.get("legs", {}).items():
        lb = b.get("legs", {}).get(leg)
        if lb is None:
            out.append((f"legs.{leg}", "present", "missing"))
            continue
        for k in KEYS:
            x, y = la[k], lb[k]
            if abs(x - y) > rel * max(abs(x), abs(y), 1e-300):
                out.append((f"legs.{leg}.{k}", x, y))
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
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
        if run.join.refused_future_total:
            print(f"  refused {run.join.refused_future_total} messages stamped ahead of the "
                  f"recorder's clock (last: {run.join.last_refusal})")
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
