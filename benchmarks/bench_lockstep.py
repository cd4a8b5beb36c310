"""Real-time factor of the full lockstep DDS run (scripts/run_4corner.sh, every node a process
started by `ros2 run`) and where its time goes: the CPU time of each node per simulated step,
against the cost of the message work a step needs, measured here in-process.

Run: python benchmarks/bench_lockstep.py [--size 4.0] [--controller l1] [--handling mrs]
(--size 0.5 shrinks the square for a quick look.)
"""
import argparse
import json
import os
import subprocess
import tempfile
import time
import timeit
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
ap = argparse.ArgumentParser()
ap.add_argument("--size", type=float, default=None, help="square side (m); profile default")
ap.add_argument("--controller", default="l1")
ap.add_argument("--handling", default="mrs")
args = ap.parse_args()

tmp = Path(tempfile.mkdtemp())
prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
if args.size is not None:
    prof["/**/guidance"]["ros__parameters"]["size_m"] = args.size
pfile = tmp / "profile.yaml"
pfile.write_text(yaml.safe_dump(prof))
out = tmp / "run"
hz = os.sysconf("SC_CLK_TCK")


def node_cpu():
    """CPU seconds of every csad node process (by executable name)."""
    res = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            parts = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        exe = next((c.decode() for c in cmd if b"/lib/csad_" in c), None)
        if exe and str(tmp).encode() in b" ".join(cmd):        # this run's nodes only
            name = exe.rsplit("/", 1)[-1]
            res[name] = res.get(name, 0.0) + (int(parts[11]) + int(parts[12])) / hz
    return res


t0 = time.monotonic()
proc = subprocess.Popen(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile", str(pfile),
                         "--out", str(out), "--controller", args.controller, "--handling",
                         args.handling, "--no-plots"], stdout=subprocess.PIPE,
                        stderr=subprocess.STDOUT, text=True)
last = {}
while proc.poll() is None:
    if not (out / "summary.json").exists():
        cpu = node_cpu()
        if cpu:
            last = cpu
    time.sleep(0.2)
log = proc.stdout.read()
wall = time.monotonic() - t0
if proc.returncode != 0:
    print(log[-3000:])
    raise SystemExit(f"run_4corner failed ({proc.returncode})")
s = json.loads((out / "summary.json").read_text())
t_sim = s["t_end_s"]
steps = int(round(t_sim * 100))
rtf_lines = [ln for ln in (out / "logs" / "plant.log").read_text().splitlines()
             if "real-time factor" in ln]
print(f"lockstep run: {t_sim:.1f} s simulated, {steps} steps; plant's last progress line: "
      f"{rtf_lines[-1].split(': ', 1)[1] if rtf_lines else '-'}; whole command {wall:.0f} s "
      f"wall (setup, start-up, evaluation and shutdown included)")
total = sum(last.values())
print(f"\nCPU per simulated step (sampled just before completion), {total:.1f} s in all:")
for name, sec in sorted(last.items(), key=lambda kv: -kv[1]):
    print(f"  {name:12s} {sec:7.1f} s  {sec / steps * 1e6:7.0f} us/step")
print(f"  {'total':12s} {total:7.1f} s  {total / steps * 1e6:7.0f} us/step "
      f"(2 cores: at best {2.0 / (total / steps) / 100:.1f}x real time on CPU alone)")

# the message work of one step, in one process
from csad_common.msgs import ns_to_stamp, odom_msg, pose_msg, target_msg, wrench_msg  # noqa
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa
from nav_msgs.msg import Odometry  # noqa
from rclpy.serialization import deserialize_message, serialize_message  # noqa
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa

st = ns_to_stamp(123456789)
n = 3000
print("\nmessage work, per message (us): build / serialize / deserialize")
for name, mk, cls in (("PoseStamped", lambda: pose_msg((1.0, 2.0, 0.3), st), PoseStamped),
                      ("Odometry", lambda: odom_msg((1.0, 2.0, 0.3), (0.1, 0.0, 0.01), st),
                       Odometry),
                      ("WrenchStamped", lambda: wrench_msg((1.0, 0.5, 0.2), st), WrenchStamped),
                      ("MultiDOFJointTrajectory", lambda: target_msg(
                          (1.0, 2.0, 0.3), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), st),
                       MultiDOFJointTrajectory)):
    m = mk()
    b = serialize_message(m)
    print(f"  {name:24s} {timeit.timeit(mk, number=n) / n * 1e6:6.1f} / "
          f"{timeit.timeit(lambda: serialize_message(m), number=n) / n * 1e6:6.1f} / "
          f"{timeit.timeit(lambda: deserialize_message(b, cls), number=n) / n * 1e6:6.1f}")

# one reliable publication, with 1 and 3 subscriber processes: CPU of the publishing process
import sys  # noqa
import rclpy  # noqa
from csad_common.qos import DATA  # noqa

SUB = """
import rclpy
from geometry_msgs.msg import WrenchStamped
from csad_common.qos import DATA
rclpy.init(); n = rclpy.create_node('sub')
n.create_subscription(WrenchStamped, 'bench_x', lambda m: None, DATA)
try:
    while rclpy.ok():
        rclpy.spin_once(n, timeout_sec=0.1)
except Exception:
    pass
"""
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
rclpy.init()
print("\none publish of a WrenchStamped (reliable), CPU of the publishing process:")
n_msgs, period = 2000, 0.002
c0 = time.process_time()
for _ in range(n_msgs):
    time.sleep(period)
idle = (time.process_time() - c0) / n_msgs
for nsub in (1, 3):
    subs = [subprocess.Popen([sys.executable, "-c", SUB], stderr=subprocess.DEVNULL)
            for _ in range(nsub)]
    node = rclpy.create_node(f"bench_pub{nsub}")
    pub = node.create_publisher(WrenchStamped, "bench_x", DATA)
    while pub.get_subscription_count() < nsub:
        rclpy.spin_once(node, timeout_sec=0.1)
    time.sleep(1.0)
    m = WrenchStamped()
    c0 = time.process_time()
    for _ in range(n_msgs):
        pub.publish(m)
        time.sleep(period)
    cpu = (time.process_time() - c0) / n_msgs - idle
    print(f"  {nsub} subscriber(s): {cpu * 1e6:5.0f} us")
    for sp in subs:
        sp.terminate()
    for sp in subs:
        sp.wait()
    node.destroy_node()
rclpy.try_shutdown()
print("\nper step the graph makes about 8 publications and 22 deliveries (the /clock to six "
      "nodes, every data topic to the recorder and the metrics); the CPU per step above is "
      "mostly that DDS work in Python processes, not the cores (tens of us).")
