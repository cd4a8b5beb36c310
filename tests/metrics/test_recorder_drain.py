"""The recorder in lockstep wakes every --drain-ms (default 20 ms) and takes everything queued
(issue 15: less CPU a step than a wake at every message). What it writes must not change: the
same messages with the same log times as with --drain-ms 0 (at every message), and its progress
still goes out at least every PROGRESS_EVERY_NS of simulated time; in real time --drain-ms is
refused (the log time is the receive time). The recorder is `ros2 run csad_metrics record`, fed
by a fake plant: /clock every 10th sample at 100 Hz, state/truth each sample, an unstamped
metrics message."""
import signal
import subprocess
import time

import pytest

pytestmark = pytest.mark.ros

MS = 1_000_000
STEPS = 300
TOPICS = ("/clock", "/csad/state/truth", "/csad/metrics")


def _record(tmp_path, name, drain_ms):
    import rclpy
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from csad_common.bag import BagReader
    from csad_common.msgs import ns_to_stamp, odom_msg, stamp_to_ns
    from csad_common.qos import CLOCK, DATA
    from csad_common.spin import make_executor
    from csad_metrics.record import PROGRESS_EVERY_NS
    from rosutil import spin_until

    io = rclpy.create_node(f"fake_plant_{name}")
    pubs = {"/clock": io.create_publisher(Clock, "/clock", CLOCK),
            "/csad/state/truth": io.create_publisher(Odometry, "/csad/state/truth", DATA),
            "/csad/metrics": io.create_publisher(Float64MultiArray, "/csad/metrics", DATA)}
    progress = []
    io.create_subscription(Clock, "/recorder/progress",
                           lambda m: progress.append(stamp_to_ns(m.clock)), 10)
    ex = make_executor()
    ex.add_node(io)
    bag = tmp_path / name
    cmd = ["ros2", "run", "csad_metrics", "record", "-o", str(bag)]
    if drain_ms is not None:
        cmd += ["--drain-ms", str(drain_ms)]
    rec = subprocess.Popen(cmd + ["--ros-args", "-p", "use_sim_time:=true"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)
    try:
        # the recorder's subscriptions (on simulated time rclpy's time source has /clock too)
        want = {"/clock": 2, "/csad/state/truth": 1, "/csad/metrics": 1}
        assert spin_until(ex, lambda: all(p.get_subscription_count() >= want[t]
                                          for t, p in pubs.items()), timeout_s=30.0)
        spin_until(ex, lambda: False, timeout_s=0.5)
        for k in range(STEPS):
            t = k * 10 * MS
            st = ns_to_stamp(t)
            if k % 10 == 0:
                c = Clock()
                c.clock = st
                pubs["/clock"].publish(c)
                spin_until(ex, lambda: False, timeout_s=0.01)      # the clock goes first
            pubs["/csad/state/truth"].publish(odom_msg((0.01 * k, 0.0, 0.0),
                                                       (0.0, 0.0, 0.0), st))
            pubs["/csad/metrics"].publish(Float64MultiArray(data=[float(k)]))
            spin_until(ex, lambda: False, timeout_s=0.003)
        last_clock = (STEPS - 1) // 10 * 100 * MS
        spin_until(ex, lambda: progress and progress[-1] == last_clock, timeout_s=10.0)
    finally:
        rec.send_signal(signal.SIGINT)
        try:
            _, err = rec.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            rec.kill()
            _, err = rec.communicate()
        ex.remove_node(io)
        io.destroy_node()
    assert rec.returncode == 0, err[-2000:]
    rows = [(m.topic, m.t_ns, bytes(m.data)) for m in BagReader(bag).messages()
            if m.topic in TOPICS]
    return rows, progress, err, last_clock, PROGRESS_EVERY_NS


def test_waking_every_20_ms_records_what_waking_at_every_message_records(ros, tmp_path):
    once, p_once, err_once, last, every = _record(tmp_path, "once", 0)
    drained, p_drained, err_drained, _, _ = _record(tmp_path, "drained", None)
    assert "at every message" in err_once and "waking every 20 ms" in err_drained
    n = {t: sum(1 for r in drained if r[0] == t) for t in TOPICS}
    assert n == {"/clock": STEPS // 10, "/csad/state/truth": STEPS, "/csad/metrics": STEPS}
    # per topic the same messages with the same log times, bit for bit
    assert {t: [r[1:] for r in drained if r[0] == t] for t in TOPICS} == \
        {t: [r[1:] for r in once if r[0] == t] for t in TOPICS}
    for p in (p_once, p_drained):
        # the progress: every value a recorded /clock, up to the last, never more than
        # PROGRESS_EVERY_NS of simulated time between two
        assert p and p[-1] == last and p == sorted(p)
        values = sorted(set(p))
        assert max(b - a for a, b in zip([0] + values, values)) <= every


def test_drain_ms_is_refused_in_real_time_and_out_of_range(tmp_path):
    r = subprocess.run(["ros2", "run", "csad_metrics", "record", "-o", str(tmp_path / "b"),
                        "--drain-ms", "20"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "refused in real time" in r.stderr
    assert not (tmp_path / "b").exists()                  # nothing recorded
    r = subprocess.run(["ros2", "run", "csad_metrics", "record", "-o", str(tmp_path / "c"),
                        "--drain-ms", "500"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "expected 0..100 ms" in r.stderr
