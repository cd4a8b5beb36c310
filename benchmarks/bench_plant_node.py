"""The lockstep plant node's overhead per step: `ros2 run csad_plant plant` in lockstep against
the smallest possible graph, one process that answers every pose at once with a zero force of
the same stamp. Prints the wall time per step (the handshake round trip included), the plant's
CPU per step, and the pure core's time per step for comparison.

Run: python benchmarks/bench_plant_node.py [--seconds 30]   (seconds of wall time)
"""
import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ap = argparse.ArgumentParser()
ap.add_argument("--seconds", type=float, default=30.0)
args = ap.parse_args()
os.environ.setdefault("ROS_DOMAIN_ID", "228")  # outside the test suites' domains
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
ROOT = Path(__file__).resolve().parents[1]

ECHO = """
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.executors import ExternalShutdownException
from csad_common.qos import DATA
from csad_common.spin import make_executor
rclpy.init()
n = rclpy.create_node('echo', namespace='/csad')
pub = n.create_publisher(WrenchStamped, 'control/tau', DATA)
def on_pose(m):
    w = WrenchStamped()
    w.header.stamp = m.header.stamp
    w.header.frame_id = 'base_link_frd'
    pub.publish(w)
n.create_subscription(PoseStamped, 'qualisys/pose', on_pose, DATA)
ex = make_executor(); ex.add_node(n)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""
echo = subprocess.Popen([sys.executable, "-c", ECHO], start_new_session=True)
time.sleep(1.0)
plant = subprocess.Popen(["ros2", "run", "csad_plant", "plant", "--ros-args", "-r",
                          "__ns:=/csad", "--params-file", str(ROOT / "config/profiles/lab1.yaml"),
                          "-p", "node.diagnostics_period_s:=10.0"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)


def cpu_of_tree(pid):
    """CPU seconds of a process and its children (ros2 run's shim runs the node as a child)."""
    hz = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for p in [pid] + [int(x) for x in subprocess.run(["pgrep", "-P", str(pid)],
                                                     capture_output=True, text=True).stdout.split()]:
        try:
            parts = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(parts[11]) + int(parts[12])) / hz
        except OSError:
            pass
    return total


lines = []
t_start = None
while True:
    line = plant.stdout.readline()
    if not line:
        raise SystemExit("the plant stopped")
    if "progress: t = 10 s" in line:          # past start-up: measure from here
        t_start, c_start = time.monotonic(), cpu_of_tree(plant.pid)
        sim_start = 10.0
        break
while time.monotonic() - t_start < args.seconds:
    line = plant.stdout.readline()
    if "progress: t =" in line:
        lines.append((time.monotonic(), float(line.split("t = ")[1].split()[0]),
                      cpu_of_tree(plant.pid)))
os.killpg(plant.pid, signal.SIGINT)
os.killpg(echo.pid, signal.SIGINT)
plant.wait(timeout=10)
echo.wait(timeout=10)
t1, sim1, c1 = lines[-1]
steps = (sim1 - sim_start) * 100.0
print(f"lockstep plant node against an echo answerer: {steps:.0f} steps in {t1 - t_start:.1f} s")
print(f"  wall time per step (handshake included): {(t1 - t_start) / steps * 1e6:.0f} us "
      f"({(sim1 - sim_start) / (t1 - t_start):.1f}x real time)")
print(f"  plant process CPU per step: {(c1 - c_start) / steps * 1e6:.0f} us")

from csad_plant.core import Plant  # noqa: E402
from csad_bringup.profiles import load_profile  # noqa: E402

core = Plant(load_profile("lab1").plant)   # the generalized force: the echo answers it
n = 20000
t0 = time.perf_counter()
for _ in range(n):
    core.measure()
    core.command((0.0, 0.0, 0.0), core.t)
    core.advance()
print(f"  the pure core alone: {(time.perf_counter() - t0) / n * 1e6:.1f} us per step")
