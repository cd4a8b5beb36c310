"""Real-time factor of the full lockstep DDS run (scripts/run_4corner.sh, every node a process
started by `ros2 run`) and where its time goes: the CPU time of each node per simulated step,
the publications and deliveries per step (counted from the run's bag: messages per topic per
step, times the subscriptions of each topic seen on the graph by a probe during the run),
against the cost of the message work a step needs, measured here in-process.

Run: python benchmarks/bench_lockstep.py [--size 4.0] [--controller l1] [--handling mrs]
     [--until-s S] [--no-micro] [--set NODE.PARAM=VALUE ...] [--threads S]
     [--shadow once|drain20]
(--size 0.5 shrinks the square for a quick look; --until-s 60 ends the run after 60 s
simulated, for a short measurement under load; --set plant.node.clock_period_s=0.0 runs a
profile variant, e.g. /clock at every step, the former graph, for a before/after.)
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

#: Lists the subscriptions and publishers of every topic of the graph (the run's domain) once
#: the plant has started stepping, as JSON on one line, and exits.
PROBE = """
import json, sys, time, rclpy
rclpy.init()
n = rclpy.create_node('bench_probe')
t_end = time.monotonic() + float(sys.argv[1])
sets = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
if sets:
    # node.* parameters of the plant (a profile holds only the cores' parameters): set as soon
    # as its parameter service is there, before its start barrier has passed
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters
    cli = n.create_client(SetParameters, '/csad/plant/set_parameters')
    while time.monotonic() < t_end and not cli.wait_for_service(timeout_sec=0.05):
        pass
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                            for k, v in sets.items()])
    fut = cli.call_async(req)
    rclpy.spin_until_future_complete(n, fut, timeout_sec=10.0)
    ok = fut.result() is not None and all(r.successful for r in fut.result().results)
    print('set ' + ('ok' if ok else 'FAILED'), file=sys.stderr, flush=True)
def snap():
    out = {}
    for topic, _types in n.get_topic_names_and_types():
        out[topic] = {
            'subs': sorted(i.node_name for i in n.get_subscriptions_info_by_topic(topic)
                           if i.node_name != 'bench_probe'),
            'pubs': sorted(i.node_name for i in n.get_publishers_info_by_topic(topic)
                           if i.node_name != 'bench_probe')}
    return out
last, same_since = None, time.monotonic()
while time.monotonic() < t_end:
    rclpy.spin_once(n, timeout_sec=0.5)
    cur = snap()
    if cur != last:
        last, same_since = cur, time.monotonic()
    elif time.monotonic() - same_since > 3.0 and '/clock' in cur:
        break
print(json.dumps(last or {}), flush=True)
n.destroy_node()
rclpy.try_shutdown()
"""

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


#: A reader beside the graph that subscribes what the recorder records (every /csad/ topic and
#: /clock, raw, qos.DATA, an empty callback) and takes its messages either as the nodes do
#: (argv[1] "once": EventsExecutor.spin_once(0.1) in a loop) or waking every argv[2] ms of wall
#: time and draining the queue ("drain"); on SIGTERM it prints its CPU from the first
#: state/truth on, the state/truth count and the messages taken, as JSON.
SHADOW = """
import json, os, signal, sys, time, rclpy
from rclpy.experimental.events_executor import EventsExecutor
from csad_common.msgtypes import message_class
from csad_common.qos import DATA
mode, drain_ms = sys.argv[1], float(sys.argv[2])
rclpy.init()
n = rclpy.create_node('bench_shadow')
count, truth, mark = [0], [0], {}
def cb(topic):
    def f(data):
        count[0] += 1
        if topic.endswith('/state/truth'):
            if not mark:
                mark['c0'], mark['n0'] = time.process_time(), count[0]
            truth[0] += 1
    return f
subs = {}
def stop(*_):
    c1 = time.process_time()
    print(json.dumps({'cpu': c1 - mark.get('c0', c1), 'truth': truth[0],
                      'n': count[0] - mark.get('n0', count[0]), 'topics': len(subs)}), flush=True)
    os._exit(0)
signal.signal(signal.SIGTERM, stop)
ex = EventsExecutor()
ex.add_node(n)
t_disc = time.monotonic() + 8.0
while time.monotonic() < t_disc:
    for topic, types in n.get_topic_names_and_types():
        if topic in subs or not (topic.startswith('/csad/') or topic == '/clock'):
            continue
        if topic.endswith('/recorder/progress'):
            continue
        try:
            subs[topic] = n.create_subscription(message_class(types[0]), topic, cb(topic),
                                                DATA, raw=True)
        except Exception:
            pass
    ex.spin_once(timeout_sec=0.2)
print('subscribed ' + str(len(subs)), file=sys.stderr, flush=True)
if mode == 'drain':
    while True:
        time.sleep(drain_ms / 1e3)
        misses = 0
        while misses < 2:
            c = count[0]
            ex.spin_once(timeout_sec=0.0)
            misses = misses + 1 if count[0] == c else 0
else:
    while True:
        ex.spin_once(timeout_sec=0.1)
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


def probe_env(domain: str) -> dict:
    """The environment of a process on the run's domain, discovery as run_4corner.sh sets it."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST":
        xml = str(ROOT / "config/fastdds/loopback.xml")
        env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", xml)
        env.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", xml)
    return env


def bag_counts(bag: Path) -> dict:
    """{topic: messages} from a bag's metadata.yaml (the recorder rewrites it as it goes)."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: int(t["message_count"])
            for t in info["topics_with_message_count"]}


def run_4corner(size_m=None, controller="l1", handling="mrs", on_line=None, env=None,
                sample_cpu=True, until_sim_s=None, probe=False, sets=()) -> dict:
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
    no summary (``t_end_s`` is the last progress line's time). ``step_node_us``: per node, its
    CPU per step over the same window. With ``probe`` a probe process on the run's domain
    lists every topic's subscriptions and publishers once the graph stands (``graph``:
    {topic: {'subs': [node, ...], 'pubs': [...]}}); ``bag_counts``: the bag's messages per
    topic. ``sets``: ``("node.param=value", ...)`` written into the profile (e.g.
    ``plant.node.clock_period_s=0.0``)."""
    tmp = Path(tempfile.mkdtemp())
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    if size_m is not None:
        prof["/**/guidance"]["ros__parameters"]["size_m"] = size_m
    plant_sets = {}
    for item in sets:
        key, value = item.split("=", 1)
        node, *path = key.split(".")
        if node == "plant" and path[0] == "node":
            # the plant's node.* settings are not profile parameters: the probe sets them
            plant_sets[".".join(path)] = yaml.safe_load(value)
            probe = True
            continue
        d = prof.setdefault(f"/**/{node}", {}).setdefault("ros__parameters", {})
        for part in path[:-1]:
            d = d.setdefault(part, {})
        d[path[-1]] = yaml.safe_load(value)
    pfile = tmp / "profile.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    out = tmp / "run"
    t0 = time.monotonic()
    proc = subprocess.Popen(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile",
                             str(pfile), "--out", str(out), "--controller", controller,
                             "--handling", handling, "--no-plots"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)
    lines = []
    probe_out = {}

    def run_probe(domain):
        try:
            r = subprocess.run([sys.executable, "-c", PROBE, "120", json.dumps(plant_sets)],
                               capture_output=True, text=True, env=probe_env(domain),
                               timeout=180)
            probe_out["graph"] = json.loads(r.stdout.strip().splitlines()[-1])
            probe_out["set"] = r.stderr.strip()[-200:]
        except (subprocess.TimeoutExpired, IndexError, ValueError) as exc:
            probe_out["error"] = repr(exc)
    probe_thread = None

    def read():
        nonlocal probe_thread
        for line in proc.stdout:
            lines.append(line)
            if on_line is not None:
                on_line(line)
            m = re.search(r", domain (\d+)$", line.strip())
            if probe and m and probe_thread is None:
                probe_thread = threading.Thread(target=run_probe, args=(m.group(1),),
                                                daemon=True)
                probe_thread.start()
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
    first_nodes = {}            # per node CPU s at the first progress line
    now_s = 0
    while proc.poll() is None:
        if sample_cpu and not ended and not (out / "summary.json").exists():
            cpu = node_cpu(str(tmp))
            if cpu:
                last = cpu
                now_s = progress_s()
                if first is None and now_s > 0:
                    first = (now_s, sum(cpu.values()))
                    first_nodes = dict(cpu)
        if until_sim_s is not None and not ended and progress_s() >= until_sim_s:
            proc.terminate()
            ended = True
        time.sleep(0.2)
    reader.join(timeout=30)
    if probe_thread is not None:
        probe_thread.join(timeout=200)
    wall = time.monotonic() - t0
    if proc.returncode != 0 and not ended:
        raise SystemExit(f"run_4corner failed ({proc.returncode}):\n" + "".join(lines[-30:]))
    plant_log = plant.read_text()
    progress = [ln for ln in plant_log.splitlines() if "real-time factor" in ln]
    rtf = [float(x) for x in re.findall(r"real-time factor ([\d.]+)x", plant_log)]
    t_end = json.loads((out / "summary.json").read_text())["t_end_s"] if not ended \
        else float(progress_s())
    step_us = float("nan")
    step_node_us = {}
    if first is not None and now_s > first[0]:
        steps_w = (now_s - first[0]) * 100
        step_us = (sum(last.values()) - first[1]) / steps_w * 1e6
        step_node_us = {k: (v - first_nodes.get(k, 0.0)) / steps_w * 1e6
                        for k, v in last.items()}
    try:
        counts = bag_counts(out / "bag")
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        counts = {}
    return {"rtf": rtf[-1] if rtf else float("nan"), "steady_rtf": steady_rtf(plant_log),
            "step_cpu_us": step_us, "step_node_us": step_node_us,
            "window_s": (now_s - first[0]) if first is not None else float("nan"),
            "graph": probe_out.get("graph"), "probe_error": probe_out.get("error"),
            "probe_set": probe_out.get("set"),
            "bag_counts": counts,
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
    ap.add_argument("--until-s", type=float, default=None,
                    help="end the run once the plant's progress reaches this simulated time "
                         "(s; default: the whole 4-corner test)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="a profile parameter for this run, e.g. plant.node.clock_period_s=0.0")
    ap.add_argument("--no-micro", action="store_true",
                    help="only the run (no in-process message work and publish cost)")
    ap.add_argument("--shadow", default=None, metavar="once|drainMS",
                    help="a recorder-like reader beside the graph (every /csad/ topic and "
                         "/clock, raw, empty callbacks), taking its messages as the nodes do "
                         "('once') or waking every MS ms and draining its queue ('drain20'): "
                         "its CPU per step")
    ap.add_argument("--threads", type=float, default=0.0, metavar="S",
                    help="also sample every node's threads for S s of wall time from the "
                         "plant's first progress line (benchmarks/bench_threads.py: CPU and "
                         "context switches per step, Python thread against Fast DDS')")
    args = ap.parse_args()
    load0 = os.getloadavg()
    threads_out = []

    shadow = []

    def on_line(line):
        d = re.search(r", domain (\d+)$", line.strip())
        if args.shadow and d and not shadow:
            mode, ms = ("drain", float(args.shadow[5:] or 20)) \
                if args.shadow.startswith("drain") else ("once", 0.0)
            shadow.append(subprocess.Popen([sys.executable, "-c", SHADOW, mode, str(ms)],
                                           stdout=subprocess.PIPE, text=True,
                                           env=probe_env(d.group(1))))
        m = re.match(r"run directory: (\S+)", line.strip())
        if args.threads > 0 and m and not threads_out:
            threads_out.append("")
            threading.Thread(target=_sample_threads, args=(Path(m.group(1)), args.threads,
                                                           threads_out), daemon=True).start()
    r = run_4corner(args.size, args.controller, args.handling, until_sim_s=args.until_s,
                    probe=True, sets=args.set, on_line=on_line)
    t_wait = time.monotonic() + 10.0
    while args.threads > 0 and len(threads_out) < 2 and time.monotonic() < t_wait:
        time.sleep(0.2)
    load1 = os.getloadavg()
    if r.get("probe_set"):
        print(f"plant parameters set by the probe: {r['probe_set']}")
    t_sim, steps, last = r["t_end_s"], r["steps"], r["node_cpu_s"]
    print(f"lockstep run{' (' + ', '.join(args.set) + ')' if args.set else ''}: {t_sim:.1f} s "
          f"simulated, {steps} steps; plant's last progress line: "
          f"{r['progress']} ({r['steady_rtf']:.2f}x after the first 10 s); whole command "
          f"{r['wall_s']:.0f} s "
          f"wall (setup, start-up, evaluation and shutdown included); load average "
          f"{load0[0]:.2f} before, {load1[0]:.2f} after")
    total = sum(last.values())
    print(f"\nCPU per simulated step (sampled just before completion), {total:.1f} s in all; "
          f"'steady': from the first progress line on ({r['window_s']:.0f} s simulated, "
          f"start-up left out):")
    for name, sec in sorted(last.items(), key=lambda kv: -kv[1]):
        print(f"  {name:12s} {sec:7.1f} s  {sec / steps * 1e6:7.0f} us/step   steady "
              f"{r['step_node_us'].get(name, float('nan')):7.0f} us/step")
    print(f"  {'total':12s} {total:7.1f} s  {total / steps * 1e6:7.0f} us/step   steady "
          f"{r['step_cpu_us']:7.0f} us/step "
          f"(2 cores: at best {2.0 / (total / steps) / 100:.1f}x real time on CPU alone)")
    message_breakdown(r, steps)
    if shadow:
        sp = shadow[0]
        sp.terminate()
        try:
            res = json.loads(sp.communicate(timeout=20)[0].strip().splitlines()[-1])
            per = res["cpu"] / res["truth"] * 1e6 if res["truth"] else float("nan")
            print(f"\nshadow reader ({args.shadow}): {res['topics']} topics, {res['n']} "
                  f"messages over {res['truth']} steps ({res['n'] / max(res['truth'], 1):.2f} "
                  f"a step): {per:.0f} us of CPU a step, "
                  f"{res['cpu'] / max(res['n'], 1) * 1e6:.1f} us a message")
        except (subprocess.TimeoutExpired, IndexError, ValueError, KeyError) as exc:
            sp.kill()
            print(f"\nshadow reader: no result ({exc!r})")
    if args.threads > 0:
        print("\n" + (threads_out[1] if len(threads_out) > 1 else
                      "threads: no sample (the run ended before the window)"))
    if r["completed"]:
        tot = json.loads((r["out"] / "summary.json").read_text())["metrics"]["total"]
        print("\nthe run's numbers (summary.json): " + ", ".join(
            f"{k.upper() if k != 'energy' else k} {tot[k]:.4f}" for k in
            ("iae", "iaew", "iadc", "energy") if isinstance(tot.get(k), (int, float))))
    if not args.no_micro:
        message_work()
        publish_cost()


def _sample_threads(run_dir: Path, seconds: float, out: list):
    """bench_threads.py over ``seconds`` from the plant's first progress line (this run's
    processes only: their command lines hold the run's folder); its report into ``out``."""
    plant = run_dir / "logs" / "plant.log"
    t_end = time.monotonic() + 120.0
    while time.monotonic() < t_end:
        try:
            if any(PROGRESS.match(ln) for ln in plant.read_text().splitlines()):
                break
        except OSError:
            pass
        time.sleep(0.2)
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_threads.py"),
                        str(seconds), "--bag", str(run_dir / "bag"), "--tag",
                        str(run_dir.parent)], capture_output=True, text=True)
    out.append(r.stdout + r.stderr)


def message_breakdown(r, steps):
    """Publications and deliveries per step: the bag's messages per topic per step, times the
    topic's subscriptions (the probe's view of the graph: each subscription is a delivery, the
    recorder's and rclpy's own /clock subscription included)."""
    counts, graph = r["bag_counts"], r["graph"]
    if not counts:
        print("\nno bag counts (no metadata.yaml in the run's bag)")
        return
    if not graph:
        print(f"\nno graph from the probe ({r.get('probe_error')}): messages per step only")
        graph = {}
    # the bag's own samples: state/truth is one a sample (the bag may run past the window)
    truth = [n for t, n in counts.items() if t.endswith("/state/truth")]
    steps = truth[0] if truth and truth[0] > 0 else steps
    print(f"\nmessages per simulated step, from the bag ({steps} samples: its state/truth; "
          "topics the recorder skips, e.g. /recorder/progress, /rosout, /parameter_events, "
          "are not in it):")
    print(f"  {'topic':34s} {'msgs/step':>9s} {'subs':>4s} {'deliv/step':>10s}  subscribers")
    pubs = deliveries = 0.0
    per_node: dict = {}
    for topic, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        per = n / steps
        subs = graph.get(topic, {}).get("subs", [])
        d = per * len(subs)
        pubs += per
        deliveries += d
        for s in subs:
            per_node[s] = per_node.get(s, 0.0) + per
        print(f"  {topic:34s} {per:9.3f} {len(subs):4d} {d:10.3f}  {', '.join(subs)}")
    print(f"  {'total':34s} {pubs:9.3f} {'':4s} {deliveries:10.3f}")
    if per_node:
        print("  deliveries per step by receiving node: " + ", ".join(
            f"{k} {v:.2f}" for k, v in sorted(per_node.items(), key=lambda kv: -kv[1])))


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
    print("\nthe CPU per step above is mostly the DDS work of the publications and deliveries "
          "counted above, in Python processes, not the cores (tens of us).")


if __name__ == "__main__":
    main()
