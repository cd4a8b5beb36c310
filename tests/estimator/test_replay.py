"""Replay of lab-style bags through the estimator core (offline, deterministic).

Kinds per test: the offline core path is ``core`` (it needs no rclpy: a test holds it so);
writing an output bag or a test bag serializes with rclpy (``ros``); the live replay is a
``ros2 run`` process on DDS (``system``)."""
from pathlib import Path

import numpy as np
import pytest

from csad_common.bag import BagError, BagReader, BagWriter
from csad_estimator.config import EstimatorConfig
from csad_estimator.replay import replay_offline

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "mclab_2017-07-26_20-27-13"


@pytest.mark.ros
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


@pytest.mark.core
def test_bag_without_the_pose_topic_is_refused(tmp_path):
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/other", "std_msgs/msg/String")
        w.write("/other", 0, b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00")
    with pytest.raises(BagError, match="no qualisys/pose topic"):
        replay_offline(tmp_path / "b", EstimatorConfig())


@pytest.mark.core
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


@pytest.mark.system
def test_live_replay_publishes_at_the_recorded_pace_times_the_rate():
    import subprocess
    import time

    import rclpy
    from geometry_msgs.msg import PoseStamped

    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    rclpy.init()
    p = None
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
        # 60 s of recorded poses at 10x: paced, so not faster than 6 s. A lower bound only:
        # the replay sleeps until each message is due, so load can only lengthen the run (no
        # upper bound on wall time, no speed claim)
        secs = float(out.split(" in ")[1].split(" s")[0])
        assert secs > 5.5, out
    finally:
        if p is not None and p.poll() is None:
            p.kill()
            p.wait()
        rclpy.try_shutdown()


def _write_stream_bag(path, capture, t_end=30.0, pose_type="geometry_msgs/msg/PoseStamped"):
    """A lab-style bag: the emulated Qualisys at ``capture`` Hz (freezes, jumps) at 100 Hz."""
    from rclpy.serialization import serialize_message

    from csad_common.msgs import pose_msg, s_to_stamp
    from csad_model.config import build
    from csad_model.timebase import s_to_ns
    from csad_plant.config import PlantConfig
    from csad_plant.core import Plant
    p = Plant(build(PlantConfig, {"seed": 2, "mocap": {"capture_rate_hz": capture, "faults": {
        "freeze_rate": 0.1, "freeze_min_s": 0.2, "freeze_max_s": 2.0, "jump_rate": 0.1}}}))
    truth = []
    with BagWriter(path) as w:
        w.add_topic("/csad/qualisys/pose", pose_type)
        for _ in range(int(t_end * 100)):
            m, _ = p.measure()
            if m is not None:
                w.write("/csad/qualisys/pose", s_to_ns(p.t),
                        serialize_message(pose_msg(m.eta_ned, s_to_stamp(p.t))))
            truth.append((p.t, p.nu))
            p.command((2.0, 0.6, 0.3), p.t)
            p.advance()
    return p.mocap.counts


@pytest.mark.ros
@pytest.mark.parametrize("capture", [20.0, 200.0])
def test_replay_with_no_flags_learns_the_rate_and_says_so(tmp_path, capture, capsys):
    """Issue 11: a 20 Hz bag replayed with no flags was taken as 50 Hz (3841 'freezes')."""
    from csad_estimator.replay import main
    counts = _write_stream_bag(tmp_path / "b", capture)
    assert main([str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    shown = min(capture, 100.0)
    assert f"capture rate: {shown:.1f} Hz learned from the stream" in out
    assert "hold lengths in samples at 100 Hz over the whole stream" in out
    freezes = int(out.split("freezes detected: ")[1].split()[0])
    assert freezes <= counts["freeze"] + 1
    # pinned to a wrong rate: the disagreement is printed with both numbers
    assert main([str(tmp_path / "b"), "--capture-rate", "10"]) == 0
    out = capsys.readouterr().out
    assert f"WARNING: configured capture rate 10 Hz disagrees with the stream's {shown:.1f} Hz" \
        in out


@pytest.mark.core
@pytest.mark.parametrize("pose_type", ["nav_msgs/msg/Odometry", "std_msgs/msg/String"])
def test_a_pose_topic_of_the_wrong_type_is_refused_in_one_line(tmp_path, pose_type, capsys):
    from csad_estimator.replay import main
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/csad/qualisys/pose", pose_type)
        w.write("/csad/qualisys/pose", 0, b"\x00\x01\x00\x00" + b"\x00" * 64)
    assert main([str(tmp_path / "b")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"is {pose_type}, expected geometry_msgs/msg/PoseStamped" \
        in err


@pytest.mark.core
def test_replay_derivative_option_is_passed_and_named(capsys):
    from csad_estimator.replay import main
    for d in ("tracking", "smoothing"):
        assert main([str(BAG), "--derivative", d]) == 0
        out = capsys.readouterr().out
        assert out.splitlines()[0] == f"estimator: thesis, derivative {d}"
    assert main([str(BAG), "--derivative", "ewma"]) == 1
    assert "unknown derivative 'ewma'" in capsys.readouterr().err
    # the same bag through the other filter gives other estimates
    est = {d: replay_offline(BAG, EstimatorConfig(derivative=d)).estimates
           for d in ("tracking", "smoothing")}
    assert len(est["tracking"]) == len(est["smoothing"])
    assert est["tracking"] != est["smoothing"]


@pytest.mark.core
def test_the_offline_core_path_imports_no_rclpy():
    """Issue 16: replay's core path (no --out) needs no rclpy (the variances are the core's)."""
    import subprocess
    import sys
    code = ("import sys\n"
            "from csad_estimator.config import EstimatorConfig\n"
            "from csad_estimator.replay import replay_offline\n"
            f"r = replay_offline({str(BAG)!r}, EstimatorConfig(capture_rate_hz=50.0))\n"
            "assert r.samples == 6000, r.samples\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'geometry_msgs', 'nav_msgs', 'diagnostic_msgs')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.core
def test_replay_ignores_the_ros_arguments_of_ros2_run(capsys):
    from csad_estimator.replay import main
    assert main([str(BAG), "--capture-rate", "50", "--ros-args", "-r", "__ns:=/x",
                 "-p", "use_sim_time:=true"]) == 0
    assert "configured 50 Hz" in capsys.readouterr().out
