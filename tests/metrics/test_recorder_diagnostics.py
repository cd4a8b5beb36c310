"""The recorder's csad/recorder status on /diagnostics (issues 14, 15): OK on a normal recording
with its values; WARN naming a topic whose type cannot be loaded; ERROR once on a fatal bag
error; its own status not written to its bag (the graph's /diagnostics still are, all)."""
import pytest

pytestmark = pytest.mark.ros


def _run(tmp_path, monkeypatch, unloadable=None, fatal=None):
    """An in-process recorder (real time, status every 0.2 s) and a fake node publishing
    Odometry, a graph /diagnostics message and (``unloadable``) a topic whose type the recorder
    cannot load. Returns (the csad/recorder statuses heard, the recorder, the bag's topics)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter

    from csad_common import diagnostics as dg
    from csad_common.bag import BagReader
    from csad_common.msgs import odom_msg
    from csad_common.qos import DATA, DIAG
    from csad_common.spin import make_executor
    from csad_metrics import record
    from rosutil import spin_until

    if unloadable:
        real = record.message_class

        def message_class(type_name):
            if type_name == "geometry_msgs/msg/Twist":
                raise ImportError(f"no such type here: {type_name}")
            return real(type_name)
        monkeypatch.setattr(record, "message_class", message_class)
    io = rclpy.create_node("fake_diag_source")
    odom = io.create_publisher(Odometry, "/csad/state/truth", DATA)
    diag = io.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
    odd = io.create_publisher(Twist, unloadable, DATA) if unloadable else None
    heard = []
    io.create_subscription(DiagnosticArray, "/diagnostics", lambda m: heard.extend(
        s for s in m.status if s.name == "csad/recorder"), DIAG)
    bag = tmp_path / "bag"
    rec = record.Recorder(bag, diag_period_s=0.2,
                          parameter_overrides=[Parameter("use_sim_time", value=False)])
    ex = make_executor()
    for n in (io, rec):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: {"/csad/state/truth", "/diagnostics"} <= set(rec.subs)
                          and odom.get_subscription_count() >= 1
                          and diag.get_subscription_count() >= 2
                          and (not unloadable or unloadable in rec.failed), timeout_s=20.0)
        for k in range(10):
            odom.publish(odom_msg((0.1 * k, 0.0, 0.0), (0.0, 0.0, 0.0),
                                  io.get_clock().now().to_msg()))
            if odd is not None:
                odd.publish(Twist())
            spin_until(ex, lambda: False, timeout_s=0.01)
        d = DiagnosticArray()
        d.header.stamp = io.get_clock().now().to_msg()
        d.status = [dg.status("csad/other", dg.OK, "fine", {})]
        diag.publish(d)
        assert spin_until(ex, lambda: rec.received >= 11, timeout_s=20.0), rec.received
        n0 = len(heard)
        assert spin_until(ex, lambda: len(heard) >= n0 + 2 and rec.own_skipped >= 2,
                          timeout_s=20.0), (len(heard), rec.own_skipped)
        if fatal:
            rec.fatal = fatal
            n1 = len(heard)
            rec.report()
            rec.report()                      # once only
            assert spin_until(ex, lambda: len(heard) >= n1 + 1, timeout_s=20.0)
            spin_until(ex, lambda: False, timeout_s=0.5)    # a second one would follow it
            assert len(heard) == n1 + 1
        else:
            rec.close()
    finally:
        for n in (rec, io):
            ex.remove_node(n)
            n.destroy_node()
    topics = {}
    if not fatal:
        for m in BagReader(bag).messages():
            topics[m.topic] = topics.get(m.topic, 0) + 1
    return heard, rec, topics


def test_a_normal_recording_reports_ok_with_its_values(ros, tmp_path, monkeypatch):
    from csad_common import diagnostics as dg
    heard, rec, topics = _run(tmp_path, monkeypatch)
    last = heard[-1]
    assert last.level == dg.OK, last.message
    v = dg.values_of(last)
    assert int(v["messages_recorded"]) >= 11
    assert int(v["topics_recorded"]) >= 2 and v["topics_failed"] == "0"
    assert v["failed_topics"] == "[]" and v["bag_file"].endswith(".mcap")
    assert v["bag_files"] == "1" and float(v["drain_ms"]) == 0.0
    assert "live_errors" not in v
    # the bag: the graph's one /diagnostics message, none of the recorder's own statuses
    assert topics["/diagnostics"] == 1 and topics["/csad/state/truth"] == 10
    assert rec.own_skipped >= 2


def test_a_topic_it_cannot_record_is_a_warning_naming_it(ros, tmp_path, monkeypatch):
    from csad_common import diagnostics as dg
    heard, rec, topics = _run(tmp_path, monkeypatch, unloadable="/csad/odd_type")
    last = heard[-1]
    assert last.level == dg.WARN
    assert "/csad/odd_type" in last.message and "no such type here" in last.message
    v = dg.values_of(last)
    assert v["topics_failed"] == "1" and "/csad/odd_type" in v["failed_topics"]
    assert "/csad/odd_type" not in topics and topics["/csad/state/truth"] == 10


def test_a_fatal_bag_error_is_an_error_published_once(ros, tmp_path, monkeypatch):
    from csad_common import diagnostics as dg
    heard, rec, _ = _run(tmp_path, monkeypatch, fatal="no space left on device (test)")
    assert heard[-1].level == dg.ERROR
    assert "no space left on device (test)" in heard[-1].message
    assert all(s.level == dg.OK for s in heard[:-1])


def test_live_and_tap_errors_are_warnings(ros, tmp_path):
    """The status alone (no graph): live-side counts go into the values and the message."""
    from rclpy.parameter import Parameter

    from csad_common import diagnostics as dg
    from csad_metrics import live_core as core
    from csad_metrics.record import Recorder

    rec = Recorder(tmp_path / "bag", tap=core.Tap(core.LiveConfig(send_hz=50.0)),
                   diag_period_s=None, parameter_overrides=[Parameter("use_sim_time",
                                                                      value=False)])
    try:
        level, text, v = rec.status()
        assert level == dg.OK and v["live_errors"] == 0 and v["tap_errors"] == 0

        class Live:
            counts = {"messages": 7, "errors": 2, "internal": 0}
        rec.live = Live()
        rec.tap_errors = 3
        level, text, v = rec.status()
        assert level == dg.WARN and "live view: 2 errors" in text and "live tap: 3" in text
        assert v["live_messages_served"] == 7 and v["tap_errors"] == 3
    finally:
        rec.close()
        rec.destroy_node()


def test_a_live_view_that_cannot_start_is_a_warning(ros, tmp_path):
    """--live asked, the port taken: the recording goes on, and the status says so (it said
    OK before, with no live values at all)."""
    import socket

    from rclpy.parameter import Parameter

    from csad_common import diagnostics as dg
    from csad_metrics import live_core as core
    from csad_metrics.record import Recorder, start_live

    tap = core.Tap(core.LiveConfig(send_hz=50.0))
    rec = Recorder(tmp_path / "bag", tap=tap, diag_period_s=None,
                   parameter_overrides=[Parameter("use_sim_time", value=False)])
    try:
        with socket.socket() as held:
            held.bind(("127.0.0.1", 0))
            held.listen()
            assert start_live(rec, tap, "127.0.0.1", held.getsockname()[1],
                              core.LiveConfig()) is None
        level, text, v = rec.status()
        assert level == dg.WARN and "live view: cannot start" in text, text
        assert v["live_started"] is False and rec.tap is None
    finally:
        rec.close()
        rec.destroy_node()


def test_ros2_run_record_reports_once_a_second_on_simulated_time(ros, tmp_path):
    """`ros2 run csad_metrics record` in lockstep: csad/recorder OK, stamped with the newest
    /clock (simulated time), the wake-up mode in its values; none of it in its bag, while the
    graph's /diagnostics message is."""
    import signal
    import subprocess

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rosgraph_msgs.msg import Clock

    from csad_common import diagnostics as dg
    from csad_common.bag import BagReader
    from csad_common.msgs import ns_to_stamp, stamp_to_ns
    from csad_common.qos import CLOCK, DIAG
    from csad_common.spin import make_executor
    from rosutil import spin_until

    io = rclpy.create_node("fake_plant_diag")
    clock = io.create_publisher(Clock, "/clock", CLOCK)
    diag = io.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
    heard = []
    io.create_subscription(DiagnosticArray, "/diagnostics", lambda m: heard.extend(
        (stamp_to_ns(m.header.stamp), s) for s in m.status if s.name == "csad/recorder"), DIAG)
    ex = make_executor()
    ex.add_node(io)
    bag = tmp_path / "run"
    rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(bag),
                            "--ros-args", "-p", "use_sim_time:=true"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           start_new_session=True)
    t_sim = 7_000_000_000
    try:
        assert spin_until(ex, lambda: clock.get_subscription_count() >= 2
                          and diag.get_subscription_count() >= 2, timeout_s=60.0)
        d = DiagnosticArray()
        d.header.stamp = ns_to_stamp(t_sim)
        d.status = [dg.status("csad/other", dg.OK, "fine", {})]
        diag.publish(d)

        def simulated():
            clock.publish(Clock(clock=ns_to_stamp(t_sim)))     # the plant's clock stands still
            return any(t == t_sim for t, _ in heard)
        assert spin_until(ex, simulated, timeout_s=30.0), [t for t, _ in heard]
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
    t, last = heard[-1]
    assert t == t_sim and last.level == dg.OK, last.message
    v = dg.values_of(last)
    assert float(v["drain_ms"]) == 20.0 and int(v["messages_recorded"]) >= 2
    names = []
    for m in BagReader(bag).messages(["/diagnostics"]):
        from rclpy.serialization import deserialize_message
        names += [s.name for s in deserialize_message(m.data, DiagnosticArray).status]
    assert names == ["csad/other"]


def test_two_identical_statuses_while_the_clock_stands_still_are_both_skipped(ros, tmp_path):
    """Simulated time standing still (before the first sample) and nothing recorded between
    two statuses: the same bytes twice; both come back and neither is written to the bag."""
    from rclpy.parameter import Parameter

    from csad_common.bag import BagReader
    from csad_common.spin import make_executor
    from csad_metrics import record
    from rosutil import spin_until
    bag = tmp_path / "bag"
    rec = record.Recorder(bag, topics=["/diagnostics"],
                          parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = make_executor()
    ex.add_node(rec)
    try:
        assert spin_until(ex, lambda: "/diagnostics" in rec.subs and
                          rec.pub_diag.get_subscription_count() >= 1 and
                          rec.subs["/diagnostics"].get_publisher_count() >= 1, timeout_s=20.0)
        rec.report()
        rec.report()
        assert list(rec.own_status.values()) == [2]        # the same bytes, twice
        assert spin_until(ex, lambda: rec.own_skipped == 2, timeout_s=20.0), rec.own_skipped
        spin_until(ex, lambda: False, timeout_s=0.3)
        assert rec.own_skipped == 2 and rec.received == 0 and not rec.own_status
        rec.close()
    finally:
        ex.remove_node(rec)
        rec.destroy_node()
    assert [m.topic for m in BagReader(bag).messages()] == []


def test_its_own_status_reaches_the_view_it_serves_but_not_its_bag(ros, tmp_path):
    """--live: an app watching /diagnostics sees csad/recorder beside the graph's statuses (its
    health belongs in the diagnostics panel); the bag still holds none of it."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message

    from csad_common.bag import BagReader
    from csad_common.spin import make_executor
    from csad_metrics import live_core as core
    from csad_metrics.record import Recorder
    from rosutil import spin_until
    tap = core.Tap(core.LiveConfig(send_hz=50.0))
    bag = tmp_path / "bag"
    rec = Recorder(bag, topics=["/diagnostics"], tap=tap, diag_period_s=None,
                   parameter_overrides=[Parameter("use_sim_time", value=False)])
    ex = make_executor()
    ex.add_node(rec)
    try:
        assert spin_until(ex, lambda: "/diagnostics" in rec.subs and
                          rec.subs["/diagnostics"].get_publisher_count() >= 1, timeout_s=20.0)
        tap.follow({"/diagnostics"})              # an app subscribed the channel
        rec.report()
        assert spin_until(ex, lambda: rec.own_skipped == 1, timeout_s=20.0)
        sent = [d for t, d in tap.take() if t == "/diagnostics"]
        assert len(sent) == 1
        msg = deserialize_message(sent[0], DiagnosticArray)
        assert [s.name for s in msg.status] == ["csad/recorder"]
        rec.close()
    finally:
        ex.remove_node(rec)
        rec.destroy_node()
    assert [m.topic for m in BagReader(bag).messages()] == []
