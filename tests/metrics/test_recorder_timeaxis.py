"""The recorder node's time axis on a bag (issue 15, csad_metrics.logtime; the rule itself:
test_recorder_logtime.py): in lockstep, /clock at 10 Hz and samples at 100 Hz give a 100 Hz axis,
monotone per topic, within [newest /clock, + window]; /recorder/progress is the newest log
time; in real time the receive time (wall clock), as before."""
import time

import pytest

from csad_metrics.logtime import cdr_stamp_ns, stamped_type

pytestmark = pytest.mark.ros

MS = 1_000_000
S = 1_000_000_000
W = 500 * MS


def test_the_stamp_is_read_from_the_cdr_of_any_header_first_type():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from csad_common.msgs import ns_to_stamp
    for cls, first in ((Odometry, True), (DiagnosticArray, True), (Clock, True),
                       (Float64MultiArray, False)):
        assert stamped_type(next(iter(cls.get_fields_and_field_types().values()))) == first
    o = Odometry()
    o.header.stamp = ns_to_stamp(1_234_567_890_123)
    assert cdr_stamp_ns(serialize_message(o)) == 1_234_567_890_123
    c = Clock()
    c.clock = ns_to_stamp(42 * S + 7)
    assert cdr_stamp_ns(serialize_message(c)) == 42 * S + 7
    assert cdr_stamp_ns(b"\x00\x01\x00\x00") is None


# ---------------------------------------------------------------------- the recorder node
def _record(tmp_path, sim, steps=60):
    """An in-process recorder (use_sim_time ``sim``) and a fake plant: /clock every 10th sample
    at 100 Hz, state/truth each sample, an unstamped metrics message, /diagnostics from two
    publishers whose stamps interleave. Returns the bag's (topic, log time, stamp) rows and
    the progress values heard."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray

    from csad_common.bag import BagReader
    from csad_common.msgs import ns_to_stamp, odom_msg, stamp_to_ns
    from csad_common.qos import CLOCK, DATA, DIAG
    from csad_common.spin import make_executor
    from csad_metrics.record import Recorder
    from rosutil import spin_until

    io = rclpy.create_node("fake_plant")
    pubs = {"/clock": io.create_publisher(Clock, "/clock", CLOCK),
            "/csad/state/truth": io.create_publisher(Odometry, "/csad/state/truth", DATA),
            "/csad/metrics": io.create_publisher(Float64MultiArray, "/csad/metrics", DATA),
            "/diagnostics": io.create_publisher(DiagnosticArray, "/diagnostics", DIAG)}
    other = rclpy.create_node("other_diag")
    diag2 = other.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
    progress = []
    io.create_subscription(Clock, "/recorder/progress",
                           lambda m: progress.append(stamp_to_ns(m.clock)), 10)
    bag = tmp_path / "bag"
    rec = Recorder(bag, parameter_overrides=[Parameter("use_sim_time", value=sim)])
    ex = make_executor()
    for n in (io, other, rec):
        ex.add_node(n)
    try:
        # the recorder's own subscriptions (on simulated time rclpy's time source subscribes
        # /clock too: two)
        want = {t: 2 if sim and t == "/clock" else 1 for t in pubs}
        assert spin_until(ex, lambda: set(pubs) <= set(rec.subs) and all(
            p.get_subscription_count() >= want[t] for t, p in pubs.items())
            and diag2.get_subscription_count() >= 1, timeout_s=20.0)
        for k in range(steps):
            t = k * 10 * MS
            st = ns_to_stamp(t)
            if k % 10 == 0:
                c = Clock()
                c.clock = st
                pubs["/clock"].publish(c)
                spin_until(ex, lambda: False, timeout_s=0.01)      # the clock goes first
            pubs["/csad/state/truth"].publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), st))
            pubs["/csad/metrics"].publish(Float64MultiArray(data=[float(k)]))
            if k % 10 == 5:
                d = DiagnosticArray()
                d.header.stamp = st
                pubs["/diagnostics"].publish(d)
                d2 = DiagnosticArray()
                d2.header.stamp = ns_to_stamp(max(t - 20 * MS, 0))      # a slower node
                diag2.publish(d2)
            spin_until(ex, lambda: False, timeout_s=0.005)
        n_want = steps // 10 + 2 * steps + 2 * (steps // 10)
        assert spin_until(ex, lambda: rec.received >= n_want, timeout_s=20.0), rec.received
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        rec._progress()
        spin_until(ex, lambda: False, timeout_s=0.2)
        rec.close()
    finally:
        for n in (rec, io, other):
            ex.remove_node(n)
            n.destroy_node()
    rows = []
    for m in BagReader(bag).messages():
        if m.topic == "/csad/metrics":
            rows.append((m.topic, m.t_ns, None))
        elif m.topic == "/clock":
            rows.append((m.topic, m.t_ns, stamp_to_ns(deserialize_message(m.data, Clock).clock)))
        else:
            cls = Odometry if m.topic == "/csad/state/truth" else DiagnosticArray
            rows.append((m.topic, m.t_ns, stamp_to_ns(deserialize_message(m.data, cls)
                                                      .header.stamp)))
    return rows, progress


def test_in_lockstep_the_bag_keeps_the_samples_time_axis(ros, tmp_path):
    rows, progress = _record(tmp_path, sim=True)
    by = {}
    for topic, t_log, st in rows:
        by.setdefault(topic, []).append((t_log, st))
    assert [t for t, _ in by["/clock"]] == [s for _, s in by["/clock"]] == \
        [k * 100 * MS for k in range(6)]
    # every sample at its stamp: 100 Hz, not the clock's 10 Hz staircase
    assert [t for t, _ in by["/csad/state/truth"]] == [k * 10 * MS for k in range(60)]
    for topic, series in by.items():
        logs = [t for t, _ in series]
        assert logs == sorted(logs), topic                       # monotone per topic
    clocks = []
    for topic, t_log, st in rows:                 # in file (receive) order
        if topic == "/clock":
            clocks.append(st)
        elif clocks:
            # the samples here are stamped at most 90 ms after their /clock: a log time is
            # the stamp or the recorder's clock, within a clock period of the newest recorded
            assert clocks[-1] - 100 * MS <= t_log <= clocks[-1] + 100 * MS, \
                (topic, t_log, clocks[-1])
    # the slower /diagnostics publisher's earlier stamps do not take the topic back
    assert len(by["/diagnostics"]) == 12
    # progress: the newest /clock recorded
    assert progress and progress == sorted(progress) and progress[-1] == 500 * MS


def test_in_real_time_the_bag_logs_the_receive_time_as_before(ros, tmp_path):
    rows, _progress = _record(tmp_path, sim=False, steps=20)
    wall = time.time_ns()
    assert rows and all(abs(t_log - wall) < 600 * S for _, t_log, _ in rows)   # wall clock
