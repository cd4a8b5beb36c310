"""What one delivery and one publication cost in rclpy on this machine, and where it goes.

Two processes: this one publishes nav_msgs/Odometry (reliable, the graph's DATA QoS) at a fixed
period, one message per wake-up as in the lockstep graph; a subscriber process receives them
with one of several executors / subscription kinds and reports its own CPU time per message
(process CPU, robust to load; its idle CPU while spinning with nothing to do is subtracted).
Then the publishing side: CPU of this process per publication, typed message vs pre-serialized
bytes (``Publisher.publish(bytes)``), with one subscriber process. Then the in-process costs of
building, serializing and decoding each per-step type (rclpy against csad_common.cdr).

Run: python benchmarks/bench_delivery.py [--n 1500] [--period-ms 2] [--only delivery|publish|codec]
(about 90 s; on a quiet machine for the README's figures; say ``uptime`` beside them).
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
sub = node.create_subscription(Odometry, "bench_delivery", cb, DATA, raw=raw)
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


def start_sub(mode):
    p = subprocess.Popen([sys.executable, "-c", SUB, mode], stdin=subprocess.PIPE,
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
        pub = node.create_publisher(Odometry, f"bench_delivery", DATA)
        p = start_sub(mode)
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
    pub = node.create_publisher(Odometry, "bench_delivery", DATA)
    p = start_sub("events_once_raw")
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
    ap.add_argument("--only", choices=["delivery", "publish", "codec"])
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
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
