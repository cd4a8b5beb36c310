"""Real-time mode: the latency from a capture sample to the force applied, and the jitter of the
100 Hz loop. Plant (wall clock), estimator, controller and guidance run as separate processes
through `ros2 run` on the lab2 profile (the 4-corner test under way); the plant measures, for
every force it receives, the time since it published the sample that force answers, and the
interval between its loop ticks, and reports both on /diagnostics, which this script reads.

With ``--six`` the plant has CSAD's six thrusters (``thrusters.model: six``) and the allocator
(``ros2 run csad_thrusters allocator``) sits between controller and plant: the latency is then
from the sample to the per-thruster command applied (one more hop).

Run: python benchmarks/bench_realtime.py [--seconds 60] [--recorder] [--generalized]
"""
import argparse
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
ap = argparse.ArgumentParser()
ap.add_argument("--seconds", type=float, default=60.0)
ap.add_argument("--recorder", action="store_true", help="record the run too (as run_4corner)")
ap.add_argument("--six", action="store_true", help="six thrusters and the allocator (issue 17; "
                "lab2's default)")
ap.add_argument("--generalized", action="store_true",
                help="the generalized force instead (lab2 before issue 17; no allocator)")
args = ap.parse_args()
os.environ.setdefault("ROS_DOMAIN_ID", "229")  # outside the test suites' domains
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
prof = str(ROOT / "config/profiles/lab2.yaml")
logs = Path(tempfile.mkdtemp())
ns = ["-r", "__ns:=/csad"]
common = ["--params-file", prof, "-p", "use_sim_time:=false"]
cmds = {
    "estimator": ["csad_estimator", "estimator", "--ros-args", *ns, *common],
    "controller": ["csad_control", "controller", "--ros-args", *ns, *common],
    "guidance": ["csad_guidance", "four_corner", "--ros-args", *ns, *common],
    "plant": ["csad_plant", "plant", "--ros-args", *ns, "--params-file", prof,
              "-p", "node.mode:=realtime"],
}
if args.generalized:
    cmds["plant"] += ["-p", "thrusters.model:=generalized"]
    cmds["controller"] += ["-p", "attained.source:=applied"]
else:
    args.six = True               # lab2 runs CSAD's six thrusters
    cmds["plant"] += ["-p", "thrusters.model:=six"]
    cmds["allocator"] = ["csad_thrusters", "allocator", "--ros-args", *ns, *common]
if args.recorder:
    cmds["recorder"] = ["csad_metrics", "record", "-o", str(logs / "bag"), "--ros-args", *ns]
procs = {}
for name, c in cmds.items():
    procs[name] = subprocess.Popen(["ros2", "run", *c], stdout=open(logs / f"{name}.log", "w"),
                                   stderr=subprocess.STDOUT, start_new_session=True)
    if name == "guidance":
        time.sleep(1.0)

rclpy.init()
node = rclpy.create_node("bench_realtime")
latest = {}


def on_diag(msg):
    for s in msg.status:
        if s.name == "csad/plant":
            latest.update(values_of(s))


node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
t_end = time.monotonic() + args.seconds + 3.0
next_print = time.monotonic() + 10.0
try:
    while time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.1)
        dead = [n for n, p in procs.items() if p.poll() is not None]
        if dead:
            raise SystemExit(f"node {dead[0]} died; log: {logs / (dead[0] + '.log')}")
        if time.monotonic() >= next_print and "latency_p50_ms" in latest:
            next_print += 10.0
            print(f"  t = {float(latest['t_s']):5.0f} s: latency p50 "
                  f"{float(latest['latency_p50_ms']):.2f} ms, p99 "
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

if "latency_p50_ms" not in latest:
    raise SystemExit(f"no latency reported by the plant; logs in {logs}")
g = {k: float(v) for k, v in latest.items() if k.startswith(("latency", "period"))}
print(f"\nreal-time mode, {float(latest['t_s']):.0f} s, {int(g['latency_n'])} forces received "
      f"({'with' if args.recorder else 'without'} the recorder"
      f"{', six thrusters and the allocator' if args.six else ''}), last {6000} of each:")
print(f"  capture sample -> applied force: p50 {g['latency_p50_ms']:.2f} ms, p99 "
      f"{g['latency_p99_ms']:.2f} ms, max {g['latency_max_ms']:.2f} ms")
print(f"  100 Hz loop period: p50 {g['period_p50_ms']:.2f} ms, p99 {g['period_p99_ms']:.2f} ms, "
      f"max {g['period_max_ms']:.2f} ms, standard deviation (jitter) {g['period_std_ms']:.3f} ms")
print(f"  thrust timeouts: {latest.get('thrust_timed_out')}, samples {latest.get('samples')}, "
      f"answers {latest.get('answers')}")
