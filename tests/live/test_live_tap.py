"""The live view served from the recorder's process (issue 14, ``record --live``): the tap's
rules (pure), and the recorder with its tap and the bridge on one executor, as ``record --live``
runs them: the bag is the same with and without an app watching, and a tap that raises loses
no message (in-process, real DDS)."""
import threading
import time

import pytest

from csad_metrics import live_core as core

pytestmark = pytest.mark.ros


# ---------------------------------------------------------------------- the tap (pure)
def test_the_tap_keeps_the_newest_of_a_stream_and_every_event_and_nothing_unwatched():
    tap = core.Tap(core.LiveConfig(event_depth=3))
    for t in ("/clock", "/csad/state/estimate", "/diagnostics"):
        tap.add_topic(t, latched=False)
    tap.add_topic("/csad/guidance/path", latched=True)
    assert not tap.serves("/rosout")
    # nobody watches: only the latched topic is taken (it publishes rarely)
    assert set(tap.into) == {"/csad/guidance/path"}
    tap.offer("/csad/guidance/path", b"p1")
    assert tap.follow({"/csad/state/estimate", "/diagnostics", "/clock", "/rosout"}) == \
        {"/csad/state/estimate", "/diagnostics", "/clock"}
    assert set(tap.into) == {"/csad/state/estimate", "/diagnostics", "/clock",
                             "/csad/guidance/path"}
    for k in range(5):
        for t in ("/csad/state/estimate", "/diagnostics", "/clock"):
            tap.offer(t, f"{t}{k}".encode())
    got = list(tap.take())
    # /clock first (the newest time stamps the rest), a stream's newest, an event's last 3
    assert got == [("/clock", b"/clock4"), ("/csad/state/estimate", b"/csad/state/estimate4"),
                   ("/diagnostics", b"/diagnostics2"), ("/diagnostics", b"/diagnostics3"),
                   ("/diagnostics", b"/diagnostics4")]
    assert list(tap.take()) == []
    # a watch of a latched topic starts with its last messages, kept while nobody watched
    tap.offer("/csad/guidance/path", b"p2")
    tap.follow({"/csad/guidance/path"})
    assert list(tap.take()) == [("/csad/guidance/path", b"p1"), ("/csad/guidance/path", b"p2")]
    tap.follow(set())
    assert set(tap.into) == {"/csad/guidance/path"}
    tap.follow({"/csad/guidance/path"})             # watched again: the history again
    assert [d for _t, d in tap.take()] == [b"p1", b"p2"]


# ---------------------------------------------------------------------- the recorder's tap
N = 150          # messages per topic


def _run(tmp_path, name, *, watch: bool, tap_raises: bool = False):
    """A fake graph (a stream, an event topic, a latched topic; N messages each, the same
    bytes every run) recorded by an in-process recorder with its tap and the live view on one
    executor (as ``record --live``), an app watching every channel when ``watch``. Returns
    ({topic: [message bytes]} of the bag, the recorder, the bridge's counts, messages the app
    got)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from csad_common.bag import BagReader
    from csad_common.msgs import ns_to_stamp
    from csad_common.qos import DATA, DIAG, LATCHED
    from csad_common.spin import make_executor
    from csad_metrics.live import LiveBridge
    from csad_metrics.record import Recorder
    from fgclient import FoxgloveClient
    from rosutil import spin_until

    io = rclpy.create_node(f"fake_{name}")
    pubs = {"/csad/state/estimate": io.create_publisher(Odometry, "/csad/state/estimate",
                                                         DATA),
            "/diagnostics": io.create_publisher(DiagnosticArray, "/diagnostics", DIAG),
            "/csad/latched": io.create_publisher(String, "/csad/latched", LATCHED)}
    pubs["/csad/latched"].publish(String(data="first"))
    tap = core.Tap(core.LiveConfig(send_hz=50.0))
    bag = tmp_path / name
    off = [Parameter("use_sim_time", value=False)]
    rec = Recorder(bag, tap=tap, parameter_overrides=off)
    live = LiveBridge(port=0, ns="/csad", config=tap.config, source=tap, contain_errors=True,
                      parameter_overrides=off)
    if tap_raises:
        def broken(topic, data):
            raise RuntimeError("a broken tap")
        tap.offer = broken
    ex = make_executor()
    for n in (io, rec, live):
        ex.add_node(n)
    got = {"n": 0, "topics": set()}
    stop = threading.Event()
    errors = []

    def app():
        try:
            c = FoxgloveClient(live.port)
            subs = {}
            while not stop.is_set():
                for t in list(c.channels):
                    if t not in subs:
                        subs[t] = c.subscribe(t)
                c.pump(0.02)
                for t, sid in subs.items():
                    if c.data.get(sid):
                        got["topics"].add(t)
                        got["n"] += len(c.data[sid])
                        del c.data[sid][:]
            c.close()
        except Exception as exc:  # noqa: BLE001 - reported by the test
            errors.append(exc)
    th = threading.Thread(target=app, daemon=True)
    try:
        # the latched topic's first message too (its publisher keeps only the last one: a
        # message published before the recorder has it would replace it)
        assert spin_until(ex, lambda: set(pubs) <= set(rec.subs) and all(
            p.get_subscription_count() >= 1 for p in pubs.values()) and rec.received >= 1,
            timeout_s=20.0)
        if watch:
            th.start()
            # the app subscribed every recorded topic: the tap takes them
            assert spin_until(ex, lambda: set(pubs) <= set(tap.watched), timeout_s=20.0), \
                (tap.watched, live.channels.keys())
        # nothing but the recorder reads the graph's data (the view adds no reader)
        for t in pubs:
            assert [i.node_name for i in io.get_subscriptions_info_by_topic(t)] == \
                ["recorder"], t
        for k in range(N):
            o = Odometry()
            o.header.stamp = ns_to_stamp(k * 10_000_000)
            o.pose.pose.position.x = 0.01 * k
            pubs["/csad/state/estimate"].publish(o)
            if k % 3 == 0:
                d = DiagnosticArray()
                d.header.stamp = ns_to_stamp(k * 10_000_000)
                d.status = [DiagnosticStatus(name="csad/fake", message=f"step {k}")]
                pubs["/diagnostics"].publish(d)
            if k % 50 == 0:
                pubs["/csad/latched"].publish(String(data=f"latched {k}"))
            spin_until(ex, lambda: False, timeout_s=0.004)
        n_want = N + len(range(0, N, 3)) + 1 + len(range(0, N, 50))
        assert spin_until(ex, lambda: rec.received >= n_want, timeout_s=30.0), rec.received
        if watch and not tap_raises:
            assert spin_until(ex, lambda: got["topics"] >= set(pubs), timeout_s=20.0), got
        spin_until(ex, lambda: False, timeout_s=0.3)
        rec.close()
    finally:
        stop.set()
        if th.is_alive():
            th.join(timeout=10)
        for n in (live, rec, io):
            ex.remove_node(n)
        live.close()
        for n in (live, rec, io):
            n.destroy_node()
    assert not errors, errors
    out = {}
    for m in BagReader(bag).messages():
        out.setdefault(m.topic, []).append(bytes(m.data))
    return out, rec, dict(live.counts), got["n"]


def test_the_bag_is_the_same_with_and_without_an_app_watching(ros, tmp_path):
    alone, rec0, _c0, _ = _run(tmp_path, "alone", watch=False)
    watched, rec1, counts, served = _run(tmp_path, "watched", watch=True)
    assert rec0.tap_errors == rec1.tap_errors == 0 and counts["internal"] == 0
    assert served > 0 and counts["messages"] > 0
    assert sorted(watched) == sorted(alone) == ["/csad/latched", "/csad/state/estimate",
                                                "/diagnostics"]
    for topic in alone:                     # counts and the bytes of every message
        assert len(watched[topic]) == len(alone[topic]), topic
        assert watched[topic] == alone[topic], topic
    assert len(alone["/csad/state/estimate"]) == N


def test_a_tap_that_raises_loses_no_message(ros, tmp_path):
    alone, _rec0, _c0, _ = _run(tmp_path, "alone", watch=False)
    broken, rec, counts, _served = _run(tmp_path, "broken", watch=True, tap_raises=True)
    assert rec.tap_errors > 0, "the broken tap was never called"
    assert broken == alone
    assert rec.fatal is None
