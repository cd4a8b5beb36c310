"""Item 9: under CPU load (busy-loop processes on every core) and a 1 s stall of the recorder,
every sample of every stream topic reaches the bag: /clock (qos.CLOCK), a data topic
(qos.DATA) and /diagnostics (qos.DIAG); the counts per topic in the bag equal the counts
published. The publishers' history depth is what covers the recorder's lag."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from csad_common.bag import BagReader

_PUBLISHER = """
import json, sys, time, rclpy
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import PoseStamped
from diagnostic_msgs.msg import DiagnosticArray
from csad_common.qos import CLOCK, DATA, DIAG
from csad_common.msgs import ns_to_stamp, pose_msg
rclpy.init()
n = rclpy.create_node('loadpub')
pubs = {'/clock': n.create_publisher(Clock, '/clock', CLOCK),
        '/csad/qualisys/pose': n.create_publisher(PoseStamped, '/csad/qualisys/pose', DATA),
        '/diagnostics': n.create_publisher(DiagnosticArray, '/diagnostics', DIAG)}
t_wait = time.monotonic()
while time.monotonic() - t_wait < 60 and not all(p.get_subscription_count() for p in pubs.values()):
    rclpy.spin_once(n, timeout_sec=0.05)
time.sleep(0.5)
seconds = float(sys.argv[1])
count = dict.fromkeys(pubs, 0)
t0 = time.monotonic(); k = 0
print('start', flush=True)
while time.monotonic() - t0 < seconds:
    st = ns_to_stamp(k * 1_000_000)
    c = Clock(); c.clock = st
    pubs['/clock'].publish(c); count['/clock'] += 1
    if k % 2 == 0:
        pubs['/csad/qualisys/pose'].publish(pose_msg((0.0, 0.0, 0.0), st))
        count['/csad/qualisys/pose'] += 1
    if k % 20 == 0:
        d = DiagnosticArray(); d.header.stamp = st
        pubs['/diagnostics'].publish(d); count['/diagnostics'] += 1
    k += 1
    due = t0 + k * 1e-3                   # 1 kHz /clock, 500 Hz pose, 50 Hz diagnostics
    wait_s = due - time.monotonic()       # read the clock once: it may pass due in between
    if wait_s > 0:
        time.sleep(wait_s)
print(json.dumps(count), flush=True)
time.sleep(float(sys.argv[2]))            # stay: the recorder may still be catching up
"""

_BUSY = "import time\nt = time.monotonic() + {s}\nwhile time.monotonic() < t:\n    pass\n"


def _bag_counts(bag):
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return {}
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]}


@pytest.mark.system
@pytest.mark.slow
def test_no_sample_lost_under_cpu_load_and_a_recorder_stall(tmp_path):
    bag = tmp_path / "load"
    rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(bag)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)
    pub = subprocess.Popen([sys.executable, "-c", _PUBLISHER, "6", "40"],
                           stdout=subprocess.PIPE, text=True)
    busy = []
    try:
        assert pub.stdout.readline().strip() == "start"
        # CPU load for the run (each busy loop ends by itself after 10 s)
        busy = [subprocess.Popen([sys.executable, "-c", _BUSY.format(s=10)])
                for _ in range(2 * (os.cpu_count() or 1))]
        time.sleep(2.0)
        os.killpg(rec.pid, signal.SIGSTOP)          # the recorder stalls 1 s (2000 samples)
        time.sleep(1.0)
        os.killpg(rec.pid, signal.SIGCONT)
        published = json.loads(pub.stdout.readline())
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            got = _bag_counts(bag)
            if all(got.get(t, 0) >= n for t, n in published.items()):
                break
            time.sleep(0.25)
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(timeout=30)
    finally:
        for b in busy:
            b.kill()
            b.wait()
        pub.kill()
        pub.communicate(timeout=30)
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait(timeout=10)
    counts = {}
    for m in BagReader(bag).messages(list(published)):
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts == published, rec.stderr.read()[-2000:]
    assert _bag_counts(bag) == {**_bag_counts(bag), **published}
