"""Per-thread CPU and context switches of every csad node process over an interval: the Python
main thread against the middleware's threads (Fast DDS: dds.shm.* receive, dds.ev.* events,
dds.udp.*). Run it beside a graph, e.g. in a second shell while `scripts/run_4corner.sh` or
`python benchmarks/bench_long.py --lockstep` runs.

CPU is read from /proc/PID/task/TID/schedstat (nanoseconds; stat's ticks are 10 ms), context
switches (voluntary + involuntary) from each thread's status. With ``--bag DIR`` (the run's bag,
whose metadata.yaml the recorder rewrites as it goes) the figures are also given per simulated
step (the bag's state/truth count over the interval): a main thread's context switches per step
against the node's deliveries per step (``bench_lockstep.py``) says whether its messages arrive
one wake-up each.

Run: python benchmarks/bench_threads.py [SECONDS] [--bag DIR] [--tag TEXT]   (default 60 s)
"""
import argparse
import os
import time
from pathlib import Path


def procs(tag=None):
    """{pid: executable} of the csad node processes (whose command line holds ``tag``)."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        exe = next((c.decode() for c in cmd if b"/lib/csad_" in c), None)
        if exe and (tag is None or tag.encode() in b" ".join(cmd)):
            out[int(pid)] = exe.rsplit("/", 1)[-1]
    return out


def threads(pid):
    """{tid: (comm, cpu_s, context_switches)}"""
    res = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        base = f"/proc/{pid}/task/{tid}"
        try:
            ns = int(Path(f"{base}/schedstat").read_text().split()[0])
            status = Path(f"{base}/status").read_text()
            comm = Path(f"{base}/comm").read_text().strip()
        except OSError:
            continue
        cs = sum(int(line.split()[1]) for line in status.splitlines() if "ctxt_switches" in line)
        res[int(tid)] = (comm, ns * 1e-9, cs)
    return res


def steps_in(bag):
    """The bag's state/truth messages so far (one a simulated step), or None."""
    if bag is None:
        return None
    import yaml
    try:
        info = yaml.safe_load((Path(bag) / "metadata.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return None
    return sum(int(t["message_count"]) for t in
               info["rosbag2_bagfile_information"]["topics_with_message_count"]
               if t["topic_metadata"]["name"].endswith("/state/truth"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seconds", nargs="?", type=float, default=60.0)
    ap.add_argument("--bag", default=None, help="the run's bag directory: figures per step")
    ap.add_argument("--tag", default=None,
                    help="only the processes whose command line holds this (e.g. the run's "
                         "directory; default: the bag's parent with --bag, else every csad node)")
    a = ap.parse_args()
    tag = a.tag or (str(Path(a.bag).resolve().parent) if a.bag else None)
    names = procs(tag)
    p0 = {pid: threads(pid) for pid in names}
    s0 = steps_in(a.bag)
    time.sleep(a.seconds)
    s1 = steps_in(a.bag)
    steps = (s1 - s0) if s0 is not None and s1 is not None and s1 > s0 else None
    print(f"per-thread CPU over {a.seconds:.0f} s of wall time (s of CPU; main = the Python "
          f"thread; load {os.getloadavg()[0]:.2f})"
          + (f"; {steps} simulated steps" if steps else ""))
    for pid, name in sorted(names.items(), key=lambda kv: kv[1]):
        try:
            t1 = threads(pid)
        except OSError:
            continue
        rows, cs = {}, {"main": 0, "dds": 0}
        for tid, (comm, cpu, nsw) in t1.items():
            c0 = p0.get(pid, {}).get(tid, (comm, 0.0, 0))
            key = "main" if tid == pid else comm
            rows[key] = rows.get(key, 0.0) + cpu - c0[1]
            cs["main" if tid == pid else "dds"] += nsw - c0[2]
        total = sum(rows.values())
        if total <= 0:
            continue
        top = sorted(rows.items(), key=lambda kv: -kv[1])
        print(f"  {name:12s} total {total:6.2f}  " + ", ".join(
            f"{k} {v:.2f} ({100 * v / total:.0f}%)" for k, v in top if v > 0.005))
        if steps:
            main_us = rows.get("main", 0.0) / steps * 1e6
            print(f"  {'':12s} per step: CPU {total / steps * 1e6:6.0f} us (main {main_us:.0f}); "
                  f"context switches main {cs['main'] / steps:.2f}, other threads "
                  f"{cs['dds'] / steps:.2f}")


if __name__ == "__main__":
    main()
