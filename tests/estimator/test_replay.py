"""Replay of lab-style bags through the estimator core (offline, deterministic)."""
from pathlib import Path

import numpy as np
import pytest

from csad_common.bag import BagError, BagReader, BagWriter
from csad_estimator.config import EstimatorConfig
from csad_estimator.replay import replay_offline

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "mclab_2017-07-26_20-27-13"


def test_replay_the_stored_lab_bag_and_write_the_output(tmp_path):
    cfg = EstimatorConfig(capture_rate_hz=50.0)
    a = replay_offline(BAG, cfg, tmp_path / "out")
    b = replay_offline(BAG, cfg)
    assert a.samples == 6000 and a.error is None
    assert a.estimates == b.estimates                  # deterministic
    assert a.diagnostics["freezes"] > 0
    assert np.all(np.array(a.diagnostics["max_dnu_per_sample"]) <= np.array(cfg.accel_limit)
                  + 1e-12)
    topics = {}
    for m in BagReader(tmp_path / "out").messages():
        topics[m.topic] = topics.get(m.topic, 0) + 1
    assert topics["/csad/state/estimate"] == len(a.estimates)
    assert topics["/csad/qualisys/pose"] == 6000 and topics["/diagnostics"] >= 59
    assert "freezes detected" in a.summary()


def test_bag_without_the_pose_topic_is_refused(tmp_path):
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/other", "std_msgs/msg/String")
        w.write("/other", 0, b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00")
    with pytest.raises(BagError, match="no qualisys/pose topic"):
        replay_offline(tmp_path / "b", EstimatorConfig())


def test_truncated_bag_replays_as_far_as_readable(tmp_path):
    import shutil
    dst = tmp_path / "cut"
    shutil.copytree(BAG, dst)
    f = next(dst.glob("*.mcap"))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    r = replay_offline(dst, EstimatorConfig(capture_rate_hz=50.0))
    assert 1000 < r.samples < 6000
    assert r.error and "truncated" in r.error


@pytest.mark.ros
def test_live_replay_publishes_at_the_recorded_pace_times_the_rate():
    import subprocess
    import time

    import rclpy
    from geometry_msgs.msg import PoseStamped

    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    rclpy.init()
    try:
        n = rclpy.create_node("counter")
        ex = make_executor()
        ex.add_node(n)
        got = []
        n.create_subscription(PoseStamped, "/csad/qualisys/pose", lambda m: got.append(
            time.monotonic()), DATA)
        p = subprocess.Popen(["ros2", "run", "csad_estimator", "replay", str(BAG), "--live",
                              "--rate", "10"], stdout=subprocess.PIPE, text=True)
        t_end = time.monotonic() + 60
        while p.poll() is None and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        t_end = time.monotonic() + 20
        while len(got) < 6000 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        out = p.stdout.read()
        assert p.returncode == 0, out
        assert len(got) == 6000
        # 60 s of recorded poses at 10x: published in about 6 s
        secs = float(out.split(" in ")[1].split(" s")[0])
        assert 5.5 < secs < 9.0, out
    finally:
        rclpy.try_shutdown()
