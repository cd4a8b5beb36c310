"""The start barrier of a lockstep run: every node says when its inputs are connected.

Data topics are volatile: a message published before a subscription has *matched* its publisher
is lost to that subscriber. On one host discovery takes milliseconds; between hosts (or network
namespaces) a participant can stay unseen for one announcement period of Fast DDS (3 s). So
before the first sample the plant waits for the graph:

- each node that must not miss the start (estimator, controller, guidance, metrics) names the
  subscriptions it needs; once each of them has matched at least one publisher, and every
  publisher it has discovered on any of its subscribed topics is matched, and -- when a recorder
  is on the graph -- the recorder has subscribed (and matched) each of its published topics that
  it records, it publishes its fully qualified name once on ``/csad/ready`` (latched, so a plant
  that comes later still reads it). The plant cannot see the links between two other nodes
  (estimator -> recorder): under load a bag lost the first 1.4 s of a run without this;
- the plant waits (``node.wait_ready``: the node names, or every announcer it sees when empty)
  for those announcements, and for its own links to be matched, before it publishes step 0.

Checks run on a steady-clock timer: before step 0 there is no simulated time.
"""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

TOPIC = "/csad/ready"
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Wider QoS for the listener: one latched message per announcer.
LISTEN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def links_matched(node) -> bool:
    """Every publisher the node has discovered on its subscribed topics is matched, and every
    subscriber discovered on its published topics (the discovery cache can run ahead of the
    matching of endpoints)."""
    for sub in node.subscriptions:
        if sub.topic_name == TOPIC:
            continue
        if sub.get_publisher_count() < node.count_publishers(sub.topic_name):
            return False
    for pub in node.publishers:
        if pub.topic_name in (TOPIC, "/rosout", "/parameter_events"):
            continue
        if pub.get_subscription_count() < node.count_subscribers(pub.topic_name):
            return False
    return True


class ReadyAnnouncer:
    """Publishes the node's name on ``/csad/ready`` once ``required`` subscriptions have a
    matched publisher each and all its links are matched (see the module docstring)."""

    def __init__(self, node, required, period_s: float = 0.05):
        from csad_common.qos import LATCHED
        self.node = node
        self.required = list(required)
        self.ready = False
        self.recorder = None                 # (wanted, failed) from /recorder/topics
        self.sub_rec = node.create_subscription(String, RECORDER_TOPICS, self._on_recorder,
                                                LATCHED)
        self.pub = node.create_publisher(String, TOPIC, QOS)
        self.timer = node.create_timer(period_s, self._check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_recorder(self, msg):
        self.recorder = parse_recorder_topics(msg.data)

    def recorder_linked(self) -> bool:
        """No recorder on the graph, or it has subscribed and matched every topic this node
        publishes that it records (what it cannot record it names on /recorder/topics)."""
        node = self.node
        if node.count_publishers(RECORDER_TOPICS) == 0:
            return True
        if self.recorder is None:
            return False
        wanted, failed = self.recorder
        for pub in node.publishers:
            t = pub.topic_name
            if t in RECORDER_SKIP or t in (TOPIC, "/rosout", "/parameter_events") or t in failed:
                continue
            if wanted != "*" and t not in wanted:
                continue
            infos = node.get_subscriptions_info_by_topic(t)
            if not any(i.node_name == "recorder" for i in infos):
                return False
            if pub.get_subscription_count() < len(infos):
                return False
        return True

    def _check(self):
        if self.ready:
            return
        if all(s.get_publisher_count() > 0 for s in self.required) and \
                links_matched(self.node) and self.recorder_linked():
            self.ready = True
            self.pub.publish(String(data=self.node.get_fully_qualified_name()))
            self.timer.cancel()


class ReadyListener:
    """The plant's side: which nodes have announced that their inputs are connected."""

    def __init__(self, node):
        self.node = node
        self.names: set[str] = set()
        self.sub = node.create_subscription(String, TOPIC, self._on_ready, LISTEN_QOS)

    def _on_ready(self, msg):
        self.names.add(msg.data)

    def announcers(self) -> set[str]:
        """Fully qualified names of the nodes that publish on /csad/ready (discovered)."""
        out = set()
        for info in self.node.get_publishers_info_by_topic(TOPIC):
            ns = info.node_namespace.rstrip("/")
            out.add(f"{ns}/{info.node_name}")
        return out

    def missing(self, expected) -> set[str]:
        """Nodes not ready yet: the expected ones (bare or qualified names, matched on the last
        path element when bare), or every discovered announcer when none are expected."""
        if expected:
            have = {n.rsplit("/", 1)[-1] for n in self.names} | self.names
            return {e for e in expected if e not in have}
        return self.announcers() - self.names


# ---------------------------------------------------------------- the recorder's part
#: Latched: what the recorder records, for the plant's start barrier.
RECORDER_TOPICS = "/recorder/topics"
#: Latched: how many publishers each of the recorder's readers has matched (its side of each
#: link: a writer can match the reader seconds before the reader matches the writer, and the
#: reader drops what comes before; under load a bag got the first 7 s of a run's estimates
#: late, from the writer's history, though every writer had matched the recorder).
RECORDER_MATCHED = "/recorder/matched"
#: Topics the recorder never records (the graph's own bookkeeping and its own outputs).
RECORDER_SKIP = ("/parameter_events", "/rosout", "/recorder/progress", RECORDER_TOPICS,
                 RECORDER_MATCHED)


def format_recorder_topics(only, failed) -> str:
    """"*" (every topic) or the topics it records, then "!topic" for each it cannot record."""
    parts = ["*"] if only is None else sorted(only)
    return ",".join(parts + [f"!{t}" for t in sorted(failed)])


def format_recorder_matched(counts) -> str:
    """``topic=n`` for each topic the recorder subscribes: n publishers matched by its reader."""
    return ",".join(f"{t}={int(n)}" for t, n in sorted(counts.items()))


def parse_recorder_matched(data: str) -> dict[str, int]:
    """topic -> publishers matched by the recorder's reader (a malformed entry is skipped: it
    then counts as none matched, the barrier waits)."""
    out = {}
    for part in data.split(","):
        topic, sep, n = part.rpartition("=")
        if sep and topic and n.isdigit():
            out[topic] = int(n)
    return out


def qos_compatible(writer, reader) -> bool:
    """Whether a writer's QoS (rclpy ``QoSProfile``) can match a reader's: a reliable reader
    takes no best-effort writer, a transient-local reader no volatile one."""
    if reader.reliability == ReliabilityPolicy.RELIABLE and \
            writer.reliability == ReliabilityPolicy.BEST_EFFORT:
        return False
    if reader.durability == DurabilityPolicy.TRANSIENT_LOCAL and \
            writer.durability == DurabilityPolicy.VOLATILE:
        return False
    return True


def parse_recorder_topics(data: str):
    """(wanted, failed): wanted is "*" or a set of topics; failed the topics it cannot record."""
    parts = [p for p in data.split(",") if p]
    failed = {p[1:] for p in parts if p.startswith("!")}
    wanted = {p for p in parts if not p.startswith("!")}
    return ("*" if "*" in wanted else wanted), failed
