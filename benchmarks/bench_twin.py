"""Real-time factor of the offline twin (the full 4-corner test) and its per-stage cost.

Run (quiet machine):   python benchmarks/bench_twin.py
                       python benchmarks/bench_twin.py --stages      # + per-stage breakdown
                       python benchmarks/bench_twin.py --profile     # + cProfile top 25

The real-time factor is simulated time over wall time of ``csad_bringup.twin.run`` with
``log=False``, best of ``--repeat`` runs (default 3), CPU time beside it. ``--stages`` runs
once more with a timer around each core call (plant measure / advance, estimator, guidance,
controller, allocator, thrusters, metrics; the thrusters' step is taken out of the plant's
advance) and prints the exclusive cost per simulated step in microseconds; the rest (the
twin's own loop, the pose round trips, the log rows) is "loop". The timers add about 0.2 us a
call, so the stages' sum exceeds the untimed run's step by a little.
"""
from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

from csad_bringup import twin

CONFIGS = (("lab2", "l1", "mrs"), ("lab2", "npnv", "none"), ("lab2", "ii", "mrs+cg"),
           ("thesis_sim", "l1", "mrs"), ("lab1", "l1", "mrs"))


def run_once(profile, law, h, **kw):
    c0 = time.process_time()
    r = twin.run(profile, law=law, handling=h, log=False, **kw)
    return r, time.process_time() - c0


class StageTimer:
    """Exclusive wall time per stage: wrap a bound or class method; nested calls (the
    thrusters' step inside the plant's advance) are subtracted from their caller."""

    def __init__(self, clock=time.perf_counter):
        self.clock = clock
        self.total = {}
        self.calls = {}
        self._stack = []
        self._patched = []

    def wrap(self, owner, attr, stage):
        orig = getattr(owner, attr)
        pc = self.clock
        stack, total, calls = self._stack, self.total, self.calls
        total.setdefault(stage, 0.0)
        calls.setdefault(stage, 0)

        def timed(*a, **k):
            stack.append(0.0)
            t0 = pc()
            try:
                return orig(*a, **k)
            finally:
                dt = pc() - t0
                child = stack.pop()
                total[stage] += dt - child
                calls[stage] += 1
                if stack:
                    stack[-1] += dt
        self._patched.append((owner, attr, orig))
        setattr(owner, attr, timed)

    def undo(self):
        for owner, attr, orig in reversed(self._patched):
            setattr(owner, attr, orig)
        self._patched.clear()


def _bias(clock) -> float:
    """What the timer reads around a call that does nothing (s), to take off each call."""
    st = StageTimer(clock)

    class _N:
        def f(self):
            return None
    st.wrap(_N, "f", "x")
    n, o = 20000, _N()
    for _ in range(n):
        o.f()
    return st.total["x"] / n


def stages(profile, law, h, clock=time.perf_counter, untimed_us=None):
    """One run with every core call timed: {stage: us per simulated step}, the loop (the
    untimed run's step minus the stages, when ``untimed_us`` is given), timed step."""
    from csad_control.core import Controller
    from csad_estimator import core as ecore
    from csad_guidance.core import Guidance
    from csad_metrics.core import Metrics
    from csad_plant.core import Plant
    from csad_thrusters.allocation import Allocator
    from csad_thrusters.dynamics import ThrusterModel
    bias = _bias(clock)
    st = StageTimer(clock)
    st.wrap(Plant, "measure", "plant (mocap measure)")
    st.wrap(Plant, "advance", "plant (advance)")
    st.wrap(Plant, "command_thrusters", "thrusters (command)")
    st.wrap(Plant, "command", "plant (command)")
    st.wrap(ThrusterModel, "step", "thrusters (step)")
    st.wrap(Allocator, "allocate", "allocator")
    st.wrap(ecore.PoseEstimator, "step", "estimator")
    st.wrap(ecore.PoseEstimator, "set_applied_force", "estimator")
    st.wrap(Guidance, "step", "guidance")
    st.wrap(Controller, "command", "controller")
    st.wrap(Controller, "set_attained", "controller")
    st.wrap(Metrics, "update", "metrics")
    t0 = clock()
    try:
        r = twin.run(profile, law=law, handling=h, log=False)
    finally:
        st.undo()
    wall = clock() - t0
    n = max(1, int(round(r.sim_time_s * 100.0)))
    per = {k: 1e6 * (v - bias * st.calls[k]) / n for k, v in st.total.items() if st.calls[k]}
    ref = untimed_us if untimed_us is not None else 1e6 * wall / n
    per["loop (twin.run itself)"] = ref - sum(per.values())
    return r, per, 1e6 * wall / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stages", action="store_true", help="per-stage cost per step")
    ap.add_argument("--profile", action="store_true", help="cProfile of lab2 L1+MRS")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default=None, help="one configuration: profile,law,handling")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="the stage timer's clock: wall (a quiet machine) or this thread's CPU "
                         "time (under load; each reading costs more, taken off by calibration)")
    a = ap.parse_args()
    cfgs = CONFIGS if a.only is None else (tuple(a.only.split(",")),)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1, 5 min)")
    print("| configuration | simulated (s) | wall (s) | CPU (s) | real-time factor | "
          "us CPU / step |")
    print("|---|---|---|---|---|---|")
    untimed = {}
    for prof, law, h in cfgs:
        best = None
        for _ in range(max(1, a.repeat)):
            r, cpu = run_once(prof, law, h)
            if best is None or r.wall_time_s < best[0].wall_time_s:
                best = (r, cpu)
        r, cpu = best
        n = r.sim_time_s * 100.0
        untimed[(prof, law, h)] = 1e6 * (r.wall_time_s if a.clock == "wall" else cpu) / n
        print(f"| {prof} {law} {h} | {r.sim_time_s:.1f} | {r.wall_time_s:.2f} | {cpu:.2f} | "
              f"{r.rtf:.0f}x | {1e6 * cpu / n:.1f} |", flush=True)
    if a.stages:
        for prof, law, h in cfgs:
            clock = time.perf_counter if a.clock == "wall" else time.thread_time
            r, per, step_us = stages(prof, law, h, clock, untimed[(prof, law, h)])
            print(f"\nper-stage cost, {prof} {law} {h} (us {a.clock} per simulated 10 ms "
                  f"step; untimed run {untimed[(prof, law, h)]:.1f}, timed {step_us:.1f}):")
            for k, v in sorted(per.items(), key=lambda kv: -kv[1]):
                print(f"  {k:28s} {v:6.2f}")
    if a.profile:
        prof, law, h = cfgs[0]
        pr = cProfile.Profile()
        pr.enable()
        twin.run(prof, law=law, handling=h, log=False)
        pr.disable()
        print(f"\ncProfile, {prof} {law} {h}:")
        pstats.Stats(pr).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
