"""The start barrier (csad_common.ready) with real rclpy: a node announces only when what it
needs is connected, and the listener names who is missing."""
import pytest
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor

from csad_common.qos import DATA
from rosutil import spin_until

from csad_common.ready import ReadyAnnouncer, ReadyListener


@pytest.mark.ros
def test_announces_once_its_input_has_a_publisher(ros):
    ex = SingleThreadedExecutor()
    waiter = rclpy.create_node("plantlike", namespace="/t")
    needy = rclpy.create_node("needy", namespace="/t")
    for n in (waiter, needy):
        ex.add_node(n)
    listener = ReadyListener(waiter)
    sub = needy.create_subscription(WrenchStamped, "/t/x", lambda m: None, DATA)
    ann = ReadyAnnouncer(needy, [sub])
    # nobody publishes /t/x: not ready (for as long as we watch), and the listener says who
    # is missing
    assert not spin_until(ex, lambda: ann.ready, 1.5)
    assert listener.missing(["needy"]) == {"needy"}
    assert listener.missing([]) == {"/t/needy"}          # every announcer it sees
    src = rclpy.create_node("source", namespace="/t")
    ex.add_node(src)
    src.create_publisher(WrenchStamped, "/t/x", DATA)
    assert spin_until(ex, lambda: not listener.missing(["needy"]), 5.0)
    assert ann.ready
    assert listener.names == {"/t/needy"}
    assert listener.missing(["needy"]) == set() and listener.missing([]) == set()
    # a listener that comes later still reads the latched announcement
    late = rclpy.create_node("late", namespace="/t")
    ex.add_node(late)
    late_listener = ReadyListener(late)
    assert spin_until(ex, lambda: bool(late_listener.names), 5.0)
    assert late_listener.names == {"/t/needy"}
    for n in (waiter, needy, src, late):
        n.destroy_node()


@pytest.mark.core
def test_recorder_topics_round_trip():
    from csad_common.ready import format_recorder_topics, parse_recorder_topics
    assert format_recorder_topics(None, {}) == "*"
    assert parse_recorder_topics("*") == ("*", set())
    data = format_recorder_topics({"/b", "/a"}, {"/x": "no module named foo"})
    assert data == "/a,/b,!/x"
    assert parse_recorder_topics(data) == ({"/a", "/b"}, {"/x"})
    assert parse_recorder_topics(format_recorder_topics(None, {"/y": "err"})) == ("*", {"/y"})


@pytest.mark.ros
def test_waits_for_the_recorder_to_subscribe_what_it_records(ros):
    """The plant cannot see the link from another node to the recorder: the announcer waits
    until the recorder (when there is one) has subscribed and matched each of its topics."""
    from std_msgs.msg import String
    from csad_common.qos import LATCHED
    from csad_common.ready import RECORDER_TOPICS
    ex = SingleThreadedExecutor()
    needy = rclpy.create_node("needy", namespace="/t")
    rec = rclpy.create_node("recorder")
    src = rclpy.create_node("source", namespace="/t")
    for n in (needy, rec, src):
        ex.add_node(n)
    src.create_publisher(WrenchStamped, "/t/x", DATA)
    sub = needy.create_subscription(WrenchStamped, "/t/x", lambda m: None, DATA)
    needy.create_publisher(WrenchStamped, "/t/out", DATA)
    topics = rec.create_publisher(String, RECORDER_TOPICS, LATCHED)
    topics.publish(String(data="*,!/t/x"))
    ann = ReadyAnnouncer(needy, [sub])
    # the recorder has not subscribed /t/out: not ready for as long as we watch
    assert not spin_until(ex, lambda: ann.ready, 2.0)
    rec.create_subscription(WrenchStamped, "/t/out", lambda m: None, DATA)
    assert spin_until(ex, lambda: ann.ready, 5.0)
    for n in (needy, rec, src):
        n.destroy_node()
