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


@pytest.mark.core
def test_recorder_matched_round_trip_and_a_malformed_entry_counts_as_none():
    from csad_common.ready import format_recorder_matched, parse_recorder_matched
    data = format_recorder_matched({"/b": 2, "/a": 0})
    assert data == "/a=0,/b=2"
    assert parse_recorder_matched(data) == {"/a": 0, "/b": 2}
    assert parse_recorder_matched("") == {}
    assert parse_recorder_matched("/a=x,/b=-1,=3,/c=4") == {"/c": 4}


@pytest.mark.core
def test_qos_compatibility_of_a_writer_with_a_reader():
    from rclpy.qos import DurabilityPolicy as D, QoSProfile, ReliabilityPolicy as R
    from csad_common.ready import qos_compatible

    def q(rel, dur):
        return QoSProfile(depth=1, reliability=rel, durability=dur)
    assert qos_compatible(q(R.RELIABLE, D.VOLATILE), q(R.RELIABLE, D.VOLATILE))
    assert qos_compatible(q(R.RELIABLE, D.TRANSIENT_LOCAL), q(R.BEST_EFFORT, D.VOLATILE))
    assert not qos_compatible(q(R.BEST_EFFORT, D.VOLATILE), q(R.RELIABLE, D.VOLATILE))
    assert not qos_compatible(q(R.RELIABLE, D.VOLATILE), q(R.RELIABLE, D.TRANSIENT_LOCAL))


@pytest.mark.ros
def test_the_plant_waits_for_the_recorders_readers_to_match_not_only_to_exist(ros, tmp_path):
    """A writer can match the recorder's reader before the reader matches the writer (the
    reader drops what comes before): the plant waits until the recorder says, on
    /recorder/matched, that its reader has matched every publisher it can match."""
    from std_msgs.msg import String
    from csad_common.qos import LATCHED
    from csad_common.ready import RECORDER_MATCHED, RECORDER_TOPICS
    from csad_plant.node import PlantNode
    ex = SingleThreadedExecutor()
    plant = PlantNode(namespace="/csad")
    rec = rclpy.create_node("recorder", namespace="/csad")
    src = rclpy.create_node("source", namespace="/csad")
    for n in (plant, rec, src):
        ex.add_node(n)
    src.create_publisher(WrenchStamped, "/csad/x", DATA)
    rec.create_subscription(WrenchStamped, "/csad/x", lambda m: None, DATA)
    rec.create_publisher(String, RECORDER_TOPICS, LATCHED).publish(String(data="/csad/x"))
    # subscribed, so without /recorder/matched the plant cannot tell more: recorded
    assert spin_until(ex, lambda: plant.recorder_topics is not None and
                      not plant._unrecorded(), 5.0)
    matched = rec.create_publisher(String, RECORDER_MATCHED, LATCHED)
    matched.publish(String(data="/csad/x=0"))
    assert spin_until(ex, lambda: plant.recorder_matched == {"/csad/x": 0}, 5.0)
    assert plant._unrecorded() == ["/csad/x"]
    # a second publisher the reader has not matched yet: still waiting at 1 of 2
    src2 = rclpy.create_node("source2", namespace="/csad")
    ex.add_node(src2)
    src2.create_publisher(WrenchStamped, "/csad/x", DATA)
    matched.publish(String(data="/csad/x=1"))
    assert spin_until(ex, lambda: plant.recorder_matched == {"/csad/x": 1} and
                      plant.count_publishers("/csad/x") == 2, 5.0)
    assert plant._unrecorded() == ["/csad/x"]
    matched.publish(String(data="/csad/x=2"))
    assert spin_until(ex, lambda: not plant._unrecorded(), 5.0)
    for n in (plant, rec, src, src2):
        n.destroy_node()


@pytest.mark.ros
def test_the_recorder_says_what_its_readers_matched(ros, tmp_path):
    from std_msgs.msg import String
    from csad_common.qos import LATCHED
    from csad_common.ready import RECORDER_MATCHED, parse_recorder_matched
    from csad_metrics.record import Recorder
    ex = SingleThreadedExecutor()
    rec = Recorder(tmp_path / "bag", topics=["/t/x"], discovery_period_s=0.05)
    src = rclpy.create_node("source", namespace="/t")
    seen = []
    watcher = rclpy.create_node("watcher")
    watcher.create_subscription(String, RECORDER_MATCHED,
                                lambda m: seen.append(parse_recorder_matched(m.data)), LATCHED)
    for n in (rec, src, watcher):
        ex.add_node(n)
    assert spin_until(ex, lambda: seen and seen[-1] == {}, 5.0)     # nothing subscribed yet
    src.create_publisher(WrenchStamped, "/t/x", DATA)
    assert spin_until(ex, lambda: seen and seen[-1] == {"/t/x": 1}, 5.0)
    src2 = rclpy.create_node("source2", namespace="/t")
    ex.add_node(src2)
    src2.create_publisher(WrenchStamped, "/t/x", DATA)
    assert spin_until(ex, lambda: seen[-1] == {"/t/x": 2}, 5.0)
    rec.close()
    for n in (rec, src, src2, watcher):
        n.destroy_node()
