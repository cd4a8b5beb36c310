"""Bit-identity harness of the offline twin: a hash of every run's per-step log, metrics,
faults and diagnostics over laws x handlings on lab2 (six thrusters), thesis_sim and lab1,
mocap faults on. Speed work on the cores must leave every hash unchanged.

    python benchmarks/twin_hashes.py --write /tmp/twin_hashes.json   # before a change
    python benchmarks/twin_hashes.py --check /tmp/twin_hashes.json   # after it (exit 1: differs)

``--short`` runs the cross product for 60 s simulated (default 150 s) and the full runs anyway.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

from csad_bringup import twin

LAWS = ("npnv", "nplv", "l1", "ii")
HANDLINGS = ("none", "mrs", "cg", "mrs+cg")
#: thesis_sim has no mocap faults of its own: switch some on
FAULTS_ON = {"mocap.faults.freeze_rate": 0.05, "mocap.faults.jump_rate": 0.05,
             "mocap.faults.dropout_rate": 0.02}


def configs(span_s):
    out = []
    for law in LAWS:
        for h in HANDLINGS:
            out.append((f"lab2 {law} {h}", "lab2", law, h, span_s, {}))
    for law, h in (("npnv", "none"), ("l1", "mrs"), ("ii", "cg"), ("nplv", "mrs+cg")):
        out.append((f"thesis_sim {law} {h} faults", "thesis_sim", law, h, span_s,
                    {"plant": dict(FAULTS_ON)}))
    for law, h in (("l1", "mrs"), ("npnv", "cg")):
        out.append((f"lab1 {law} {h}", "lab1", law, h, span_s, {}))
    out.append(("lab2 l1 mrs dropouts", "lab2", "l1", "mrs", span_s,
                {"plant": {"mocap.faults.dropout_rate": 0.05}}))
    out.append(("lab2 l1 mrs observer", "lab2", "l1", "mrs", span_s,
                {"estimator": {"kind": "observer"}}))
    out.append(("lab2 l1 mrs smoothing", "lab2", "l1", "mrs", span_s,
                {"estimator": {"derivative": "smoothing"}}))
    # the full 4-corner runs (the headline numbers)
    out.append(("lab2 l1 mrs FULL", "lab2", "l1", "mrs", None, {}))
    out.append(("lab2 default FULL", "lab2", None, None, None, {}))
    out.append(("thesis_sim l1 mrs FULL faults", "thesis_sim", "l1", "mrs", None,
                {"plant": dict(FAULTS_ON)}))
    return out


def digest(r) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(r.log, dtype=float).tobytes())
    h.update(json.dumps({"m": r.metrics, "mt": r.metrics_truth, "mr": r.metrics_reference,
                         "sw": r.leg_switch_steps, "f": r.faults, "e": r.estimator,
                         "c": r.controller, "done": r.completed, "t": r.sim_time_s},
                        sort_keys=True, default=repr).encode())
    return h.hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write")
    g.add_argument("--check")
    ap.add_argument("--short", action="store_true")
    a = ap.parse_args()
    span = 60.0 if a.short else 150.0
    got = {}
    cpu0 = time.process_time()
    for name, prof, law, h, t_end, ov in configs(span):
        r = twin.run(prof, law=law, handling=h, max_time_s=t_end, overrides=ov or None)
        got[name] = digest(r)
        print(f"{name:34s} {got[name][:16]}  t={r.sim_time_s:7.1f} s  "
              f"IAE={r.metrics['total']['iae']:.4f}", flush=True)
    print(f"cpu {time.process_time() - cpu0:.1f} s")
    if a.write:
        with open(a.write, "w") as f:
            json.dump(got, f, indent=1)
        return 0
    with open(a.check) as f:
        ref = json.load(f)
    bad = [k for k in ref if ref[k] != got.get(k)]
    print("IDENTICAL" if not bad else f"DIFFERENT: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
