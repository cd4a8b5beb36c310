"""Item 8: a bag whose writer died (SIGKILL) is made whole by ``reindex`` (rosbags' AnyReader
and the mcap library's seeking reader open it, metadata.yaml true), and evaluate / plot read a
crashed bag themselves (what is readable, one warning line)."""
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from rosutil import dead_pid

from csad_common.bag import BagError, BagReader, BagWriter, reindex

MAGIC = b"\x89MCAP0\r\n"


def _pose_bytes(k):
    from rclpy.serialization import serialize_message

    from csad_common.msgs import ns_to_stamp, pose_msg
    return serialize_message(pose_msg((0.01 * k, 0.0, 0.0), ns_to_stamp(k * 10_000_000)))


def _meta(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _third_party_counts(bag):
    """Messages per topic as rosbags' AnyReader and mcap's make_reader (seeking) read them."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    mc = {}
    for name in _meta(bag)["relative_file_paths"]:
        with open(bag / name, "rb") as f:
            r = make_reader(f)
            assert r.get_summary() is not None
            for _s, ch, _m in r.iter_messages():
                mc[ch.topic] = mc.get(ch.topic, 0) + 1
    rb = {}
    with AnyReader([bag]) as ar:
        for c, _t, raw in ar.messages():
            rb[c.topic] = rb.get(c.topic, 0) + 1
            ar.deserialize(raw, c.msgtype)
    return mc, rb


def _record_ends(data: bytes):
    """Offsets where each top-level record of an MCAP file ends, up to DataEnd."""
    pos, out = len(MAGIC), []
    while pos < len(data):
        op, ln = struct.unpack_from("<BQ", data, pos)
        if op == 0x0F:                       # DataEnd: the summary follows
            break
        pos += 9 + ln
        out.append(pos)
    return out


@pytest.mark.ros
@pytest.mark.slow          # a cut at every record of the file, each read by three readers
def test_reindex_a_bag_cut_anywhere(tmp_path):
    """Every cut a crash can leave (at each record boundary, inside a record, between a
    chunk and its message indexes): reindex keeps every message the stream reader reads and
    both third-party readers then open the bag with the true counts."""
    src = tmp_path / "src"
    with BagWriter(src, chunk_size=3000, split_s=None) as w:
        w.add_topic("/csad/qualisys/pose", "geometry_msgs/msg/PoseStamped")
        w.add_topic("/csad/other", "geometry_msgs/msg/PoseStamped")
        for k in range(400):
            w.write("/csad/qualisys/pose", k * 10_000_000, _pose_bytes(k))
            if k % 3 == 0:
                w.write("/csad/other", k * 10_000_000, _pose_bytes(k))
            if k % 37 == 0:
                w.flush()
    data = (src / "src_0.mcap").read_bytes()
    ends = _record_ends(data)
    assert len(ends) > 30
    cuts = sorted(set(ends + [e - 7 for e in ends[1:]] + [e + 5 for e in ends[:-1]]))
    full = [(m.topic, m.t_ns) for m in BagReader(src).messages()]
    for cut in cuts:
        bag = tmp_path / f"c{cut}"
        bag.mkdir()
        shutil.copy(src / "metadata.yaml", bag / "metadata.yaml")   # counts of the whole run
        (bag / "src_0.mcap").write_bytes(data[:cut])
        readable = [(m.topic, m.t_ns) for m in BagReader(bag).messages()]
        assert readable == full[:len(readable)]
        rep = reindex(bag)
        assert rep.messages == len(readable), cut
        meta = _meta(bag)
        want = {}
        for t, _ in readable:
            want[t] = want.get(t, 0) + 1
        assert meta["message_count"] == len(readable)
        assert {t["topic_metadata"]["name"]: t["message_count"]
                for t in meta["topics_with_message_count"] if t["message_count"]} == want
        r = BagReader(bag)
        assert [(m.topic, m.t_ns) for m in r.messages()] == readable and r.error is None
        mc, rb = _third_party_counts(bag)
        assert mc == want and rb == want, cut
        before = (bag / "metadata.yaml").read_bytes(), (bag / "src_0.mcap").read_bytes()
        assert reindex(bag).line().endswith("already complete")
        assert ((bag / "metadata.yaml").read_bytes(), (bag / "src_0.mcap").read_bytes()) == before


@pytest.mark.core
def test_reindex_refuses_what_is_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        reindex(tmp_path / "nope")
    (tmp_path / "e").mkdir()
    with pytest.raises(BagError, match="no readable MCAP file"):
        reindex(tmp_path / "e")
    (tmp_path / "e" / "e_0.mcap").write_bytes(b"garbage")
    with pytest.raises(BagError, match="no readable MCAP file"):
        reindex(tmp_path / "e")


_WRITER = """
import sys, time
from csad_common.bag import BagWriter
from rclpy.serialization import serialize_message
from csad_common.msgs import ns_to_stamp, pose_msg
w = BagWriter(sys.argv[1], split_s=float(sys.argv[2]))
w.add_topic("/p", "geometry_msgs/msg/PoseStamped")
k = 0
t0 = time.monotonic()
while True:
    now = time.monotonic() - t0
    w.write("/p", int(now * 1e9), serialize_message(pose_msg((k, 0.0, 0.0), ns_to_stamp(k))))
    k += 1
    if k % 20 == 0:
        print(k, now, flush=True)
        time.sleep(0.001)
"""


@pytest.mark.system
@pytest.mark.parametrize("split_s", [600.0, 0.7])
def test_sigkill_of_a_writer_under_load_then_reindex(tmp_path, split_s):
    """A writer killed at full speed (some 10 kHz, split files or one): what it reported
    written more than 0.5 s before the kill is in the bag, and both readers open it."""
    bag = tmp_path / "k"
    p = subprocess.Popen([sys.executable, "-c", _WRITER, str(bag), str(split_s)],
                         stdout=subprocess.PIPE, text=True)
    progress = []
    deadline = time.monotonic() + 60
    try:
        for line in p.stdout:
            progress.append(tuple(float(x) for x in line.split()))
            if progress[-1][1] > 2.5 or time.monotonic() > deadline:
                break
    finally:                                # never leave the writer filling the disk
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        p.stdout.close()
    t_kill = progress[-1][1]
    before = BagReader(bag)
    n_before = sum(1 for _ in before.messages())
    rc = subprocess.run(["ros2", "run", "csad_metrics", "reindex", str(bag)],
                        capture_output=True, text=True, timeout=120)
    assert rc.returncode == 0, rc.stderr
    assert rc.stdout.count("\n") == 1 and "reindexed" in rc.stdout
    mc, rb = _third_party_counts(bag)
    n = _meta(bag)["message_count"]
    assert mc == rb == {"/p": n} and n >= n_before
    # everything written up to 0.5 s before the kill is there (the writer flushes every 0.25 s)
    written = max(k for k, t in progress if t <= t_kill - 0.5)
    assert n >= written
    xs = [m.data for m in BagReader(bag).messages()]
    assert len(xs) == n
    assert not list(bag.glob("*.tmp")) and not list(bag.glob(".*.tmp"))
    assert not (bag / ".csad_disk_reserve").exists()


_PUBLISHER = """
import sys, time, rclpy
from geometry_msgs.msg import PoseStamped
from csad_common.qos import DATA
from csad_common.msgs import pose_msg, ns_to_stamp
rclpy.init()
n = rclpy.create_node('pub', namespace='/csad')
p = n.create_publisher(PoseStamped, 'qualisys/pose', DATA)
t_wait = time.monotonic()
while p.get_subscription_count() < 1 and time.monotonic() - t_wait < 30:
    rclpy.spin_once(n, timeout_sec=0.05)
time.sleep(0.3)
hz, seconds = float(sys.argv[1]), float(sys.argv[2])
t0 = time.monotonic(); k = 0
while time.monotonic() - t0 < seconds:
    p.publish(pose_msg((0.0, 0.0, 0.0), ns_to_stamp(k)))
    k += 1
    if k % 10 == 0:
        print(k, time.monotonic(), flush=True)
    time.sleep(max(0.0, t0 + k / hz - time.monotonic()))   # one clock read: never negative
"""


@pytest.mark.system
def test_sigkill_of_the_recorder_under_load_then_reindex(tmp_path):
    """The recorder killed while 1 kHz of poses stream in: at most 0.5 s of them is lost,
    and after ``reindex`` rosbags and mcap's make_reader read the bag, metadata.yaml true."""
    bag = tmp_path / "rec"
    rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(bag)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True)
    pub = subprocess.Popen([sys.executable, "-c", _PUBLISHER, "1000", "8"],
                           stdout=subprocess.PIPE, text=True)
    try:
        progress = []
        for line in pub.stdout:
            progress.append((int(line.split()[0]), float(line.split()[1])))
            if progress[-1][0] >= 3000:           # 3 s of data
                break
        assert progress and progress[-1][0] >= 3000, "publisher did not get going"
        t_kill = time.monotonic()
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        pub.kill()
        pub.communicate(timeout=30)
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait(timeout=10)
    rc = subprocess.run(["ros2", "run", "csad_metrics", "reindex", str(bag)],
                        capture_output=True, text=True, timeout=120)
    assert rc.returncode == 0, rc.stderr
    mc, rb = _third_party_counts(bag)
    meta = _meta(bag)
    n = meta["message_count"]
    assert mc == rb and sum(mc.values()) == n
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    ks = [deserialize_message(m.data, PoseStamped).header.stamp.nanosec
          for m in BagReader(bag).messages(["/csad/qualisys/pose"])]
    assert ks == list(range(len(ks)))            # nothing missing before the cut
    sent_before = max(k for k, t in progress if t <= t_kill - 0.5)
    assert len(ks) >= sent_before, (len(ks), sent_before)


def _run_bag(path, n=3000, every_ms=10):
    """A small run: estimate, truth, target, tau at 100 Hz (what evaluate and plot read)."""
    from rclpy.serialization import serialize_message

    from csad_common.msgs import ns_to_stamp, odom_msg, target_msg, wrench_msg
    with BagWriter(path, chunk_size=8192) as w:
        for topic, ty in [("/csad/state/estimate", "nav_msgs/msg/Odometry"),
                          ("/csad/state/truth", "nav_msgs/msg/Odometry"),
                          ("/csad/guidance/target", "trajectory_msgs/msg/MultiDOFJointTrajectory"),
                          ("/csad/control/tau", "geometry_msgs/msg/WrenchStamped")]:
            w.add_topic(topic, ty)
        for k in range(n):
            ns = k * every_ms * 1_000_000
            st = ns_to_stamp(ns)
            x = 0.001 * k
            w.write("/csad/guidance/target", ns, serialize_message(
                target_msg((1.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), st, label="leg:0")))
            w.write("/csad/state/estimate", ns, serialize_message(
                odom_msg((x, 0.0, 0.0), (0.0, 0.0, 0.0), st)))
            w.write("/csad/state/truth", ns, serialize_message(
                odom_msg((x, 0.0, 0.0), (0.0, 0.0, 0.0), st)))
            w.write("/csad/control/tau", ns, serialize_message(wrench_msg((0.1, 0.0, 0.0), st)))


@pytest.mark.ros
def test_evaluate_and_plot_read_a_crashed_bag_then_reindex(tmp_path, capsys):
    from csad_metrics import evaluate, plot
    bag = tmp_path / "run"
    _run_bag(bag)
    f = bag / "run_0.mcap"
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * 0.6)])
    (bag / "metadata.yaml.tmp").write_text("")         # a writer killed mid-rename (old name)
    dead = dead_pid()
    (bag / f".metadata.yaml.{dead}.tmp").write_text("")       # ... and the present name
    capsys.readouterr()
    assert evaluate.main([str(bag)]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "truncated or corrupt" in err and "reindex" in err
    assert "IAE" in out and "Traceback" not in err
    crashed_line = out.splitlines()[0]
    assert plot.main([str(bag), "-o", str(tmp_path / "plots")]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and "truncated" in err
    assert (tmp_path / "plots" / "metrics.png").is_file()
    reindex(bag)
    assert not (bag / "metadata.yaml.tmp").exists()
    assert not (bag / f".metadata.yaml.{dead}.tmp").exists()
    assert evaluate.main([str(bag)]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.splitlines()[0] == crashed_line
