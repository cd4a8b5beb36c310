"""What the Foxglove bridge (``ros2 run csad_metrics live``) costs the graph: its own CPU, the
lockstep real-time factor and the real-time loop's p99 latency, each without and with a bridge
that an app watches on every channel (the worst case: the bridge subscribes a ROS topic only
while a client watches its channel, so an idle bridge costs less).

- lockstep: scripts/run_4corner.sh (every node a process, the recorder too; lab2, L1 + MRS) on a
  ``--size`` m square, runs alternating without / with the bridge (``--reps`` each); the
  real-time factor of the plant's last progress line, the bridge's CPU from /proc (an in-process
  graph is no baseline: its topics have no reader in another process until the bridge comes);
- real time: benchmarks/bench_realtime.py (plant on the wall clock, nodes through ``ros2 run``)
  for ``--rt-s`` seconds without and with the bridge; its latency p99 (capture sample -> applied
  force) and loop period p99.

- the CPU one more reader (the bridge, watched) costs a publishing process per publication
  (CPU time: less sensitive to a loaded machine than the wall-clock figures above).

The watching app is a separate process (tests/live/fgclient.py) subscribed to every channel.
Run: python benchmarks/bench_live.py [--size 0.5] [--reps 1] [--rt-s 30]
"""
import argparse
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ap = argparse.ArgumentParser()
ap.add_argument("--size", type=float, default=0.5, help="square side of the lockstep runs (m)")
ap.add_argument("--reps", type=int, default=1,
                help="lockstep runs without and with, each (0: none)")
ap.add_argument("--rt-s", type=float, default=30.0, help="seconds of each real-time run")
ap.add_argument("--skip-realtime", action="store_true")
args = ap.parse_args()
os.environ.setdefault("ROS_DOMAIN_ID", "231")            # outside the test suites' domains
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
HZ = os.sysconf("SC_CLK_TCK")

WATCH = f"""
import sys, time
sys.path.insert(0, {str(ROOT / 'tests' / 'live')!r})
from fgclient import FoxgloveClient
c = FoxgloveClient(int(sys.argv[1]))
subs = set()
n = 0
while True:
    for t in list(c.channels):
        if t not in subs:
            c.subscribe(t); subs.add(t)
    try:
        c.pump(0.05)
    except Exception:
        break
    for v in c.data.values():
        n += len(v); del v[:]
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
    def __init__(self):
        self.proc = subprocess.Popen(["ros2", "run", "csad_metrics", "live", "--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, start_new_session=True)
        line = self.proc.stdout.readline()
        m = re.match(r"live: ws://127\.0\.0\.1:(\d+) ", line)
        if not m:
            raise SystemExit(f"bridge: no address line ({line!r})")
        self.port = int(m.group(1))
        self.watch = subprocess.Popen([sys.executable, "-c", WATCH, str(self.port)],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True)
        self.cpu0 = cpu_of_group(self.proc.pid)

    def cpu(self):
        return cpu_of_group(self.proc.pid) - self.cpu0

    def app_cpu(self):
        return cpu_of_group(self.watch.pid)

    def stop(self):
        cpu = self.cpu()
        for p in (self.watch, self.proc):
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in (self.watch, self.proc):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
        return cpu


def lockstep_run(with_bridge: bool):
    """One scripts/run_4corner.sh run (every node a process, lockstep, with the recorder) on a
    square of ``--size`` m; with the bridge: started on the run's domain as soon as the script
    names it, an app watching every channel. Returns (real-time factor, bridge CPU s, wall s,
    app CPU s)."""
    import json
    import tempfile
    import yaml
    tmp = Path(tempfile.mkdtemp())
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = args.size
    (tmp / "profile.yaml").write_text(yaml.safe_dump(prof))
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    proc = subprocess.Popen(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile",
                             str(tmp / "profile.yaml"), "--out", str(tmp / "run"),
                             "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)
    bridge = None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        m = re.search(r", domain (\d+)$", line.strip())
        if m and with_bridge and bridge is None:
            os.environ["ROS_DOMAIN_ID"] = m.group(1)
            bridge = Bridge()
    proc.wait()
    cpu = app = 0.0
    if bridge is not None:
        app = bridge.app_cpu()
        cpu = bridge.stop()
    if proc.returncode != 0:
        raise SystemExit("run_4corner failed:\n" + "".join(lines[-30:]))
    if with_bridge and bridge is None:
        raise SystemExit("run_4corner printed no domain line")
    summary = json.loads((tmp / "run" / "summary.json").read_text())
    plant_log = (tmp / "run" / "logs" / "plant.log").read_text()
    rtf = [float(x) for x in re.findall(r"real-time factor ([\d.]+)x", plant_log)]
    t_end = summary["t_end_s"]
    wall = t_end / rtf[-1] if rtf else float("nan")
    return (rtf[-1] if rtf else float("nan")), cpu, wall, app


print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores)")
res = {False: [], True: []}
if args.reps:
    print(f"lockstep, scripts/run_4corner.sh on a {args.size:g} m square, runs alternating:")
for rep in range(args.reps):
    for wb in (False, True):
        rtf, cpu, wall, app = lockstep_run(wb)
        res[wb].append(rtf)
        print(f"  {'with' if wb else 'without':7s} the bridge: real-time factor {rtf:5.2f}x "
              f"(plant's last progress line, about {wall:.0f} s of run)"
              + (f"; bridge CPU {cpu:.1f} s (start to end, {cpu / wall * 100:.0f} % of a core); "
                 f"the watching app {app:.1f} s" if wb else ""), flush=True)
mean = {k: sum(v) / len(v) for k, v in res.items() if v}
if args.reps:
    print(f"  mean real-time factor: without {mean[False]:.2f}x, with {mean[True]:.2f}x: "
      f"{(mean[True] / mean[False] - 1) * 100:+.1f} %")

if not args.skip_realtime:
    def realtime(with_bridge):
        bridge = Bridge() if with_bridge else None
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks/bench_realtime.py"),
                              "--seconds", str(args.rt_s)], capture_output=True, text=True,
                             env=dict(os.environ))
        cpu = bridge.stop() if bridge else 0.0
        text = out.stdout
        lat = re.search(r"applied force: p50 ([\d.]+) ms, p99 ([\d.]+) ms", text)
        per = re.search(r"loop period: p50 ([\d.]+) ms, p99 ([\d.]+) ms", text)
        if not lat or not per:
            raise SystemExit(f"bench_realtime failed:\n{text[-2000:]}\n{out.stderr[-2000:]}")
        return float(lat.group(2)), float(per.group(2)), cpu

    print(f"\nreal time (benchmarks/bench_realtime.py, {args.rt_s:g} s each):")
    rows = {}
    for wb in (False, True):
        p99, per99, cpu = realtime(wb)
        rows[wb] = p99
        print(f"  {'with' if wb else 'without':7s} the bridge: latency p99 {p99:.2f} ms, loop "
              f"period p99 {per99:.2f} ms" + (f", bridge CPU {cpu / (args.rt_s + 6) * 100:.0f} % "
                                                f"of a core" if wb else ""), flush=True)
    print(f"  latency p99 difference: {rows[True] - rows[False]:+.2f} ms")

# ---------------------------------------------------------------------------------------------
# What one more reader (the bridge, watched) costs a publisher: CPU time of the publishing
# process per publication (less sensitive to a loaded machine than wall-clock figures). Base:
# one subscriber in another process, as every topic of a run has (the recorder, the metrics).
import rclpy  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402

from csad_common.qos import DATA  # noqa: E402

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
os.environ["ROS_DOMAIN_ID"] = "231"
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


print(f"\none publish of a WrenchStamped ({n_msgs} at 500 Hz), CPU of the publishing process:")
base = per_publish()
print(f"  one subscriber process:            {base * 1e6:5.0f} us")
bridge = Bridge()
while pub.get_subscription_count() < 2:
    rclpy.spin_once(node, timeout_sec=0.1)
time.sleep(1.0)
with_b = per_publish()
bcpu = bridge.stop()
print(f"  and the bridge, an app watching:   {with_b * 1e6:5.0f} us ({(with_b - base) * 1e6:+.0f} us; "
      f"bridge CPU {bcpu / (2 * n_msgs * period + 2) * 100:.0f} % of a core)")
print(f"  a lockstep step makes about 8 publications, the real-time chain sample -> estimate -> "
      f"force 3: about {(with_b - base) * 8 * 1e6:+.0f} us of CPU per step, "
      f"{(with_b - base) * 3 * 1e3:+.3f} ms on the latency path")
os.killpg(sub.pid, signal.SIGTERM)
sub.wait()
node.destroy_node()
rclpy.try_shutdown()
