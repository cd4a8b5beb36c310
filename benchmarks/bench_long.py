"""The cost as the work grows: a long twin run and a long lockstep DDS run (memory flat, time
linear).

The 4-corner test lasts about 280 s on lab2 with its 2 m square. Guidance ``size_m`` stops at
20 m (its range; 8 m: 586 s, 16 m: 980 s, twin L1 + MRS), so a longer test needs no code
change but the ``waypoints`` pattern: this script writes a copy of the profile with the 4-corner
square of side ``--size`` repeated ``--loops`` times as waypoints (and metrics ``max_time_s``
raised) and runs it - in the twin in this process
(``csad_bringup.twin.run`` with its progress callback) and through the graph
(``scripts/run_4corner.sh --profile FILE``), sampling every process' resident memory (RSS)
and the simulated time as the run goes. It prints memory at the start, middle and end and the
time per simulated minute early against late.

    python benchmarks/bench_long.py --twin                  # twin, about 1 hour simulated
    python benchmarks/bench_long.py --lockstep              # the DDS graph, about 1 hour
    python benchmarks/bench_long.py --twin --size 2 --loops 1 --max-time 400   # a short check

The twin runs with its log on (as ``ros2 run csad_bringup twin``: the log is the run's output
and grows with it, about 0.23 kB a step) and off (``--no-log``: only the cores' state).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import yaml

ROOT = Path(__file__).resolve().parents[1]
#: about one hour of the test on lab2 (L1 + MRS): the 20 m square three times (each about
#: 1180 s: 16 m took 980 s in the twin, about 49 s per metre of side)
SIZE_1H, LOOPS_1H = 20.0, 3


def long_profile(base: str, size_m: float, loops: int, max_time_s: float,
                 out_dir: Path) -> Path:
    """A copy of profile ``base`` whose test is the 4-corner square of side ``size_m`` (from
    the profile's origin) ``loops`` times over, as waypoints, with the time limit raised."""
    from csad_bringup.profiles import profile_path
    from csad_guidance.core import FOUR_CORNER_UNIT
    src = profile_path(base)
    doc = yaml.safe_load(src.read_text())
    g = doc.setdefault("/**/guidance", {}).setdefault("ros__parameters", {})
    ox, oy, opsi = g.get("origin", (0.0, 0.0, 0.0))
    pts = [FOUR_CORNER_UNIT[0]] + list(FOUR_CORNER_UNIT[1:]) * loops
    g["pattern"] = "waypoints"
    g["waypoints"] = [float(v) for px, py, pd in pts
                      for v in (ox + size_m * px, oy + size_m * py, opsi + pd)]
    doc.setdefault("/**/metrics", {}).setdefault("ros__parameters", {})["max_time_s"] = max_time_s
    dst = out_dir / f"{src.stem}_long.yaml"
    dst.write_text(yaml.safe_dump(doc, sort_keys=False))
    return dst


def rss_mb(procs) -> float:
    tot = 0
    for p in procs:
        try:
            tot += p.memory_info().rss
        except psutil.Error:
            pass
    return tot / 2 ** 20


def report(title, samples, *, per_proc=None, per_cpu=None, loads=None):
    """samples: (t_sim_s, cpu_s, wall_s, rss_mb) in time order; per_proc: name -> RSS (MB)
    samples; per_cpu: name -> (t_sim_s, cpu_s) samples; loads: 1-min load averages."""
    print(f"\n{title}")
    if len(samples) < 3:
        print("  too few samples")
        return
    n = len(samples)
    pick = {"start": samples[0], "middle": samples[n // 2], "end": samples[-1]}
    for k, s in pick.items():
        print(f"  {k:6s}: t_sim {s[0]:7.0f} s  wall {s[2]:7.1f} s  cpu {s[1]:7.1f} s  "
              f"RSS {s[3]:7.1f} MB")
    # time per simulated minute over the first and the last fifth of the run
    k = max(1, n // 5)

    def rate(a, b):
        dt = b[0] - a[0]
        return (60.0 * (b[1] - a[1]) / dt, 60.0 * (b[2] - a[2]) / dt) if dt > 0 else (0, 0)
    early, late = rate(samples[0], samples[k]), rate(samples[-1 - k], samples[-1])
    print(f"  per simulated minute: early {early[0]:.2f} s CPU / {early[1]:.2f} s wall, "
          f"late {late[0]:.2f} s CPU / {late[1]:.2f} s wall "
          f"(late/early CPU {late[0] / early[0] if early[0] else float('nan'):.3f})")
    dts, dtw = samples[-1][0] - samples[0][0], samples[-1][2] - samples[0][2]
    if dtw > 0:
        print(f"  real-time factor {dts / dtw:.2f}x ({dts:.0f} s simulated in {dtw:.0f} s wall)")
    print(f"  RSS end - start: {samples[-1][3] - samples[0][3]:+.1f} MB over "
          f"{samples[-1][0] - samples[0][0]:.0f} s simulated")
    if per_proc:
        print("  per process RSS (MB) start / middle / end:")
        for name, vals in sorted(per_proc.items()):
            if len(vals) >= 3:
                print(f"    {name:24s} {vals[0]:7.1f} {vals[len(vals) // 2]:7.1f} "
                      f"{vals[-1]:7.1f}  (max {max(vals):7.1f})")
    if per_cpu:
        print("  per process CPU per simulated minute (s) early / late (late/early):")
        for name, vals in sorted(per_cpu.items()):
            if name.startswith("ros2 run"):
                continue                # the launchers: no CPU
            vals = [v for v in vals if v[0] > 0.0]
            if len(vals) < 3:
                continue
            k = max(1, len(vals) // 5)

            def prate(a, b):
                dt = b[0] - a[0]
                return 60.0 * (b[1] - a[1]) / dt if dt > 0 else float("nan")
            e, l_ = prate(vals[0], vals[k]), prate(vals[-1 - k], vals[-1])
            print(f"    {name:24s} {e:7.3f} {l_:7.3f}  ({l_ / e if e else float('nan'):.3f})")
    if loads:
        print(f"  load average (1 min) over the run: min {min(loads):.2f} "
              f"mean {sum(loads) / len(loads):.2f} max {max(loads):.2f}")


def run_twin(profile_file: Path, log: bool, law: str, handling: str):
    from csad_bringup import twin
    me = psutil.Process()
    samples = []
    c0, w0 = time.process_time(), time.perf_counter()

    def prog(t_s, leg):
        if int(round(t_s)) % 30 == 0:
            samples.append((t_s, time.process_time() - c0, time.perf_counter() - w0,
                            rss_mb([me])))
    # the first sample at 30 s simulated: the profile loaded, the cores built
    r = twin.run(str(profile_file), law=law, handling=handling, log=log, progress=prog)
    samples.append((r.sim_time_s, time.process_time() - c0, time.perf_counter() - w0,
                    rss_mb([me])))
    t = r.metrics["total"]
    report(f"twin ({'log on' if log else 'log off'}): {r.sim_time_s:.0f} s simulated in "
           f"{r.wall_time_s:.1f} s ({r.rtf:.0f}x), completed {r.completed}, "
           f"IAE {t['iae']:.3f}, log {r.log.nbytes / 2 ** 20:.1f} MB", samples)
    return r


PROG_RE = re.compile(r"t = (\d+) s simulated")


def run_lockstep(profile_file: Path, law: str, handling: str, timeout_s: int, out: Path,
                 samples_csv: str | None = None):
    cmd = ["bash", str(ROOT / "scripts" / "run_4corner.sh"), "--profile", str(profile_file),
           "--controller", law, "--handling", handling, "--out", str(out), "--no-plots",
           "--timeout", str(timeout_s)]
    print("$ " + " ".join(cmd), flush=True)
    top = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           start_new_session=True)
    root = psutil.Process(top.pid)
    samples, per_proc, per_cpu, loads, csv_rows = [], {}, {}, [], []
    w0 = time.perf_counter()
    state = {"t_sim": 0.0, "lines": 0}

    def reader():
        for line in top.stdout:
            line = line.rstrip("\n")
            m = PROG_RE.search(line)
            if m:
                state["t_sim"] = float(m.group(1))
            state["lines"] += 1
            if not m or state["lines"] % 20 == 0:
                print("  | " + line, flush=True)
    th = threading.Thread(target=reader, daemon=True)
    th.start()
    try:
        while top.poll() is None:
            try:
                kids = root.children(recursive=True)
            except psutil.Error:
                kids = []
            nodes = [p for p in kids if _is_node(p)]
            cpu = 0.0
            for p in nodes:
                try:
                    ct = p.cpu_times()
                    cpu += ct.user + ct.system
                    if state["t_sim"] <= 0.0:
                        continue            # start-up: the per-process figures start with the test
                    per_proc.setdefault(_name(p), []).append(p.memory_info().rss / 2 ** 20)
                    per_cpu.setdefault(_name(p), []).append(
                        (state["t_sim"], ct.user + ct.system))
                    csv_rows.append((state["t_sim"], round(time.perf_counter() - w0, 2),
                                     _name(p).replace(" ", "_"), ct.user + ct.system,
                                     round(per_proc[_name(p)][-1], 2),
                                     os.getloadavg()[0]))
                except psutil.Error:
                    pass
            # while the test runs (the plant alive); the bag's evaluation afterwards is not it
            if any("csad_plant/plant" == _name(p) for p in nodes) and state["t_sim"] > 0.0:
                samples.append((state["t_sim"], cpu, time.perf_counter() - w0, rss_mb(nodes)))
                loads.append(os.getloadavg()[0])
            time.sleep(5.0)
    finally:
        if top.poll() is None:
            os.killpg(top.pid, 15)      # run_4corner's trap stops its nodes
            top.wait(60)
        th.join(5)
    print(f"run_4corner exit {top.returncode}")
    if samples_csv:
        # every 5 s sample of every node: t_sim_s, wall_s, process, cpu_s, rss_mb, load
        with open(samples_csv, "w") as f:
            f.write("t_sim_s,wall_s,process,cpu_s,rss_mb,load1\n")
            for row in csv_rows:
                f.write(",".join(str(v) for v in row) + "\n")
        print(f"samples: {samples_csv} ({len(csv_rows)} rows)")
    report(f"lockstep DDS graph (CPU summed over the nodes' processes; t_sim from the plant's "
           f"progress lines)", samples, per_proc=per_proc, per_cpu=per_cpu, loads=loads)
    return top.returncode


def _is_node(p) -> bool:
    try:
        cl = " ".join(p.cmdline())
    except psutil.Error:
        return False
    return ("python" in cl and ("csad_" in cl or "ros2" in cl) and "run_helpers" not in cl
            and "evaluate" not in cl and " plot" not in cl)


def _name(p) -> str:
    """``pkg/executable`` of a node's process (``ros2 run pkg exe`` for its launcher)."""
    try:
        cl = p.cmdline()
    except psutil.Error:
        return "?"
    for part in cl:
        if "/lib/csad_" in part:
            bits = part.split("/")
            return f"{bits[-2]}/{bits[-1]}"
    if "run" in cl and cl.index("run") + 2 < len(cl):
        i = cl.index("run")
        return f"ros2 run {cl[i + 1]} {cl[i + 2]}"
    return f"{p.name()}[{p.pid}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--twin", action="store_true")
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--controller", default="l1")
    ap.add_argument("--handling", default="mrs")
    ap.add_argument("--size", type=float, default=SIZE_1H, help="side of the square (m)")
    ap.add_argument("--loops", type=int, default=LOOPS_1H, help="times round the square")
    ap.add_argument("--max-time", type=float, default=5400.0, help="metrics max_time_s (s)")
    ap.add_argument("--no-log", action="store_true", help="the twin without its log only")
    ap.add_argument("--timeout", type=int, default=7200, help="run_4corner --timeout (s)")
    ap.add_argument("--out", default=None, help="run directory of the lockstep run")
    ap.add_argument("--samples", default=None, metavar="CSV",
                    help="lockstep: write every process' samples (t_sim, wall, CPU, RSS, load)")
    a = ap.parse_args()
    if not (a.twin or a.lockstep):
        ap.error("say --twin and/or --lockstep")
    tmp = Path(tempfile.mkdtemp(prefix="bench_long_"))
    try:
        pf = long_profile(a.profile, a.size, a.loops, a.max_time, tmp)
        print(f"profile {pf} ({a.loops} x the {a.size:g} m square as waypoints, max_time_s "
              f"{a.max_time:g}); load "
              f"{os.getloadavg()[0]:.2f}", flush=True)
        rc = 0
        if a.twin:
            for log in ((False,) if a.no_log else (True, False)):
                run_twin(pf, log, a.controller, a.handling)
        if a.lockstep:
            out = Path(a.out) if a.out else tmp / "run"
            rc = run_lockstep(pf, a.controller, a.handling, a.timeout, out, a.samples)
        return rc
    finally:
        if not a.out:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
