"""What the Foxglove bridge (``ros2 run csad_metrics live``) costs the graph, in three modes
run interleaved (A/B/C, the order rotated each repetition, so a machine whose load drifts
weighs on every mode alike):

- ``none``: no bridge;
- ``idle``: a bridge, no app connected (the common case during a run: it then has no reader in
  the graph at all);
- ``watched``: a bridge and an app (tests/live/fgclient.py, a separate process) subscribed to
  every channel (the worst case).

Figures:

- lockstep: scripts/run_4corner.sh (every node a process, the recorder too; lab2, L1 + MRS) on
  a ``--size`` m square, through bench_lockstep.run_4corner (the one run-and-parse loop); the
  real-time factor between the plant's first and last progress lines (from their log stamps:
  the start-up, when the bridge starts too, left out), the bridge's CPU from /proc;
- real time: benchmarks/bench_realtime.py (plant on the wall clock, nodes through ``ros2 run``)
  for ``--rt-s`` seconds per mode; its latency p99 (capture sample -> applied force) and loop
  period p99;
- publish: the CPU one more reader (the bridge, watched) costs a publishing process per
  publication (CPU time: less sensitive to a loaded machine than the wall-clock figures).

``BENCH_LIVE_BRIDGE`` replaces the bridge's command (default ``ros2 run csad_metrics live``),
e.g. ``PYTHONPATH=/tmp/old:$PYTHONPATH BENCH_LIVE_BRIDGE="python -m csad_metrics.live"`` for an
older copy of the package: one version against another on the same machine.

Medians over the repetitions with [min, max]; the load average is printed before and after:
on a shared machine the spread is the honest part of the figure.
Run: python benchmarks/bench_live.py [--size 0.5] [--window-s 60] [--reps 1] [--rt-s 20]
        [--modes none,idle,watched] [--skip-lockstep] [--skip-realtime] [--skip-publish]
"""
import argparse
import os
import re
import shlex
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_lockstep import HZ, run_4corner  # noqa: E402 - the one run-and-parse loop

MODES = ("none", "idle", "watched")
ap = argparse.ArgumentParser()
ap.add_argument("--size", type=float, default=0.5, help="square side of the lockstep runs (m)")
ap.add_argument("--window-s", type=float, default=60.0,
                help="simulated seconds of each lockstep run (the run is ended there; 0: the "
                "whole 4-corner test)")
ap.add_argument("--reps", type=int, default=1, help="repetitions of every mode")
ap.add_argument("--rt-s", type=float, default=20.0, help="seconds of each real-time run")
ap.add_argument("--modes", default=",".join(MODES), help="comma-separated, of " + ", ".join(MODES))
ap.add_argument("--skip-lockstep", action="store_true")
ap.add_argument("--skip-realtime", action="store_true")
ap.add_argument("--skip-publish", action="store_true")
args = ap.parse_args()
modes = [m for m in args.modes.split(",") if m]
if not modes or any(m not in MODES for m in modes):
    raise SystemExit(f"--modes: expected some of {', '.join(MODES)}, got {args.modes!r}")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
BASE_DOMAIN = os.environ.get("ROS_DOMAIN_ID", "231")     # outside the test suites' domains

WATCH = f"""
import sys
sys.path.insert(0, {str(ROOT / 'tests' / 'live')!r})
from fgclient import FoxgloveClient
c = FoxgloveClient(int(sys.argv[1]))
subs = set()
while True:
    for t in list(c.channels):
        if t not in subs:
            c.subscribe(t); subs.add(t)
    try:
        c.pump(0.05)
    except Exception:
        break
    for v in c.data.values():
        del v[:]
"""


def cpu_of_group(pgid):
    """CPU seconds (user + system) of every live process in process group ``pgid``."""
    total = 0.0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            parts = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(parts[2]) == pgid:
            total += (int(parts[11]) + int(parts[12])) / HZ
    return total


class Bridge:
    """The bridge on domain ``domain``, an app watching every channel when ``watch``."""

    def __init__(self, domain: str, watch: bool):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        cmd = shlex.split(os.environ.get("BENCH_LIVE_BRIDGE", "ros2 run csad_metrics live"))
        self.proc = subprocess.Popen(cmd + ["--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, start_new_session=True, env=env)
        line = self.proc.stdout.readline()
        m = re.match(r"live: ws://127\.0\.0\.1:(\d+) ", line)
        if not m:
            raise SystemExit(f"bridge: no address line ({line!r})")
        self.port = int(m.group(1))
        self.watch = subprocess.Popen([sys.executable, "-c", WATCH, str(self.port)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True) if watch else None
        self.t0, self.cpu0 = time.monotonic(), cpu_of_group(self.proc.pid)

    def cpu_s(self):
        """The bridge's CPU seconds since its address line (its start-up left out)."""
        return cpu_of_group(self.proc.pid) - self.cpu0

    def share(self):
        """The bridge's CPU since its address line, in % of a core."""
        return self.cpu_s() / (time.monotonic() - self.t0) * 100

    def stop(self):
        """Stop it (and the app); returns its CPU share (% of a core) and CPU seconds."""
        share, cpu_s = self.share(), self.cpu_s()
        procs = [p for p in (self.watch, self.proc) if p is not None]
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        return share, cpu_s


def spread(xs):
    """'median [min, max]' of a list."""
    return (f"{statistics.median(xs):6.2f} [{min(xs):.2f}, {max(xs):.2f}]" if xs
            else "     -")


def rotated(rep):
    return modes[rep % len(modes):] + modes[:rep % len(modes)]


def lockstep_run(mode):
    """One run_4corner run; the bridge (and app) started as soon as the script names its
    domain. Returns (steady real-time factor, the graph's CPU per step in us (its node
    processes, after the first progress line: CPU time, less sensitive to the machine's load
    than the factor), the bridge's CPU per step in us (None without a bridge))."""
    state = {"bridge": None}

    def on_line(line):
        m = re.search(r", domain (\d+)$", line.strip())
        if m and mode != "none" and state["bridge"] is None:
            state["bridge"] = Bridge(m.group(1), watch=(mode == "watched"))
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    try:
        r = run_4corner(args.size, on_line=on_line, env=env,
                        until_sim_s=args.window_s or None)
    finally:
        got = state["bridge"].stop() if state["bridge"] is not None else None
    if mode != "none" and got is None:
        raise SystemExit("run_4corner printed no domain line")
    return r["steady_rtf"], r["step_cpu_us"], (got[1] / r["steps"] * 1e6 if got else None)


def realtime_run(mode):
    """bench_realtime.py for --rt-s s. Returns (latency p99 ms, loop period p99 ms, bridge CPU
    % of a core or None)."""
    bridge = Bridge(BASE_DOMAIN, watch=(mode == "watched")) if mode != "none" else None
    try:
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks/bench_realtime.py"),
                              "--seconds", str(args.rt_s)], capture_output=True, text=True,
                             env=dict(os.environ, ROS_DOMAIN_ID=BASE_DOMAIN))
    finally:
        share = bridge.stop()[0] if bridge else None
    lat = re.search(r"applied force: p50 ([\d.]+) ms, p99 ([\d.]+) ms", out.stdout)
    per = re.search(r"loop period: p50 ([\d.]+) ms, p99 ([\d.]+) ms", out.stdout)
    if not lat or not per:
        raise SystemExit(f"bench_realtime failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return float(lat.group(2)), float(per.group(2)), share


def load():
    return f"load average {os.getloadavg()[0]:.1f} (2 cores)"


print(f"bench_live: modes {', '.join(modes)}, {args.reps} repetition(s), interleaved; {load()}")
if not args.skip_lockstep:
    window = f"t = 10 to {args.window_s:g} s" if args.window_s else "after the first 10 s"
    print(f"\nlockstep, scripts/run_4corner.sh on a {args.size:g} m square (real-time factor "
          f"{window} simulated, from the plant's progress stamps):")
    rtf = {m: [] for m in modes}
    cpu = {m: [] for m in modes}
    step = {m: [] for m in modes}
    for rep in range(args.reps):
        for mode in rotated(rep):
            f, us, share = lockstep_run(mode)
            rtf[mode].append(f)
            step[mode].append(us)
            if share is not None:
                cpu[mode].append(share)
            print(f"  {mode:8s} real-time factor {f:5.2f}x, graph CPU {us:5.0f} us/step" +
                  (f", bridge CPU {share:4.0f} us/step" if share is not None else "") +
                  f"; {load()}", flush=True)
    print("  median [min, max]:")
    for mode in modes:
        rel = ""
        if "none" in modes and mode != "none" and rtf[mode]:
            rel = (f"  {(statistics.median(rtf[mode]) / statistics.median(rtf['none']) - 1) * 100:+5.1f} "
                   "% against none")
        print(f"    {mode:8s} real-time factor {spread(rtf[mode])}x{rel}; graph CPU "
              f"{spread(step[mode])} us/step"
              + (f"; bridge CPU {spread(cpu[mode])} us/step" if cpu[mode] else ""))

if not args.skip_realtime:
    print(f"\nreal time (benchmarks/bench_realtime.py, {args.rt_s:g} s per run):")
    lat = {m: [] for m in modes}
    per = {m: [] for m in modes}
    cpu = {m: [] for m in modes}
    for rep in range(args.reps):
        for mode in rotated(rep):
            p99, per99, share = realtime_run(mode)
            lat[mode].append(p99)
            per[mode].append(per99)
            if share is not None:
                cpu[mode].append(share)
            print(f"  {mode:8s} latency p99 {p99:.2f} ms, loop period p99 {per99:.2f} ms" +
                  (f", bridge CPU {share:4.1f} % of a core" if share is not None else "") +
                  f"; {load()}", flush=True)
    print("  median [min, max]:")
    for mode in modes:
        rel = ""
        if "none" in modes and mode != "none" and lat[mode]:
            rel = (f"  {statistics.median(lat[mode]) - statistics.median(lat['none']):+.2f} ms "
                   "against none")
        print(f"    {mode:8s} latency p99 {spread(lat[mode])} ms{rel}; loop period p99 "
              f"{spread(per[mode])} ms"
              + (f"; bridge CPU {spread(cpu[mode])} % of a core" if cpu[mode] else ""))

if not args.skip_publish:
    # What one more reader (the bridge, watched) costs a publisher: CPU time of the publishing
    # process per publication. Base: one subscriber in another process, as every topic of a
    # run has (the recorder, the metrics).
    import rclpy
    from geometry_msgs.msg import WrenchStamped

    from csad_common.qos import DATA

    SUB = """
import rclpy
from geometry_msgs.msg import WrenchStamped
from csad_common.qos import DATA
rclpy.init(); n = rclpy.create_node('bench_live_sub')
n.create_subscription(WrenchStamped, '/bench_live/x', lambda m: None, DATA)
try:
    while rclpy.ok():
        rclpy.spin_once(n, timeout_sec=0.1)
except Exception:
    pass
"""
    os.environ["ROS_DOMAIN_ID"] = BASE_DOMAIN
    rclpy.init()
    node = rclpy.create_node("bench_live_pub")
    pub = node.create_publisher(WrenchStamped, "/bench_live/x", DATA)
    sub = subprocess.Popen([sys.executable, "-c", SUB], stderr=subprocess.DEVNULL,
                           start_new_session=True)
    while pub.get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.1)
    n_msgs, period = 2000, 0.002
    m = WrenchStamped()

    def per_publish():
        c0 = time.process_time()
        for _ in range(n_msgs):
            time.sleep(period)
        idle = time.process_time() - c0
        c0 = time.process_time()
        for _ in range(n_msgs):
            pub.publish(m)
            time.sleep(period)
        return (time.process_time() - c0 - idle) / n_msgs

    print(f"\none publish of a WrenchStamped ({n_msgs} at 500 Hz), CPU of the publishing "
          "process:")
    base = per_publish()
    print(f"  one subscriber process:            {base * 1e6:5.0f} us")
    bridge = Bridge(BASE_DOMAIN, watch=True)
    while pub.get_subscription_count() < 2:
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)
    with_b = per_publish()
    share = bridge.stop()[0]
    print(f"  and the bridge, an app watching:   {with_b * 1e6:5.0f} us "
          f"({(with_b - base) * 1e6:+.0f} us; bridge CPU {share:.1f} % of a core)")
    print(f"  a lockstep step makes about 8 publications, the real-time chain sample -> "
          f"estimate -> force 3: about {(with_b - base) * 8 * 1e6:+.0f} us of CPU per step, "
          f"{(with_b - base) * 3 * 1e3:+.3f} ms on the latency path")
    os.killpg(sub.pid, signal.SIGTERM)
    sub.wait()
    node.destroy_node()
    rclpy.try_shutdown()
print(f"\n{load()}")
