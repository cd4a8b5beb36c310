"""Per-thread CPU of every csad node process over an interval: the Python main thread against
the middleware's threads (Fast DDS: dds.shm.* receive, dds.ev.* events, dds.udp.*). Run it
beside a graph, e.g. in a second shell while `scripts/run_4corner.sh` or
`python benchmarks/bench_long.py --lockstep` runs.

Run: python benchmarks/bench_threads.py [SECONDS]   (default 60)
"""
import os, sys, time
from pathlib import Path
HZ = os.sysconf("SC_CLK_TCK")

def procs():
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        exe = next((c.decode() for c in cmd if b"/lib/csad_" in c), None)
        if exe:
            out[int(pid)] = exe.rsplit("/", 1)[-1]
    return out

def threads(pid):
    res = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            st = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
            comm = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
        except OSError:
            continue
        parts = st.rsplit(")", 1)[1].split()
        res[int(tid)] = (comm, (int(parts[11]) + int(parts[12])) / HZ)
    return res

span = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
p0 = {pid: threads(pid) for pid in procs()}
names = procs()
time.sleep(span)
print(f"per-thread CPU over {span:.0f} s of wall time (s of CPU; main = the Python thread):")
for pid, name in sorted(names.items(), key=lambda kv: kv[1]):
    try:
        t1 = threads(pid)
    except OSError:
        continue
    rows = {}
    for tid, (comm, cpu) in t1.items():
        c0 = p0.get(pid, {}).get(tid, (comm, 0.0))[1]
        key = "main" if tid == pid else comm
        rows[key] = rows.get(key, 0.0) + cpu - c0
    total = sum(rows.values())
    if total <= 0:
        continue
    top = sorted(rows.items(), key=lambda kv: -kv[1])
    print(f"  {name:12s} total {total:6.2f}  " + ", ".join(f"{k} {v:.2f} ({100*v/total:.0f}%)" for k, v in top if v > 0.005))
