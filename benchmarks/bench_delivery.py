"""What one delivery and one publication cost in rclpy on this machine, and where it goes.

Two processes: this one publishes nav_msgs/Odometry (reliable, the graph's DATA QoS) at a fixed
period, one message per wake-up as in the lockstep graph; a subscriber process receives them
with one of several executors / subscription kinds and reports its own CPU time per message
(process CPU, robust to load; its idle CPU while spinning with nothing to do is subtracted).
Then the publishing side: CPU of this process per publication, typed message vs pre-serialized
bytes (``Publisher.publish(bytes)``), with one subscriber process. Then the in-process costs of
building, serializing and decoding each per-step type (rclpy against csad_common.cdr).

Then the suspects of the in-graph delivery cost (``--only suspects``), one at a time against a
base (the graph's DATA QoS, one topic, the nodes' EventsExecutor.spin_once loop): the history
depth (100000, 1000, 100, KEEP_ALL), best effort, several topics in the receiving process, more
matched writers and readers, timers, use_sim_time with a /clock subscription, a clock read per
message, a large Python heap, the executor kind, several messages per wake-up, a receiver that
wakes every few ms and drains its queue, two busy processes beside it. Each row gives the
receiving process's CPU per delivery split into its Python thread and Fast DDS' threads (from
/proc schedstat) and its context switches per delivery; ``--reps R`` interleaves R rounds and
prints medians and the differences to the base of the same round (the figures swing with load).

Run: python benchmarks/bench_delivery.py [--n 1500] [--period-ms 2]
        [--only delivery|publish|codec|suspects] [--suspect NAME ...] [--reps R]
(about 4 min for everything; ``--only suspects --reps 3`` about 7 min; on a quiet machine for the
README's figures; say ``uptime`` beside them).
"""
import argparse
import fcntl
import json
import os
import subprocess
import sys
import threading
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The subscriber process: argv = mode; stdin lines "start" / "stop N" from the publisher.
SUB = r'''
import json, os, sys, threading, time
import rclpy
from nav_msgs.msg import Odometry
from csad_common.qos import DATA
mode = sys.argv[1]
raw = "raw" in mode
rclpy.init()
node = rclpy.create_node("bench_sub")
count = [0]
state = {}
if mode.endswith("decode"):
    from csad_common import fastsub
    def cb(m):
        f = fastsub.odometry(m)
        fastsub.odom_state(f)
        count[0] += 1
elif mode.endswith("odomstate"):
    from csad_common.msgs import odom_to_state, stamp_to_ns
    def cb(m):
        odom_to_state(m)
        stamp_to_ns(m.header.stamp)
        count[0] += 1
else:
    def cb(m):
        count[0] += 1
sub = node.create_subscription(Odometry, sys.argv[2], cb, DATA, raw=raw)
if mode.startswith("events"):
    from rclpy.experimental.events_executor import EventsExecutor
    ex = EventsExecutor()
elif mode.startswith("single"):
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
else:
    ex = None
if ex is not None:
    ex.add_node(node)

def control():
    print("ready", flush=True)
    for line in sys.stdin:
        w = line.split()
        if w[0] == "idle":
            # idle CPU per second of this mode, matched, with nothing to receive
            c0, t0 = time.process_time(), time.monotonic()
            time.sleep(1.0)
            state["idle"] = (time.process_time() - c0) / (time.monotonic() - t0)
            print("idled", flush=True)
        elif w[0] == "start":
            state["c0"], state["t0"], state["n0"] = time.process_time(), time.monotonic(), count[0]
        elif w[0] == "stop":
            want = int(w[1])
            t_end = time.monotonic() + 5.0
            while not mode.startswith("nospin") and count[0] - state["n0"] < want \
                    and time.monotonic() < t_end:
                time.sleep(0.01)       # the last messages still on their way
            c1, t1 = time.process_time(), time.monotonic()
            n = want if mode.startswith("nospin") else count[0] - state["n0"]
            print(json.dumps({"cpu": c1 - state["c0"], "wall": t1 - state["t0"], "n": n,
                              "idle": state.get("idle", 0.0)}), flush=True)
            os._exit(0)

threading.Thread(target=control, daemon=True).start()
if mode.startswith("nospin"):
    while True:
        time.sleep(1.0)
elif mode.startswith("events_spin"):
    ex.spin()
else:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
'''

MODES = [
    ("nospin_typed", "no executor: DDS receive only (the subscription exists, nothing taken)"),
    ("events_once_raw", "EventsExecutor, spin_once(0.1) loop, raw=True, empty callback"),
    ("events_once_raw_decode", "  + csad_common.fastsub.odometry + odom_state in the callback"),
    ("events_once_typed", "EventsExecutor, spin_once(0.1) loop, typed, empty callback"),
    ("events_once_typed_odomstate", "  + msgs.odom_to_state + stamp_to_ns (the nodes before)"),
    ("events_spin_raw", "EventsExecutor.spin(), raw=True, empty callback"),
    ("events_spin_typed", "EventsExecutor.spin(), typed, empty callback"),
    ("single_once_raw", "SingleThreadedExecutor, spin_once(0.1) loop, raw=True"),
    ("single_once_typed", "SingleThreadedExecutor, spin_once(0.1) loop, typed"),
]


#: The receiving process of the suspects (``suspects``): argv[1] = JSON configuration (topics,
#: QoS, executor, timers, use_sim_time); stdin lines as SUB's. Reports its CPU per message, the
#: per-thread split (Python main thread against Fast DDS' threads) and its context switches.
SUSPECT_SUB = r"""
import gc, json, os, sys, threading, time
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy
from nav_msgs.msg import Odometry
cfg = json.loads(sys.argv[1])
heap = [[i] for i in range(cfg.get("heap", 0))]   # long-lived objects, as a node's modules
rclpy.init()
over = [Parameter("use_sim_time", value=True)] if cfg.get("sim_time") else []
node = rclpy.create_node("bench_suspect_sub", parameter_overrides=over)
if cfg["depth"] > 0:
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=cfg["depth"],
                     reliability=ReliabilityPolicy.RELIABLE if cfg["reliable"] else
                     ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
else:
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                     reliability=ReliabilityPolicy.RELIABLE if cfg["reliable"] else
                     ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
count = [0]
clock_now = cfg.get("clock_now", False)
def cb(m):
    if clock_now:
        node.get_clock().now().nanoseconds
    count[0] += 1
subs = [node.create_subscription(Odometry, f"{cfg['prefix']}_{k}", cb, qos, raw=cfg.get("raw", True))
        for k in range(cfg["topics"])]
fired = [0]
timers = [node.create_timer(cfg.get("timer_s", 1.0), lambda: fired.__setitem__(0, fired[0] + 1))
          for _ in range(cfg.get("timers", 0))]
spin = cfg.get("spin", "once")
if spin == "single":
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
else:
    from rclpy.experimental.events_executor import EventsExecutor
    ex = EventsExecutor()
ex.add_node(node)
state = {}

def threads():
    cpu, cs = {"main": 0.0, "dds": 0.0}, 0
    for tid in os.listdir("/proc/self/task"):
        try:
            run_ns = int(open(f"/proc/self/task/{tid}/schedstat").read().split()[0])
            sts = open(f"/proc/self/task/{tid}/status").read()
            comm = open(f"/proc/self/task/{tid}/comm").read().strip()
        except OSError:
            continue
        k = "dds" if comm.startswith("dds.") else "main"
        cpu[k] += run_ns * 1e-9   # schedstat: ns of CPU (stat's ticks are 10 ms)
        cs += sum(int(l.split()[1]) for l in sts.splitlines() if "ctxt_switches" in l)
    return cpu, cs

def control():
    print("ready", flush=True)
    for line in sys.stdin:
        w = line.split()
        if w[0] == "idle":
            c0, t0 = time.process_time(), time.monotonic()
            th0, cs0 = threads()
            time.sleep(1.0)
            dt = time.monotonic() - t0
            th1, cs1 = threads()
            state["idle"] = (time.process_time() - c0) / dt
            state["idle_th"] = {k: (th1[k] - th0[k]) / dt for k in th0}
            state["idle_cs"] = (cs1 - cs0) / dt
            print("idled", flush=True)
        elif w[0] == "start":
            state["c0"], state["t0"], state["n0"] = time.process_time(), time.monotonic(), count[0]
            state["th0"], state["cs0"] = threads()
            state["f0"] = fired[0]
        elif w[0] == "stop":
            want = int(w[1])
            t_end = time.monotonic() + 5.0
            while count[0] - state["n0"] < want and time.monotonic() < t_end:
                time.sleep(0.01)
            c1, t1 = time.process_time(), time.monotonic()
            th1, cs1 = threads()
            wall = t1 - state["t0"]
            n = count[0] - state["n0"]
            print(json.dumps({
                "cpu": c1 - state["c0"] - state["idle"] * wall, "wall": wall, "n": n,
                "th": {k: th1[k] - state["th0"][k] - state["idle_th"][k] * wall for k in th1},
                "cs": cs1 - state["cs0"] - state["idle_cs"] * wall,
                "fired": fired[0] - state["f0"]}), flush=True)
            os._exit(0)

threading.Thread(target=control, daemon=True).start()
if spin == "spin":
    ex.spin()
elif spin == "drain":
    # wake every drain_ms of wall time and take everything queued (spin_once(0) while it ran
    # a callback): one executor wake-up per batch instead of one per message
    pause = cfg["drain_ms"] / 1e3
    while rclpy.ok():
        time.sleep(pause)
        misses = 0
        while misses < 2:
            c = count[0] + fired[0]
            ex.spin_once(timeout_sec=0.0)
            misses = misses + 1 if count[0] + fired[0] == c else 0
else:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
"""

#: A matched reader that is not measured (more readers per writer): all the topics, same QoS.
EXTRA_READER = r"""
import json, sys, rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy
from nav_msgs.msg import Odometry
cfg = json.loads(sys.argv[1])
rclpy.init()
node = rclpy.create_node("bench_extra_reader")
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST if cfg["depth"] > 0 else HistoryPolicy.KEEP_ALL,
                 depth=max(cfg["depth"], 1),
                 reliability=ReliabilityPolicy.RELIABLE if cfg["reliable"] else
                 ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
subs = [node.create_subscription(Odometry, f"{cfg['prefix']}_{k}", lambda m: None, qos, raw=True)
        for k in range(cfg["topics"])]
print("ready", flush=True)
try:
    while rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
except Exception:
    pass
"""

#: (name, what, configuration): one suspect at a time against BASE (the graph's DATA QoS, one
#: topic, the nodes' executor loop: EventsExecutor.spin_once(0.1) as csad_common.spin.run).
BASE = {"topics": 1, "depth": 100000, "reliable": True, "spin": "once", "timers": 0,
        "sim_time": False, "writers": 1, "readers": 0, "raw": True, "per_round": 1}
SUSPECTS = [
    ("base", "DATA QoS (KEEP_LAST 100000, reliable), 1 topic, EventsExecutor.spin_once", {}),
    ("depth1000", "  KEEP_LAST 1000", {"depth": 1000}),
    ("depth100", "  KEEP_LAST 100", {"depth": 100}),
    ("keepall", "  KEEP_ALL", {"depth": 0}),
    ("besteffort", "  best effort (depth 100000) on both sides", {"reliable": False}),
    ("topics4", "  4 topics in the receiving process, one message each per round",
     {"topics": 4}),
    ("writers3", "  3 writers on the topic (one message per round, in turn)", {"writers": 3}),
    ("readers2", "  2 more matched reader processes", {"readers": 2}),
    ("timers3", "  3 wall timers armed (1 s) in the executor", {"timers": 3}),
    ("simtime", "  use_sim_time, /clock (qos.CLOCK) every 10th round", {"sim_time": True}),
    ("simtimers", "  use_sim_time, /clock every 10th round, 3 timers of 1 s simulated",
     {"sim_time": True, "timers": 3}),
    ("clocknow", "  get_clock().now() in every callback (as the nodes' stamp checks)",
     {"clock_now": True}),
    ("heap", "  500000 long-lived Python objects in the process (the nodes' modules)",
     {"heap": 500000}),
    ("spin", "  EventsExecutor.spin() instead of spin_once(0.1) (the wheels' spin() delivers "
     "nothing here: csad_common.spin)", {"spin": "spin"}),
    ("drain5", "  wake every 5 ms of wall time and drain the queue (spin_once(0) while it runs "
     "callbacks)", {"spin": "drain", "drain_ms": 5.0}),
    ("drain20", "  the same every 20 ms", {"spin": "drain", "drain_ms": 20.0}),
    ("hog2", "  two busy processes beside it (the graph keeps both cores busy)", {"hogs": 2}),
    ("single", "  SingleThreadedExecutor.spin_once(0.1)", {"spin": "single"}),
    ("typed", "  typed subscription (rclpy deserializes)", {"raw": False}),
    ("burst3", "  3 messages at once per round on the topic (a node's inputs of one step)",
     {"per_round": 3}),
    ("graphlike", "  4 topics + use_sim_time and /clock + 3 timers + 2 more readers + "
     "now() per message", {"topics": 4, "sim_time": True, "timers": 3, "readers": 2,
                          "clock_now": True}),
]


def suspects(node, n, period, only=None, reps=1):
    """Receiving-process CPU per delivery, one suspect at a time (see SUSPECTS); with ``reps``
    > 1 the base and the suspects run interleaved ``reps`` times and each suspect's median and
    its median difference to the base of the same round are printed (the figures swing with
    the load: compare within a round)."""
    import statistics
    names = [nm for nm, _, _ in SUSPECTS if not only or nm in only or nm == "base"]
    rounds = []
    for r in range(reps):
        if reps > 1:
            print(f"\nround {r + 1} of {reps} (load {os.getloadavg()[0]:.2f}):")
        rounds.append(_suspects_round(node, n, period, names))
    if reps > 1:
        print(f"\nmedians over {reps} rounds (us per delivery, receiving process; diff: to the "
              f"base of the same round; load now {os.getloadavg()[0]:.2f}):")
        print(f"  {'us/msg':>7s} {'main':>6s} {'dds':>6s} {'ctx':>5s} {'pub us':>7s} "
              f"{'diff':>7s} {'min..max diff':>15s}  suspect")
        for nm, what, _ in SUSPECTS:
            got = [rd[nm] for rd in rounds if nm in rd]
            if not got:
                continue
            med = {k: statistics.median(g[k] for g in got) for k in got[0]}
            diffs = [rd[nm]["us"] - rd["base"]["us"] for rd in rounds
                     if nm in rd and "base" in rd]
            d = (f"{statistics.median(diffs):+7.1f} {min(diffs):+7.1f}..{max(diffs):+6.1f}"
                 if diffs and nm != "base" else f"{'':7s} {'':15s}")
            print(f"  {med['us']:7.1f} {med['main']:6.1f} {med['dds']:6.1f} {med['ctx']:5.2f} "
                  f"{med['pub']:7.1f} {d}  {what}")
    return rounds


_SEQ = [0]


def _suspects_round(node, n, period, names):
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from csad_common.msgs import ns_to_stamp
    from csad_common.qos import CLOCK
    from rclpy.serialization import serialize_message
    msg = serialize_message(sample_odom())
    print(f"\nsuspects: CPU of the receiving process per delivery, idle subtracted ({n} publication rounds, "
          f"one every {period * 1e3:g} ms; 'main' = its Python thread (executor, take, "
          f"callback), 'dds' = Fast DDS' threads (shared-memory receive, events); ctx = context "
          f"switches per delivery; pub = CPU of the publishing process per publication):")
    print(f"  {'us/msg':>7s} {'main':>6s} {'dds':>6s} {'ctx':>5s} {'pub us':>7s}  suspect")
    res = {}
    c0 = time.process_time()
    for _ in range(200):
        time.sleep(period)
    idle_pub = (time.process_time() - c0) / 200
    for name, what, over in SUSPECTS:
        if name not in names:
            continue
        # topics of their own: a killed receiver's readers stay matched until their lease
        # expires, and a reliable writer keeps sending to them (the publisher's CPU)
        _SEQ[0] += 1
        cfg = dict(BASE, **over, prefix=f"bench_suspect_{os.getpid()}_{_SEQ[0]}")
        if cfg["depth"] > 0:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=cfg["depth"],
                             reliability=ReliabilityPolicy.RELIABLE if cfg["reliable"] else
                             ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
        else:
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE if cfg["reliable"] else
                             ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
        pubs = [[node.create_publisher(Odometry, f"{cfg['prefix']}_{k}", qos)
                 for _ in range(cfg["writers"])] for k in range(cfg["topics"])]
        clock_pub = node.create_publisher(Clock, "/clock", CLOCK) if cfg["sim_time"] else None
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(cfg.get("hogs", 0))]
        extra = [subprocess.Popen([sys.executable, "-c", EXTRA_READER, json.dumps(cfg)],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
                 for _ in range(cfg["readers"])]
        for e in extra:
            e.stdout.readline()
        p = subprocess.Popen([sys.executable, "-c", SUSPECT_SUB, json.dumps(cfg)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            if p.stdout.readline().strip() != "ready":
                raise SystemExit(f"suspect {name}: the subscriber did not start")
            for row in pubs:
                for pub in row:
                    wait_matched(node, pub, 1 + cfg["readers"])
            p.stdin.write("idle\n")
            p.stdin.flush()
            assert p.stdout.readline().strip() == "idled"
            p.stdin.write("start\n")
            p.stdin.flush()
            time.sleep(0.05)
            t_ns, sent = 0, 0
            c0 = time.process_time()
            t_next = time.monotonic()
            for k in range(n):
                t_ns += 10_000_000
                if clock_pub is not None and k % 10 == 0:
                    clock_pub.publish(Clock(clock=ns_to_stamp(t_ns)))
                for row in pubs:
                    for _ in range(cfg["per_round"]):
                        row[sent % len(row)].publish(msg)
                        sent += 1
                t_next += period
                time.sleep(max(0.0, t_next - time.monotonic()))
            pub_us = ((time.process_time() - c0) / n - idle_pub) / (
                cfg["topics"] * cfg["per_round"]) * 1e6
            time.sleep(0.3)
            want = n * cfg["topics"] * cfg["per_round"]
            p.stdin.write(f"stop {want}\n")
            p.stdin.flush()
            out = json.loads(p.stdout.readline())
        finally:
            p.kill()
            p.wait()
            for e in extra + hogs:
                e.kill()
                e.wait()
            for row in pubs:
                for pub in row:
                    node.destroy_publisher(pub)
            if clock_pub is not None:
                node.destroy_publisher(clock_pub)
        if out["n"] == 0:
            print(f"  {'-':>7s}  {what}: delivered nothing")
            continue
        us = out["cpu"] / out["n"] * 1e6
        res[name] = {"us": us, "main": out["th"]["main"] / out["n"] * 1e6,
                     "dds": out["th"]["dds"] / out["n"] * 1e6, "ctx": out["cs"] / out["n"],
                     "pub": pub_us}
        lost = "" if out["n"] == want else f"  ({out['n']} of {want} received)"
        timers = f"  ({out['fired']} timer callbacks)" if cfg["timers"] else ""
        print(f"  {us:7.1f} {out['th']['main'] / out['n'] * 1e6:6.1f} "
              f"{out['th']['dds'] / out['n'] * 1e6:6.1f} {out['cs'] / out['n']:5.2f} "
              f"{pub_us:7.1f}  {what}{lost}{timers}", flush=True)
    return res


def claim_domain():
    """A free domain of the test suite's range (the suite's lock files, so that no test and no
    other benchmark shares it); the caller's ROS_DOMAIN_ID when set."""
    if os.environ.get("ROS_DOMAIN_ID"):
        return None
    locks = Path(os.environ.get("CSAD_DOMAIN_LOCKS", "/tmp/csad-test-domains"))
    locks.mkdir(parents=True, exist_ok=True)
    for d in range(69, 0, -1):
        fh = open(locks / f"{d}.lock", "w")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        os.environ["ROS_DOMAIN_ID"] = str(d)
        return fh
    raise SystemExit("no free ROS domain in 1..69")


def setup_env():
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    xml = str(ROOT / "config" / "fastdds" / "loopback.xml")
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", xml)
    os.environ.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", xml)
    return claim_domain()


def sample_odom():
    from csad_common.msgs import ns_to_stamp, odom_msg
    return odom_msg((1.0, 2.0, 0.3), (0.1, 0.0, 0.01), ns_to_stamp(123456789),
                    (1e-4, 1e-4, 1e-4), (1e-3, 1e-3, 1e-3))


def start_sub(mode, topic):
    p = subprocess.Popen([sys.executable, "-c", SUB, mode, topic], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    if line.strip() != "ready":
        p.kill()
        raise SystemExit(f"subscriber {mode} did not start")
    return p


def wait_matched(node, pub, n=1, timeout=10.0):
    import rclpy
    t_end = time.monotonic() + timeout
    while pub.get_subscription_count() < n and time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)


def delivery(node, n, period):
    from nav_msgs.msg import Odometry
    from csad_common.qos import DATA
    msg = sample_odom()
    print(f"\none delivery of a nav_msgs/Odometry (reliable), CPU of the subscribing process per "
          f"message ({n} messages, one every {period * 1e3:g} ms; its idle CPU subtracted):")
    res = {}
    for k, (mode, what) in enumerate(MODES):
        # a topic of its own: the killed subscribers' readers stay matched until their lease
        # expires, and a reliable writer goes on sending to them
        topic = f"bench_delivery_{os.getpid()}_{k}"
        pub = node.create_publisher(Odometry, topic, DATA)
        p = start_sub(mode, topic)
        try:
            wait_matched(node, pub)
            p.stdin.write("idle\n")
            p.stdin.flush()
            assert p.stdout.readline().strip() == "idled"
            p.stdin.write("start\n")
            p.stdin.flush()
            time.sleep(0.05)
            t_next = time.monotonic()
            for _ in range(n):
                pub.publish(msg)
                t_next += period
                time.sleep(max(0.0, t_next - time.monotonic()))
            time.sleep(0.3)
            p.stdin.write(f"stop {n}\n")
            p.stdin.flush()
            out = json.loads(p.stdout.readline())
        finally:
            p.kill()
            p.wait()
            node.destroy_publisher(pub)
        if out["n"] == 0:
            print(f"     -     {what}: delivered nothing")
            continue
        us = (out["cpu"] - out["idle"] * out["wall"]) / out["n"] * 1e6
        res[mode] = us
        lost = "" if out["n"] == n else f"  ({out['n']} of {n} received)"
        print(f"  {us:6.1f} us  {what}{lost}")
    if "events_once_typed" in res and "events_once_raw" in res:
        print(f"  -> deserialize into a message object inside take: "
              f"{res['events_once_typed'] - res['events_once_raw']:.1f} us; executor + take of the "
              f"bytes + wake-up: {res['events_once_raw'] - res['nospin_typed']:.1f} us; DDS "
              f"receive: {res['nospin_typed']:.1f} us")
    return res


def publish_cost(node, n, period):
    from nav_msgs.msg import Odometry
    from csad_common import fastsub
    from csad_common.msgs import ns_to_stamp, odom_msg
    from csad_common.qos import DATA
    print(f"\none publication of a nav_msgs/Odometry (reliable, one subscriber process), CPU of "
          f"the publishing process per message ({n} messages, one every {period * 1e3:g} ms):")
    c0 = time.process_time()
    for _ in range(n):
        time.sleep(period)
    idle = (time.process_time() - c0) / n
    topic = f"bench_delivery_{os.getpid()}_publish"
    pub = node.create_publisher(Odometry, topic, DATA)
    p = start_sub("events_once_raw", topic)
    wait_matched(node, pub)
    msg = sample_odom()
    pre = fastsub.odom_cdr((1.0, 2.0, 0.3), (0.1, 0.0, 0.01), 0, 123456789, (1e-4,) * 3,
                           (1e-3,) * 3)
    eta, nu = (1.0, 2.0, 0.3), (0.1, 0.0, 0.01)
    variants = [
        ("build (msgs.odom_msg) + publish(message)",
         lambda k: pub.publish(odom_msg(eta, nu, ns_to_stamp(k), (1e-4,) * 3, (1e-3,) * 3))),
        ("publish(message) of one built message", lambda k: pub.publish(msg)),
        ("encode (fastsub.odom_cdr) + publish(bytes)",
         lambda k: pub.publish(fastsub.odom_cdr(eta, nu, 0, k, (1e-4,) * 3, (1e-3,) * 3))),
        ("publish(bytes) of one encoded message", lambda k: pub.publish(pre)),
    ]
    res = {}
    try:
        for what, fn in variants:
            c0 = time.process_time()
            t_next = time.monotonic()
            for k in range(n):
                fn(k)
                t_next += period
                time.sleep(max(0.0, t_next - time.monotonic()))
            us = ((time.process_time() - c0) / n - idle) * 1e6
            res[what] = us
            print(f"  {us:6.1f} us  {what}")
    finally:
        p.kill()
        p.wait()
        node.destroy_publisher(pub)
    return res


CODEC = r'''
import sys, time, timeit
from rclpy.serialization import deserialize_message, serialize_message
from csad_common import cdr, fastsub
from csad_common.msgs import ns_to_stamp, odom_msg, pose_msg, target_msg, wrench_msg
from sensor_msgs.msg import JointState
from rosgraph_msgs.msg import Clock
st = ns_to_stamp(123456789)
js = lambda: JointState(name=[f"t{i}" for i in range(6)], position=[0.1] * 6, velocity=[0.0] * 6,
                        effort=[0.5] * 6)
rows = [("PoseStamped", lambda: pose_msg((1.0, 2.0, 0.3), st), cdr.pose_stamped_fields, None),
        ("Odometry", lambda: odom_msg((1.0, 2.0, 0.3), (0.1, 0.0, 0.01), st), cdr.odometry,
         lambda: fastsub.odom_cdr((1.0, 2.0, 0.3), (0.1, 0.0, 0.01), 0, 123456789)),
        ("WrenchStamped", lambda: wrench_msg((1.0, 0.5, 0.2), st), cdr.wrench_stamped_fields,
         lambda: fastsub.wrench_cdr((1.0, 0.5, 0.2), 0, 123456789)),
        ("MultiDOFJointTrajectory", lambda: target_msg((1.0, 2.0, 0.3), (0.0,) * 3, (0.0,) * 3, st,
                                                       "leg:1"), cdr.trajectory,
         lambda: fastsub.target_cdr((1.0, 2.0, 0.3), (0.0,) * 3, (0.0,) * 3, 0, 123456789, "leg:1")),
        ("JointState (6)", js, cdr.joint_state, None),
        ("Clock", lambda: Clock(clock=st), cdr.clock, None)]
n = 3000
t = lambda f: timeit.Timer(f, timer=time.process_time).timeit(n) / n * 1e6   # CPU time
for name, mk, fast, enc in rows:
    m = mk()
    b = serialize_message(m)
    cls = type(m)
    print(f"  {name:24s} {t(mk):6.1f} {t(lambda: serialize_message(m)):6.1f} "
          f"{t(lambda: deserialize_message(b, cls)):7.1f} {t(lambda: fast(b)):6.1f} "
          + (f"{t(enc):7.1f}" if enc else "      -"))
'''


def codec():
    print("\nin-process, per message (us): build (msgs) / serialize (rclpy) / deserialize "
          "(rclpy) / fast decode (cdr) / fast build+encode (fastsub)")
    for check in ("", "1"):
        env = dict(os.environ, ROS_PYTHON_CHECK_FIELDS=check)
        print(f" ROS_PYTHON_CHECK_FIELDS={check or '(unset)'}:")
        subprocess.run([sys.executable, "-c", CODEC], env=env, check=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1500, help="messages per variant")
    ap.add_argument("--period-ms", type=float, default=2.0)
    ap.add_argument("--only", choices=["delivery", "publish", "codec", "suspects"])
    ap.add_argument("--suspect", action="append", default=None, metavar="NAME",
                    help="with --only suspects: just these ("
                         + ", ".join(n for n, _, _ in SUSPECTS) + "; base always runs)")
    ap.add_argument("--reps", type=int, default=1,
                    help="suspects: interleaved rounds (medians and differences to the base)")
    args = ap.parse_args()
    lock = setup_env()  # noqa: F841 - held for the process's life
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} (1 and 5 min), "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}")
    if args.only in (None, "codec"):
        codec()
    if args.only == "codec":
        return
    import rclpy
    rclpy.init()
    node = rclpy.create_node("bench_delivery_pub")
    try:
        if args.only in (None, "delivery"):
            delivery(node, args.n, args.period_ms / 1e3)
        if args.only in (None, "publish"):
            publish_cost(node, args.n, args.period_ms / 1e3)
        if args.only in (None, "suspects"):
            suspects(node, args.n, args.period_ms / 1e3, args.suspect, args.reps)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
