"""The cost as the work grows: a long twin run and a long lockstep DDS run (memory flat, time
linear).

The 4-corner test lasts about 280 s on lab2 with its 2 m square; a bigger square makes it last
longer with no code change: this script writes a copy of the profile with guidance ``size_m``
(and metrics ``max_time_s``) changed and runs it - in the twin in this process
(``csad_bringup.twin.run`` with its progress callback) and through the graph
(``scripts/run_4corner.sh --profile FILE``), sampling every process' resident memory (RSS)
and the simulated time as the run goes. It prints memory at the start, middle and end and the
time per simulated minute early against late.

    python benchmarks/bench_long.py --twin                  # twin, about 1 hour simulated
    python benchmarks/bench_long.py --lockstep              # the DDS graph, about 1 hour
    python benchmarks/bench_long.py --twin --size 3 --max-time 400    # a short check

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
import time
from pathlib import Path

import psutil
import yaml

ROOT = Path(__file__).resolve().parents[1]
#: guidance size_m (m) for about one hour of the 4-corner test on lab2 (measured with the twin,
#: L1 + MRS, seed of the profile: see the README's benchmark table)
SIZE_1H = 16.0


def long_profile(base: str, size_m: float, max_time_s: float, out_dir: Path) -> Path:
    """A copy of profile ``base`` with the square's side and the test's time limit changed."""
    from csad_bringup.profiles import profile_path
    src = profile_path(base)
    doc = yaml.safe_load(src.read_text())
    doc.setdefault("/**/guidance", {}).setdefault("ros__parameters", {})["size_m"] = size_m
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


def report(title, samples, *, per_proc=None):
    """samples: (t_sim_s, cpu_s, wall_s, rss_mb) in time order."""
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
    print(f"  RSS end - start: {samples[-1][3] - samples[0][3]:+.1f} MB over "
          f"{samples[-1][0] - samples[0][0]:.0f} s simulated")
    if per_proc:
        print("  per process RSS (MB) start / middle / end:")
        for name, vals in sorted(per_proc.items()):
            if len(vals) >= 3:
                print(f"    {name:24s} {vals[0]:7.1f} {vals[len(vals) // 2]:7.1f} "
                      f"{vals[-1]:7.1f}")


def run_twin(profile_file: Path, log: bool, law: str, handling: str):
    from csad_bringup import twin
    me = psutil.Process()
    samples = []
    c0, w0 = time.process_time(), time.perf_counter()

    def prog(t_s, leg):
        if int(round(t_s)) % 30 == 0:
            samples.append((t_s, time.process_time() - c0, time.perf_counter() - w0,
                            rss_mb([me])))
    samples.append((0.0, 0.0, 0.0, rss_mb([me])))
    r = twin.run(str(profile_file), law=law, handling=handling, log=log, progress=prog)
    samples.append((r.sim_time_s, time.process_time() - c0, time.perf_counter() - w0,
                    rss_mb([me])))
    t = r.metrics["total"]
    report(f"twin ({'log on' if log else 'log off'}): {r.sim_time_s:.0f} s simulated in "
           f"{r.wall_time_s:.1f} s ({r.rtf:.0f}x), completed {r.completed}, "
           f"IAE {t['iae']:.3f}, log {r.log.nbytes / 2 ** 20:.1f} MB", samples)
    return r


PROG_RE = re.compile(r"t = (\d+) s simulated")


def run_lockstep(profile_file: Path, law: str, handling: str, timeout_s: int, out: Path):
    cmd = ["bash", str(ROOT / "scripts" / "run_4corner.sh"), "--profile", str(profile_file),
           "--controller", law, "--handling", handling, "--out", str(out), "--no-plots",
           "--timeout", str(timeout_s)]
    print("$ " + " ".join(cmd), flush=True)
    top = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           start_new_session=True)
    root = psutil.Process(top.pid)
    samples, per_proc = [], {}
    w0 = time.perf_counter()
    t_sim = 0.0
    os.set_blocking(top.stdout.fileno(), False)
    buf = ""
    next_sample = 0.0
    try:
        while True:
            chunk = top.stdout.read() or ""
            if chunk:
                buf += chunk
                *lines, buf = buf.split("\n")
                for line in lines:
                    m = PROG_RE.search(line)
                    if m:
                        t_sim = float(m.group(1))
                    if not m or len(samples) % 10 == 0:
                        print("  | " + line, flush=True)
            done = top.poll() is not None
            now = time.perf_counter() - w0
            if now >= next_sample or done:
                next_sample = now + 5.0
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
                        per_proc.setdefault(_name(p), []).append(p.memory_info().rss / 2 ** 20)
                    except psutil.Error:
                        pass
                if nodes and t_sim > 0.0 and not done:
                    samples.append((t_sim, cpu, now, rss_mb(nodes)))
            if done:
                break
            time.sleep(0.2)
    finally:
        if top.poll() is None:
            os.killpg(top.pid, 15)
            top.wait(30)
    print(f"run_4corner exit {top.returncode}")
    report(f"lockstep DDS graph (CPU summed over the nodes' processes; t_sim from the plant's "
           f"progress lines)", samples, per_proc=per_proc)
    return top.returncode


def _is_node(p) -> bool:
    try:
        cl = " ".join(p.cmdline())
    except psutil.Error:
        return False
    return "python" in cl and ("csad_" in cl or "ros2" in cl) and "run_helpers" not in cl


def _name(p) -> str:
    try:
        cl = p.cmdline()
    except psutil.Error:
        return "?"
    for part in cl:
        if "/lib/csad_" in part or part.startswith("csad_"):
            return part.rsplit("/", 2)[-2] + "/" + part.rsplit("/", 1)[-1]
    return f"{p.name()}[{p.pid}]"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--twin", action="store_true")
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--controller", default="l1")
    ap.add_argument("--handling", default="mrs")
    ap.add_argument("--size", type=float, default=SIZE_1H, help="guidance size_m (m)")
    ap.add_argument("--max-time", type=float, default=5400.0, help="metrics max_time_s (s)")
    ap.add_argument("--no-log", action="store_true", help="the twin without its log only")
    ap.add_argument("--timeout", type=int, default=7200, help="run_4corner --timeout (s)")
    ap.add_argument("--out", default=None, help="run directory of the lockstep run")
    a = ap.parse_args()
    if not (a.twin or a.lockstep):
        ap.error("say --twin and/or --lockstep")
    tmp = Path(tempfile.mkdtemp(prefix="bench_long_"))
    try:
        pf = long_profile(a.profile, a.size, a.max_time, tmp)
        print(f"profile {pf} (size_m {a.size}, max_time_s {a.max_time}); load "
              f"{os.getloadavg()[0]:.2f}", flush=True)
        rc = 0
        if a.twin:
            for log in ((False,) if a.no_log else (True, False)):
                run_twin(pf, log, a.controller, a.handling)
        if a.lockstep:
            out = Path(a.out) if a.out else tmp / "run"
            rc = run_lockstep(pf, a.controller, a.handling, a.timeout, out)
        return rc
    finally:
        if not a.out:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
