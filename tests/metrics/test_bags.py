"""Bags: the writer's format (rosbags and the mcap library read it), crash safety of the
recorder under SIGKILL, clean close under SIGINT/SIGTERM, corrupt and truncated bags."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from csad_common.bag import BagError, BagReader, BagWriter, qos_dict


def _pose_bytes(k):
    from rclpy.serialization import serialize_message

    from csad_common.msgs import ns_to_stamp, pose_msg
    return serialize_message(pose_msg((0.01 * k, 0.0, 0.0), ns_to_stamp(k * 10_000_000)))


@pytest.mark.ros
def test_writer_bag_reads_with_rosbags_and_mcap(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    bag = tmp_path / "b"
    with BagWriter(bag) as w:
        w.add_topic("/csad/qualisys/pose", "geometry_msgs/msg/PoseStamped", [qos_dict()])
        for k in range(500):
            w.write("/csad/qualisys/pose", k * 10_000_000, _pose_bytes(k))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == 500
    tm = meta["topics_with_message_count"][0]["topic_metadata"]
    assert tm["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert tm["type_description_hash"].startswith("RIHS01_")
    with open(bag / "b_0.mcap", "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None
        ch = next(iter(summary.channels.values()))
        assert "offered_qos_profiles" in ch.metadata
        sch = next(iter(summary.schemas.values()))
        assert sch.encoding == "ros2msg" and b"MSG: std_msgs/Header" in sch.data
        assert sum(1 for _ in r.iter_messages()) == 500
    with AnyReader([bag]) as ar:
        msgs = [ar.deserialize(raw, c.msgtype) for c, _t, raw in ar.messages()]
    assert len(msgs) == 500 and msgs[-1].pose.position.x == pytest.approx(4.99)


@pytest.mark.ros
def test_bag_split_by_duration_reads_as_one(tmp_path):
    """A new file every split_s of log time (rosbag2's --max-bag-duration): each file a whole
    MCAP file, metadata.yaml lists them, BagReader and rosbags read them as one bag."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    bag = tmp_path / "s"
    with BagWriter(bag, split_s=1.0) as w:
        w.add_topic("/csad/qualisys/pose", "geometry_msgs/msg/PoseStamped", [qos_dict()])
        for k in range(450):                            # 4.5 s at 100 Hz
            if k == 120:                                # a topic that appears in file 1
                w.add_topic("/csad/control/tau", "geometry_msgs/msg/PoseStamped")
            w.write("/csad/qualisys/pose", k * 10_000_000, _pose_bytes(k))
            if k >= 120:
                w.write("/csad/control/tau", k * 10_000_000, _pose_bytes(k))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f"s_{i}.mcap" for i in range(5)]
    assert meta["relative_file_paths"] == names
    assert [f["message_count"] for f in meta["files"]] == [100, 100 + 80, 200, 200, 100]
    assert meta["message_count"] == 450 + 330
    for i, name in enumerate(names):
        with open(bag / name, "rb") as f:
            n = sum(1 for _ in make_reader(f).iter_messages())
        assert n == meta["files"][i]["message_count"]
    r = BagReader(bag)
    got = [(m.topic, m.t_ns) for m in r.messages()]
    assert r.error is None and len(got) == 780
    poses = [t for topic, t in got if topic == "/csad/qualisys/pose"]
    assert poses == [k * 10_000_000 for k in range(450)]
    with AnyReader([bag]) as ar:
        assert sum(1 for _ in ar.messages()) == 780


@pytest.mark.core
def test_split_must_be_positive(tmp_path):
    with pytest.raises(BagError, match="split_s must be positive"):
        BagWriter(tmp_path / "z", split_s=0.0)


@pytest.mark.ros
def test_truncated_bag_is_read_as_far_as_readable(tmp_path):
    bag = tmp_path / "t"
    with BagWriter(bag, chunk_size=4096) as w:
        w.add_topic("/p", "geometry_msgs/msg/PoseStamped")
        for k in range(3000):
            w.write("/p", k * 10_000_000, _pose_bytes(k))
    f = bag / "t_0.mcap"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    r = BagReader(bag)
    n = sum(1 for _ in r.messages())
    assert 500 < n < 3000
    assert r.error and "truncated or corrupt" in r.error


@pytest.mark.core
def test_not_a_bag_is_refused_clearly(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "x_0.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        list(BagReader(tmp_path / "x").messages())
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "nope")


def _publisher_script(n_hz, seconds):
    return f"""
import rclpy, time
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
t0 = time.monotonic(); k = 0
while time.monotonic() - t0 < {seconds}:
    p.publish(pose_msg((0.0, 0.0, 0.0), ns_to_stamp(k)))
    k += 1
    print(k, time.monotonic(), flush=True)
    time.sleep(1.0 / {n_hz})
"""


@pytest.mark.system
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT, signal.SIGTERM])
def test_recorder_crash_safety_and_clean_close(tmp_path, sig):
    from mcap.reader import make_reader
    bag = tmp_path / "rec"
    rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(bag)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           start_new_session=True)
    try:
        pub = subprocess.Popen([sys.executable, "-c", _publisher_script(100, 4.0)],
                               stdout=subprocess.PIPE, text=True)
        lines = pub.communicate(timeout=60)[0].split()
        published = int(lines[-2])
        time.sleep(1.0)
        t0 = time.monotonic()
        os.killpg(rec.pid, sig)
        rec.wait(timeout=10)
    finally:                                # the recorder is in its own session: never leave it
        if rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait()
    closed_in = time.monotonic() - t0
    reader = BagReader(bag)          # the mcap library's stream reader, record by record
    got = sum(1 for m in reader.messages() if m.topic == "/csad/qualisys/pose")
    if sig == signal.SIGKILL:
        # at most 0.5 s of data lost (100 Hz: 50 messages), and what is there reads back
        assert got >= published - 50
    else:
        # closed by itself (rec.wait above has a 10 s deadline); how fast is a benchmark's
        # figure, not a test's (closed_in depends on the machine's load)
        assert rec.returncode == 0, closed_in
        assert got == published
        with open(bag / "rec_0.mcap", "rb") as f:
            assert make_reader(f).get_summary() is not None
        from rosbags.highlevel import AnyReader
        with AnyReader([bag]) as ar:
            assert sum(1 for c, _t, _r in ar.messages()
                       if c.topic == "/csad/qualisys/pose") == published
