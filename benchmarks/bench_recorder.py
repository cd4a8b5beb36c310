"""Recorder throughput, CPU share and memory over a long stream: a publisher process sends
PoseStamped, Odometry and WrenchStamped at a fixed total rate; the recorder (``ros2 run
csad_metrics record``) records them. Prints messages per second recorded, the recorder's CPU
share, and its resident memory every few seconds (flat = it streams, it does not buffer).
Run: python benchmarks/bench_recorder.py [--seconds 120] [--rate 700]"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ap = argparse.ArgumentParser()
ap.add_argument("--seconds", type=float, default=120.0)
ap.add_argument("--rate", type=float, default=700.0, help="messages per second in total "
                "(a 100 Hz lockstep run on every topic is about 700-900)")
args = ap.parse_args()
os.environ.setdefault("ROS_DOMAIN_ID", "230")  # outside the test suites' domains
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
out = Path(tempfile.mkdtemp()) / "bench_bag"
PUB = f"""
import rclpy, time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from csad_common.qos import DATA
rclpy.init(); n = rclpy.create_node('benchpub', namespace='/csad')
pubs = [n.create_publisher(PoseStamped, 'qualisys/pose', DATA),
        n.create_publisher(Odometry, 'state/estimate', DATA),
        n.create_publisher(WrenchStamped, 'control/tau', DATA)]
msgs = [PoseStamped(), Odometry(), WrenchStamped()]
while sum(p.get_subscription_count() for p in pubs) < 3:
    rclpy.spin_once(n, timeout_sec=0.1)
time.sleep(0.5)
period = 3.0 / {args.rate}
t0 = time.monotonic(); k = 0
while time.monotonic() - t0 < {args.seconds}:
    for p, m in zip(pubs, msgs):
        p.publish(m)
    k += 1
    d = t0 + k * period - time.monotonic()
    if d > 0:
        time.sleep(d)
print(3 * k, flush=True)
"""
rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(out)],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       start_new_session=True)
time.sleep(2.0)
pub = subprocess.Popen([sys.executable, "-c", PUB], stdout=subprocess.PIPE, text=True)


def child_pid():
    kids = subprocess.run(["pgrep", "-P", str(rec.pid)], capture_output=True, text=True)
    return int(kids.stdout.split()[0]) if kids.stdout.split() else rec.pid


def stat(pid):
    with open(f"/proc/{pid}/stat") as f:
        parts = f.read().split()
    ticks = int(parts[13]) + int(parts[14])
    with open(f"/proc/{pid}/status") as f:
        rss = next(int(ln.split()[1]) for ln in f if ln.startswith("VmRSS"))
    return ticks / os.sysconf("SC_CLK_TCK"), rss / 1024.0


pid = child_pid()
cpu0, _ = stat(pid)
t0 = time.monotonic()
print(f"{'t (s)':>6s} {'RSS (MiB)':>10s}")
while pub.poll() is None:
    time.sleep(min(10.0, args.seconds / 6))
    _, rss = stat(pid)
    print(f"{time.monotonic() - t0:6.0f} {rss:10.1f}", flush=True)
cpu1, rss = stat(pid)
wall = time.monotonic() - t0
sent = int(pub.stdout.read().split()[-1])
os.killpg(rec.pid, signal.SIGINT)
rec.wait(timeout=20)
from csad_common.bag import BagReader
got = sum(1 for _ in BagReader(out).messages())
print(f"sent {sent}, recorded {got} ({got / sent:.4f}); {sent / wall:.0f} msg/s offered; "
      f"recorder CPU {100 * (cpu1 - cpu0) / wall:.0f} % of one core; bag "
      f"{sum(f.stat().st_size for f in out.iterdir()) / 1e6:.1f} MB")
