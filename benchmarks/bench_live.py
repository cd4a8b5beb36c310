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
  a ``--size`` m square, through bench_lockstep.run_4corner (the one run-and-parse loop), ended
  at ``--window-s`` simulated; the real-time factor between the plant's first and last progress
  lines (from their log stamps: the start-up, when the bridge starts too, left out), the
  graph's CPU per simulated step and the bridge's own (from /proc: CPU time, less sensitive to
  a loaded machine than the factor);
- real time: benchmarks/bench_realtime.py (plant on the wall clock, nodes through ``ros2 run``)
  for ``--rt-s`` seconds per mode; its latency p99 (capture sample -> applied force) and loop
  period p99, the bridge's CPU in % of a core;
- publish: the CPU one more reader (the bridge, watched) costs a publishing process per
  publication.

The last lines are a table of the medians per mode against the issue's aims (lockstep
real-time factor loss under 5 %, real-time latency p99 increase under 0.2 ms, both against
``none``) and the wall time the benchmark took.

``BENCH_LIVE_BRIDGE`` replaces the bridge's command (default ``ros2 run csad_metrics live``),
e.g. ``PYTHONPATH=/tmp/old:$PYTHONPATH BENCH_LIVE_BRIDGE="python -m csad_metrics.live"`` for an
older copy of the package: one version against another on the same machine.

Medians over the repetitions with [min, max]; the load average is printed with every run: on a
shared machine the spread is the honest part of the figure.
Run: python benchmarks/bench_live.py [--size 0.5] [--window-s 60] [--reps 1] [--rt-s 20]
        [--modes none,idle,watched] [--skip-lockstep] [--skip-realtime] [--skip-publish]
The quiet-machine A/B: python benchmarks/bench_live.py --reps 3 --window-s 60 (about 10
minutes: 9 lockstep runs of 20-40 s (about 20 s of start-up and shut-down each, then 50 s
simulated at the run's real-time factor), 9 real-time runs of about 27 s, 20 s of publishing;
its last line says how long it took).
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
#: the issue's aims, against ``none``
AIM_RTF_LOSS_PCT = 5.0
AIM_P99_INCREASE_MS = 0.2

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
if not modes or any(m not in MODES for m in modes) or len(set(modes)) != len(modes):
    raise SystemExit(f"--modes: expected some of {', '.join(MODES)}, got {args.modes!r}")
if args.reps < 1:
    raise SystemExit(f"--reps: expected 1 or more, got {args.reps}")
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
            self._kill(self.proc)
            raise SystemExit(f"bridge: no address line ({line!r})")
        self.port = int(m.group(1))
        self.watch = subprocess.Popen([sys.executable, "-c", WATCH, str(self.port)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True) if watch else None
        self.t0, self.cpu0 = time.monotonic(), cpu_of_group(self.proc.pid)

    def stop(self):
        """Stop it (and the app); returns (CPU % of a core, CPU seconds) since its address line
        (its start-up left out)."""
        cpu_s = cpu_of_group(self.proc.pid) - self.cpu0
        share = cpu_s / (time.monotonic() - self.t0) * 100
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
                self._kill(p)
        return share, cpu_s

    @staticmethod
    def _kill(p):
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


def load():
    return f"load average {os.getloadavg()[0]:.1f} (2 cores)"


def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def spread(xs, fmt="6.2f"):
    """'median [min, max]' of a list (None entries left out)."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "     -"
    return f"{statistics.median(xs):{fmt}} [{min(xs):.{fmt.split('.')[1]}}, " \
           f"{max(xs):.{fmt.split('.')[1]}}]"


def ab(title, run, figures):
    """The A/B loop of every part: ``run(mode)`` -> {figure: value} for each mode, ``--reps``
    times in rotated order; prints each run as it ends and the medians [min, max] per mode.
    ``figures`` is [(key, label, unit, format)]. Returns {mode: {key: [values]}}."""
    print(f"\n{title}:")
    out = {m: {k: [] for k, *_ in figures} for m in modes}
    for rep in range(args.reps):
        for mode in modes[rep % len(modes):] + modes[:rep % len(modes)]:
            got = run(mode)
            for k, *_ in figures:
                out[mode][k].append(got.get(k))
            shown = ", ".join(f"{label} {got[k]:{fmt}}{unit}" for k, label, unit, fmt in figures
                              if got.get(k) is not None)
            print(f"  {mode:8s} {shown}; {load()}", flush=True)
    print("  median [min, max]:")
    for mode in modes:
        shown = "; ".join(f"{label} {spread(out[mode][k], fmt)}{unit}"
                          for k, label, unit, fmt in figures if med(out[mode][k]) is not None)
        print(f"    {mode:8s} {shown}")
    return out


def lockstep_run(mode):
    """One run_4corner run; the bridge (and app) started as soon as the script names its
    domain: the real-time factor, the graph's CPU per step (its node processes, after the first
    progress line) and the bridge's (since its address line), in us."""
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
    return {"rtf": r["steady_rtf"], "graph_us": r["step_cpu_us"],
            "bridge_us": got[1] / r["steps"] * 1e6 if got else None}


def realtime_run(mode):
    """bench_realtime.py for --rt-s s: latency p99 and loop period p99 (ms), the bridge's CPU
    (% of a core)."""
    bridge = Bridge(BASE_DOMAIN, watch=(mode == "watched")) if mode != "none" else None
    try:
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks/bench_realtime.py"),
                              "--seconds", str(args.rt_s)], capture_output=True, text=True,
                             env=dict(os.environ, ROS_DOMAIN_ID=BASE_DOMAIN))
    finally:
        share = bridge.stop()[0] if bridge else None
    # the RESULT line's p99 (whole run), else the older summary line
    lat = re.search(r"^RESULT .* p99=([\d.]+) ", out.stdout, re.M) or \
        re.search(r"applied force: p50 [\d.]+ ms, p99 ([\d.]+) ms", out.stdout)
    per = re.search(r"loop period[^:\n]*: p50 [\d.]+ ms, p99 ([\d.]+) ms", out.stdout)
    if not lat or not per:
        raise SystemExit(f"bench_realtime failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return {"p99_ms": float(lat.group(1)), "period_p99_ms": float(per.group(1)),
            "bridge_pct": share}


def publish_cost():
    """What one more reader (the bridge, watched) costs a publisher: CPU time of the publishing
    process per publication. Base: one subscriber in another process, as every topic of a run
    has (the recorder, the metrics)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped

    from csad_common.qos import DATA

    sub_code = """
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
    sub = subprocess.Popen([sys.executable, "-c", sub_code], stderr=subprocess.DEVNULL,
                           start_new_session=True)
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
    try:
        while pub.get_subscription_count() < 1:
            rclpy.spin_once(node, timeout_sec=0.1)
        print(f"\none publish of a WrenchStamped ({n_msgs} at 500 Hz), CPU of the publishing "
              "process:")
        base = per_publish()
        print(f"  one subscriber process:            {base * 1e6:5.0f} us")
        bridge = Bridge(BASE_DOMAIN, watch=True)
        try:
            while pub.get_subscription_count() < 2:
                rclpy.spin_once(node, timeout_sec=0.1)
            time.sleep(1.0)
            with_b = per_publish()
        finally:
            share = bridge.stop()[0]
        print(f"  and the bridge, an app watching:   {with_b * 1e6:5.0f} us "
              f"({(with_b - base) * 1e6:+.0f} us; bridge CPU {share:.1f} % of a core)")
    finally:
        os.killpg(sub.pid, signal.SIGTERM)
        sub.wait()
        node.destroy_node()
        rclpy.try_shutdown()
    return with_b - base


def against(res, key, mode, rel):
    """'value (change against none)' of a mode's median; the change in % (rel) or in units."""
    v, base = med(res[mode][key]), med(res["none"][key]) if "none" in res else None
    if v is None:
        return "-", None
    if mode == "none" or base is None:
        return f"{v:.2f}", None
    d = (v / base - 1) * 100 if rel else v - base
    return f"{v:.2f} ({d:+.1f} %)" if rel else f"{v:.2f} ({d:+.2f} ms)", d


t_start = time.monotonic()
print(f"bench_live: modes {', '.join(modes)}, {args.reps} repetition(s), interleaved; {load()}")
lock = rt = None
if not args.skip_lockstep:
    window = f"t = 10 to {args.window_s:g} s" if args.window_s else "after the first 10 s"
    lock = ab(f"lockstep, scripts/run_4corner.sh on a {args.size:g} m square (real-time factor "
              f"{window} simulated, from the plant's progress stamps; CPU per simulated step)",
              lockstep_run, [("rtf", "real-time factor", "x", "5.2f"),
                             ("graph_us", "graph CPU", " us/step", "5.0f"),
                             ("bridge_us", "bridge CPU", " us/step", "5.0f")])
if not args.skip_realtime:
    rt = ab(f"real time (benchmarks/bench_realtime.py, {args.rt_s:g} s per run)", realtime_run,
            [("p99_ms", "latency p99", " ms", "5.2f"),
             ("period_p99_ms", "loop period p99", " ms", "5.2f"),
             ("bridge_pct", "bridge CPU", " % of a core", "4.1f")])
extra_us = None if args.skip_publish else publish_cost()

print(f"\nsummary: medians over {args.reps} repetition(s) per mode; {load()}")
print("| figure | " + " | ".join(modes) + " | aim | met |")
print("|---|" + "---|" * (len(modes) + 2))
if lock is not None:
    cells, losses = [], []
    for mode in modes:
        text, d = against(lock, "rtf", mode, rel=True)
        cells.append(text)
        if d is not None:
            losses.append(-d)
    met = "-" if not losses else ("yes" if max(losses) < AIM_RTF_LOSS_PCT else "no")
    print(f"| lockstep real-time factor (x) | {' | '.join(cells)} | loss < "
          f"{AIM_RTF_LOSS_PCT:g} % | {met} |")
    for key, label in (("bridge_us", "bridge CPU per simulated step (us)"),
                       ("graph_us", "graph CPU per simulated step (us)")):
        cells = [f"{med(lock[m][key]):.0f}" if med(lock[m][key]) is not None else "-"
                 for m in modes]
        print(f"| {label} | {' | '.join(cells)} | - | - |")
if rt is not None:
    cells, ups = [], []
    for mode in modes:
        text, d = against(rt, "p99_ms", mode, rel=False)
        cells.append(text)
        if d is not None:
            ups.append(d)
    met = "-" if not ups else ("yes" if max(ups) < AIM_P99_INCREASE_MS else "no")
    print(f"| real-time latency p99 (ms) | {' | '.join(cells)} | increase < "
          f"{AIM_P99_INCREASE_MS:g} ms | {met} |")
    cells = [f"{med(rt[m]['bridge_pct']):.1f}" if med(rt[m]["bridge_pct"]) is not None else "-"
             for m in modes]
    print(f"| bridge CPU in real time (% of a core) | {' | '.join(cells)} | - | - |")
if extra_us is not None:
    print(f"one publish costs the publisher {extra_us * 1e6:+.1f} us of CPU for the bridge's "
          "reader (an app watching)")
print(f"\nbench_live took {time.monotonic() - t_start:.0f} s of wall time; {load()}")
