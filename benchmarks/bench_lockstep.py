"""Real-time factor of the full lockstep DDS run (scripts/run_4corner.sh, every node a process
started by `ros2 run`) and where its time goes: the CPU time of each node per simulated step,
against the cost of the message work a step needs, measured here in-process.

Run: python benchmarks/bench_lockstep.py [--size 4.0] [--controller l1] [--handling mrs]
(--size 0.5 shrinks the square for a quick look.)
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
import timeit
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
HZ = os.sysconf("SC_CLK_TCK")

#: a subscriber process of bench_x (publish_cost)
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


def node_cpu(tag: str) -> dict:
    """CPU seconds of every csad node process (by executable name) whose command line holds
    ``tag`` (the run's temporary folder: this run's nodes only)."""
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
        if exe and tag.encode() in b" ".join(cmd):
            name = exe.rsplit("/", 1)[-1]
            res[name] = res.get(name, 0.0) + (int(parts[11]) + int(parts[12])) / HZ
    return res


PROGRESS = re.compile(r"^\[INFO\] \[(\d+\.\d+)\] \[[^]]*\]: progress: t = (\d+) s simulated")


def steady_rtf(plant_log: str) -> float:
    """The real-time factor between the plant's first and last progress lines, from their log
    stamps (the start-up before the first, 10 s simulated, left out; the lines' own cumulative
    figure has one decimal only): NaN with fewer than two lines."""
    pts = [(float(m.group(1)), float(m.group(2))) for m in map(PROGRESS.match,
                                                             plant_log.splitlines()) if m]
    if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
        return float("nan")
    return (pts[-1][1] - pts[0][1]) / (pts[-1][0] - pts[0][0])


def run_4corner(size_m=None, controller="l1", handling="mrs", on_line=None, env=None,
                sample_cpu=True, until_sim_s=None) -> dict:
    """One scripts/run_4corner.sh run (lab2, every node a process, lockstep, the recorder too)
    on a square of ``size_m`` (the profile's when None). ``on_line(line)`` sees each line the
    script prints as it prints it (bench_live starts its bridge at the domain line). Returns
    the run's numbers: ``rtf`` (the plant's last progress line), ``steady_rtf`` (between its
    first and last progress lines, from their stamps), ``t_end_s`` (simulated),
    ``steps``, ``wall_s`` (the whole command), ``run_wall_s`` (simulated time / rtf),
    ``node_cpu_s`` ({node: CPU s} sampled just before completion), ``step_cpu_us`` (the
    nodes' CPU per step between the first progress line and the last sample: start-up left
    out), ``out`` (the run folder),
    ``progress`` (the plant's last progress line), ``completed``. With ``until_sim_s`` the run
    is ended (SIGTERM: the script stops its nodes) once the plant's progress reaches that
    simulated time: a window of the run, for a benchmark that must stay short; there is then
    no summary (``t_end_s`` is the last progress line's time)."""
    tmp = Path(tempfile.mkdtemp())
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    if size_m is not None:
        prof["/**/guidance"]["ros__parameters"]["size_m"] = size_m
    pfile = tmp / "profile.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    out = tmp / "run"
    t0 = time.monotonic()
    proc = subprocess.Popen(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile",
                             str(pfile), "--out", str(out), "--controller", controller,
                             "--handling", handling, "--no-plots"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    lines = []

    def read():
        for line in proc.stdout:
            lines.append(line)
            if on_line is not None:
                on_line(line)
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    last = {}
    ended = False
    plant = out / "logs" / "plant.log"

    def progress_s():
        try:
            pts = [int(m.group(2)) for m in map(PROGRESS.match, plant.read_text().splitlines())
                   if m]
        except OSError:
            return 0
        return pts[-1] if pts else 0
    first = None                # (simulated s, graph CPU s) at the first progress line
    now_s = 0
    while proc.poll() is None:
        if sample_cpu and not ended and not (out / "summary.json").exists():
            cpu = node_cpu(str(tmp))
            if cpu:
                last = cpu
                now_s = progress_s()
                if first is None and now_s > 0:
                    first = (now_s, sum(cpu.values()))
        if until_sim_s is not None and not ended and progress_s() >= until_sim_s:
            proc.terminate()
            ended = True
        time.sleep(0.2)
    reader.join(timeout=30)
    wall = time.monotonic() - t0
    if proc.returncode != 0 and not ended:
        raise SystemExit(f"run_4corner failed ({proc.returncode}):\n" + "".join(lines[-30:]))
    plant_log = plant.read_text()
    progress = [ln for ln in plant_log.splitlines() if "real-time factor" in ln]
    rtf = [float(x) for x in re.findall(r"real-time factor ([\d.]+)x", plant_log)]
    t_end = json.loads((out / "summary.json").read_text())["t_end_s"] if not ended \
        else float(progress_s())
    step_us = float("nan")
    if first is not None and now_s > first[0]:
        step_us = (sum(last.values()) - first[1]) / ((now_s - first[0]) * 100) * 1e6
    return {"rtf": rtf[-1] if rtf else float("nan"), "steady_rtf": steady_rtf(plant_log),
            "step_cpu_us": step_us,
            "t_end_s": t_end,
            "steps": int(round(t_end * 100)), "wall_s": wall,
            "run_wall_s": t_end / rtf[-1] if rtf else float("nan"), "node_cpu_s": last,
            "out": out, "progress": progress[-1].split(": ", 1)[1] if progress else "-",
            "log": "".join(lines), "completed": not ended}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=float, default=None, help="square side (m); profile default")
    ap.add_argument("--controller", default="l1")
    ap.add_argument("--handling", default="mrs")
    args = ap.parse_args()
    r = run_4corner(args.size, args.controller, args.handling)
    t_sim, steps, last = r["t_end_s"], r["steps"], r["node_cpu_s"]
    print(f"lockstep run: {t_sim:.1f} s simulated, {steps} steps; plant's last progress line: "
          f"{r['progress']} ({r['steady_rtf']:.2f}x after the first 10 s); whole command "
          f"{r['wall_s']:.0f} s "
          f"wall (setup, start-up, evaluation and shutdown included)")
    total = sum(last.values())
    print(f"\nCPU per simulated step (sampled just before completion), {total:.1f} s in all:")
    for name, sec in sorted(last.items(), key=lambda kv: -kv[1]):
        print(f"  {name:12s} {sec:7.1f} s  {sec / steps * 1e6:7.0f} us/step")
    print(f"  {'total':12s} {total:7.1f} s  {total / steps * 1e6:7.0f} us/step "
          f"(2 cores: at best {2.0 / (total / steps) / 100:.1f}x real time on CPU alone)")
    message_work()
    publish_cost()


def message_work():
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



def publish_cost():
    # one reliable publication, with 1 and 3 subscriber processes: CPU of the publishing process
    import sys  # noqa
    import rclpy  # noqa
    from geometry_msgs.msg import WrenchStamped  # noqa
    from csad_common.qos import DATA  # noqa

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


if __name__ == "__main__":
    main()
