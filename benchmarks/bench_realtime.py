"""Real-time mode: the latency from a capture sample to the force applied, the jitter of the
100 Hz loop, every sample accounted for, and the evidence of where the tail comes from.

Plant (wall clock), estimator, guidance, controller and the allocator (lab2's six thrusters) run
as separate processes through ``ros2 run`` on the lab2 profile (the 4-corner test under way),
with ``--recorder`` the recorder too. The plant measures, for every force it receives, the time
since it published the sample that force answers, the interval between its loop ticks and how
late each tick woke; it keeps whole-run histograms of them and accounts for every sample
(answered in time, lost, or answered too late: that force refused, ``node.max_force_age_s``),
and reports all on /diagnostics, which this script reads. Every process times its garbage
collections (``CSAD_RT_REPORT``, csad_common.realtime) and writes them at exit; this script
prints them, with each process's CPU time and memory growth.

Remedies to A/B (csad_common.realtime; README "Real time"):
  --loop thread|timer   the plant's loop: a thread on absolute deadlines (default) or the old
                        rclpy wall timer in the executor
  --gc freeze|off       every process's collector (CSAD_RT_GC; not given: the real-time
                        default, freeze)
  --priority N          every thread of every process under SCHED_FIFO N (CSAD_RT_PRIORITY)
  --plant-priority N    the plant's loop thread only, SCHED_FIFO N (node.realtime_priority)
  --cpus LIST           CPU affinity of every process (CSAD_RT_CPUS)
  --hops                also time each hop: arrival at this script minus the sample's stamp
                        for qualisys/pose, state/estimate, guidance/target, control/tau,
                        thrusters/command (adds one best-effort subscriber per topic)

Run (the README's real-time rows; quiet machine, one command each, the nodes' defaults:
gc.freeze, the start barrier, the pose first, the newest target):
  python benchmarks/bench_realtime.py --seconds 600 --priority 50
  python benchmarks/bench_realtime.py --seconds 600 --priority 50 --recorder
  python benchmarks/bench_realtime.py --seconds 300                 (the default scheduler)
  python benchmarks/bench_realtime.py --seconds 180 --priority 50 --hops   (the hop table;
      its 5 extra readers cost each publisher a write)
The start barrier hides a newly matched reader's first delivery (about 330 ms late, once) from
the graph; this script's own hop readers are not in the barrier: the first 5 s are printed
apart.
Short A/B under the same load: --seconds 60 --label A ... ; the last line is one ``RESULT``
line per run (grep it).
"""
import argparse
import glob
import json
import os
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from csad_common.diagnostics import values_of

ROOT = Path(__file__).resolve().parents[1]
ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("--seconds", type=float, default=60.0)
ap.add_argument("--recorder", action="store_true", help="record the run too (as run_4corner)")
ap.add_argument("--generalized", action="store_true",
                help="the generalized force instead (lab2 before issue 17; no allocator)")
ap.add_argument("--six", action="store_true", help=argparse.SUPPRESS)   # the default now
ap.add_argument("--loop", choices=("thread", "timer"), default="thread")
ap.add_argument("--gc", choices=("freeze", "off"), default=None,
                help="CSAD_RT_GC of every node; not given: the nodes' real-time default "
                     "(freeze, csad_common.realtime)")
ap.add_argument("--priority", type=int, default=0)
ap.add_argument("--plant-priority", type=int, default=0)
ap.add_argument("--cpus", default="")
ap.add_argument("--switch-interval", type=float, default=0.0)
ap.add_argument("--hops", action="store_true")
ap.add_argument("--label", default="")
ap.add_argument("--warmup", type=float, default=1.0,
                help="the plant's statistics start after this much of the run (s; "
                     "node.realtime_warmup_s)")
ap.add_argument("--start-delay", type=float, default=1.0,
                help="extra wait before the plant starts, after the others (s)")
args = ap.parse_args()
os.environ.setdefault("ROS_DOMAIN_ID", "229")  # outside the test suites' domains
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
prof = str(ROOT / "config/profiles/lab2.yaml")
logs = Path(tempfile.mkdtemp(prefix="bench_rt_"))
env = dict(os.environ, CSAD_RT_REPORT=str(logs),
           CSAD_RT_PRIORITY=str(args.priority), CSAD_RT_CPUS=args.cpus,
           CSAD_RT_SWITCH_INTERVAL_S=str(args.switch_interval))
if args.gc:
    env["CSAD_RT_GC"] = args.gc
ns = ["-r", "__ns:=/csad"]
common = ["--params-file", prof, "-p", "use_sim_time:=false"]
cmds = {
    "estimator": ["csad_estimator", "estimator", "--ros-args", *ns, *common],
    "controller": ["csad_control", "controller", "--ros-args", *ns, *common],
    "guidance": ["csad_guidance", "four_corner", "--ros-args", *ns, *common],
    "plant": ["csad_plant", "plant", "--ros-args", *ns, "--params-file", prof,
              "-p", "node.mode:=realtime", "-p", f"node.realtime_loop:={args.loop}",
              "-p", f"node.realtime_priority:={args.plant_priority}",
              "-p", f"node.realtime_warmup_s:={args.warmup}",
              # the start barrier (as csad_bringup.pipeline sets it): no sample before these
              # nodes announce their inputs connected
              "-p", "node.wait_ready:=" + ",".join(
                  ["estimator", "guidance", "controller"]
                  + ([] if args.generalized else ["allocator"]))],
}
if args.generalized:
    cmds["plant"] += ["-p", "thrusters.model:=generalized"]
    cmds["controller"] += ["-p", "attained.source:=applied"]
else:
    cmds["plant"] += ["-p", "thrusters.model:=six"]
    cmds["allocator"] = ["csad_thrusters", "allocator", "--ros-args", *ns, *common]
if args.recorder:
    cmds["recorder"] = ["csad_metrics", "record", "-o", str(logs / "bag"), "--ros-args", *ns]


def node_pid(group: int) -> int | None:
    """The node's own process in the session ``group`` of its ``ros2 run`` (not the CLI)."""
    for stat in glob.glob("/proc/[0-9]*/stat"):
        try:
            with open(stat) as fh:
                f = fh.read().rsplit(")", 1)[1].split()
            if int(f[2]) != group:                    # pgrp
                continue
            pid = int(stat.split("/")[2])
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read().split(b"\0")
            if not any(a.endswith(b"/ros2") for a in cmd[:2]):
                return pid
        except (OSError, ValueError, IndexError):
            continue
    return None


def proc_sample(pid: int):
    """(CPU seconds, RSS MiB) of ``pid``, or None."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            f = fh.read().rsplit(")", 1)[1].split()
        tck = os.sysconf("SC_CLK_TCK")
        cpu = (int(f[11]) + int(f[12])) / tck
        with open(f"/proc/{pid}/status") as fh:
            rss = next(int(x.split()[1]) for x in fh if x.startswith("VmRSS:")) / 1024.0
        return cpu, rss
    except (OSError, StopIteration, ValueError, IndexError):
        return None


procs = {}


def start(name):
    procs[name] = subprocess.Popen(["ros2", "run", *cmds[name]],
                                   stdout=open(logs / f"{name}.log", "w"),
                                   stderr=subprocess.STDOUT, start_new_session=True, env=env)


# the plant last, as the graph's description starts it (csad_bringup.pipeline: the clock after
# CLOCK_DELAY_S): the others, and this script's subscriptions, are matched before its first
# sample (a node joining a running plant stalled its loop once, ~330 ms, measured)
for name in cmds:
    if name != "plant":
        start(name)

if args.priority:                 # this script's subscriptions too (its figures, its losses)
    from csad_common.realtime import set_fifo
    why = set_fifo(args.priority)
    if why:
        print(f"  this script: {why}")
rclpy.init()
node = rclpy.create_node("bench_realtime")
latest = {}
plant_level = [0]


others = {}


def on_diag(msg):
    for s in msg.status:
        if s.name != "csad/plant" and s.name.startswith("csad/"):
            others[s.name] = (s.message, values_of(s))
        if s.name == "csad/plant":
            latest.update(values_of(s))
            latest["_message"] = s.message
            plant_level[0] = max(plant_level[0], int.from_bytes(s.level, "little")
                                 if isinstance(s.level, bytes) else int(s.level))


node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
hops = {}
if args.hops:
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from csad_common.cdr import clock as stamp_of     # the header's stamp (either byte order)
    from csad_common.realtime import RunStats
    from csad_model.timebase import join_ns, ns_to_s
    clk = node.get_clock()
    hop_t0 = []                                        # the first stamp seen (ns)
    for topic, typ in (("qualisys/pose", PoseStamped), ("state/estimate", Odometry),
                       ("guidance/target", MultiDOFJointTrajectory),
                       ("control/tau", WrenchStamped), ("thrusters/command", JointState)):
        st = hops[topic] = (RunStats(), RunStats())     # whole run, the first 5 s

        def cb(data, st=st):
            now = clk.now().nanoseconds
            ns = join_ns(*stamp_of(data))
            if not hop_t0:
                hop_t0.append(ns)
            at = ns_to_s(ns - hop_t0[0])                 # s since the run's first sample
            st[0].add(ns_to_s(now - ns), at)
            if at < 5.0:
                st[1].add(ns_to_s(now - ns), at)
        # raw: the stamp read from the bytes (no message built: this script's own delay)
        node.create_subscription(typ, "/csad/" + topic, cb, qos_profile_sensor_data,
                                 raw=True)

time.sleep(1.0 + args.start_delay)
start("plant")
pids, first, last, series = {}, {}, {}, {}
t_start = time.monotonic()
t_end = t_start + args.seconds + 3.0
next_print = t_start + 10.0
next_probe = t_start + 5.0
try:
    while time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.1)
        dead = [n for n, p in procs.items() if p.poll() is not None]
        if dead:
            raise SystemExit(f"node {dead[0]} died; log: {logs / (dead[0] + '.log')}")
        now = time.monotonic()
        if now >= next_probe:                         # CPU and memory of every node
            next_probe += 10.0
            for n, p in procs.items():
                pids[n] = pids.get(n) or node_pid(p.pid)
                s = proc_sample(pids[n]) if pids[n] else None
                if s:
                    first.setdefault(n, (now, *s))
                    last[n] = (now, *s)
                    series.setdefault(n, []).append((now, *s))
        if now >= next_print and "latency_run_p50_ms" in latest:
            next_print += 10.0
            print(f"  t = {float(latest['t_s']):5.0f} s: latency (whole run) p50 "
                  f"{float(latest['latency_run_p50_ms']):.2f} ms, p99 "
                  f"{float(latest['latency_run_p99_ms']):.2f} ms, max "
                  f"{float(latest['latency_run_max_ms']):.2f} ms; last 6000: p50 "
                  f"{float(latest['latency_p50_ms']):.2f}, p99 "
                  f"{float(latest['latency_p99_ms']):.2f} ms", flush=True)
finally:
    for p in procs.values():
        try:
            os.killpg(p.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    for p in procs.values():
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
    node.destroy_node()
    rclpy.try_shutdown()

if "latency_run_p50_ms" not in latest:
    raise SystemExit(f"no latency reported by the plant; logs in {logs}")


def g(k, default=float("nan")):
    try:
        return float(latest[k])
    except (KeyError, ValueError):
        return default


load = open("/proc/loadavg").read().split()[:3]
opts = (f"loop {args.loop}, gc {args.gc or 'freeze (default)'}, priority "
        f"{args.priority or '-'}, plant loop priority {args.plant_priority or '-'}, cpus "
        f"{args.cpus or 'any'}"
        f"{', switch interval ' + str(args.switch_interval) if args.switch_interval else ''}")
print(f"\nreal-time mode, {g('t_s'):.0f} s, {'with' if args.recorder else 'without'} the "
      f"recorder, {'generalized force' if args.generalized else 'six thrusters + allocator'}; "
      f"{opts}; load average {' '.join(load)}")
print(f"  capture sample -> force received (every answer, applied or refused), whole run: "
      f"p50 {g('latency_run_p50_ms'):.2f} ms, p99 {g('latency_run_p99_ms'):.2f} ms, p99.9 "
      f"{g('latency_run_p999_ms'):.2f} ms, max {g('latency_run_max_ms'):.2f} ms; over 2 ms: "
      f"{g('latency_run_over_2ms', 0):.0f}, over 20 ms: {g('latency_run_over_20ms', 0):.0f} "
      f"of {g('latency_run_n', 0):.0f}; the longest at t = {g('latency_run_max_at_s'):.1f} s "
      f"(the longest period at {g('period_run_max_at_s'):.1f} s)")
print(f"  100 Hz loop period, whole run: p50 {g('period_run_p50_ms'):.3f} ms, p99 "
      f"{g('period_run_p99_ms'):.3f} ms, max {g('period_run_max_ms'):.3f} ms, standard "
      f"deviation {g('period_run_std_ms'):.3f} ms; wake-up after the deadline p50 "
      f"{g('wake_late_run_p50_ms'):.3f} ms, p99 {g('wake_late_run_p99_ms'):.3f} ms, max "
      f"{g('wake_late_run_max_ms'):.3f} ms; ticks skipped {g('loop_skipped', 0):.0f}")
print(f"  samples published {g('samples_published', 0):.0f} = answered in time "
      f"{g('samples_answered', 0):.0f} + lost (unanswered within node.max_force_age_s "
      f"{g('max_force_age_ms'):.0f} ms) {g('samples_lost', 0):.0f} + pending "
      f"{g('samples_pending', 0):.0f}; forces applied {g('answers', 0):.0f}, refused as too "
      f"old {g('refused_stale', 0):.0f} (oldest {g('stale_max_age_ms', 0):.1f} ms), not "
      f"answering a pending sample {g('forces_other', 0):.0f}; thrust timed out "
      f"{latest.get('thrust_timed_out')}; plant status: {latest.get('_message')}")
print(f"  last 6000 forces: p50 {g('latency_p50_ms'):.2f} ms, p99 {g('latency_p99_ms'):.2f} ms,"
      f" max {g('latency_max_ms'):.2f} ms (the CONTRACT's rolling keys)")
if hops:
    print("  per hop, arrival at this script - the sample's stamp (whole run; + the p50 step "
          "from the hop before; the first 5 s apart: the start-up):")
    prev = None
    for topic, (st, st5) in hops.items():
        s = st.summary_ms("h")
        if s:
            step = f" (+{s['h_p50_ms'] - prev:.2f})" if prev is not None else ""
            prev = s["h_p50_ms"]
            s5 = st5.summary_ms("h")
            print(f"    {topic:<18} p50 {s['h_p50_ms']:.2f} ms{step}, p99 {s['h_p99_ms']:.2f} ms, "
                  f"p99.9 {s['h_p999_ms']:.2f} ms, max {s['h_max_ms']:.2f} ms at "
                  f"{s.get('h_max_at_s', float('nan')):.1f} s ({s['h_n']}); first 5 s: max "
                  f"{s5.get('h_max_ms', float('nan')):.2f} ms at "
                  f"{s5.get('h_max_at_s', float('nan')):.2f} s")
print("  per process: CPU per second of run, memory (RSS) growth; garbage collections "
      "(CSAD_RT_REPORT):")
reports = {}
for f in glob.glob(str(logs / "gc-*.json")):
    try:
        r = json.load(open(f))
        reports[r.get("name") or Path(f).stem] = r
    except (OSError, ValueError):
        pass
for n in cmds:
    line = f"    {n:<10}"
    if n in first and n in last and last[n][0] > first[n][0]:
        dt = last[n][0] - first[n][0]
        se = series[n]
        h = len(se) // 2
        early = ((se[h][1] - se[0][1]) / (se[h][0] - se[0][0])) if h else float("nan")
        late = ((se[-1][1] - se[h][1]) / (se[-1][0] - se[h][0])) if se[-1][0] > se[h][0] \
            else float("nan")
        line += (f" CPU {1e3 * (last[n][1] - first[n][1]) / dt:5.0f} ms/s (first half "
                 f"{1e3 * early:.0f}, second {1e3 * late:.0f}), RSS "
                 f"{first[n][2]:.1f} -> {last[n][2]:.1f} MiB "
                 f"({60 * (last[n][2] - first[n][2]) / dt:+.2f} MiB/min; second half "
                 f"{60 * (se[-1][2] - se[h][2]) / max(se[-1][0] - se[h][0], 1e-9):+.2f})")
    r = next((v for k, v in reports.items() if k == n or k.startswith(n)), None)
    if r and r.get("gc"):
        gcs = r["gc"]
        line += (f"; gc {'/'.join(map(str, gcs['gc_collections']))} collections "
                 f"(gen 0/1/2), {gcs['gc_pause_total_ms']:.0f} ms in all, longest "
                 f"{max(gcs['gc_pause_max_ms']):.2f} ms (gen 2: {gcs['gc_pause_max_ms'][2]:.2f}"
                 f"), over 1 ms {gcs['gc_pauses_over_1ms']}, over 10 ms "
                 f"{gcs['gc_pauses_over_10ms']}")
        fr = [d for d in r.get("applied", []) if d.startswith("gc.freeze")]
        if fr:
            line += f"; {fr[0]}"
        if r.get("warnings"):
            line += f"; policy warnings: {'; '.join(r['warnings'])}"
    elif n != "recorder":
        line += "; no gc report (the node did not exit cleanly?)"
    print(line)
print(f"  plant: gc {latest.get('gc_collections')} collections, longest "
      f"{latest.get('gc_pause_max_ms')} ms, over 1 ms {latest.get('gc_pauses_over_1ms')}; "
      f"one health report costs p50 {g('health_cost_p50_ms'):.2f} ms, max "
      f"{g('health_cost_max_ms'):.2f} ms; logs in {logs}")
KEYS = ("answer", "refused", "lost", "drop", "timeout", "miss", "late", "skip", "old", "stale")
for name, (message, vals) in sorted(others.items()):
    if name.count("/") > 1:
        continue
    cnt = {k: v for k, v in vals.items() if any(w in k for w in KEYS) and v not in ("0", "0.0")}
    print(f"  {name}: {message}; " + ", ".join(f"{k} {v}" for k, v in cnt.items()))
print(f"RESULT {args.label or '-'} {opts.replace(', ', ';')} rec={int(args.recorder)} "
      f"s={g('t_s'):.0f} p50={g('latency_run_p50_ms'):.2f} p99={g('latency_run_p99_ms'):.2f} "
      f"max={g('latency_run_max_ms'):.2f} over20={g('latency_run_over_20ms', 0):.0f} "
      f"period_std={g('period_run_std_ms'):.3f} period_max={g('period_run_max_ms'):.2f} "
      f"wake_p99={g('wake_late_run_p99_ms'):.3f} lost={g('samples_lost', 0):.0f} "
      f"stale={g('refused_stale', 0):.0f} published={g('samples_published', 0):.0f} "
      f"max_at={g('latency_run_max_at_s'):.1f}s period_max_at={g('period_run_max_at_s'):.1f}s "
      f"load={load[0]}")
