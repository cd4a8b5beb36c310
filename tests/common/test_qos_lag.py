"""The graph's stream QoS keeps every message for a reader that stalls (csad_common.qos): the
recorder and the metrics may stop taking for seconds while the publishers go on, and must then
get every sample, in order. A reader of the same topic with a shallow history (KEEP_LAST 100)
loses them in the same stall: the depth, not luck, is what keeps them (what any change of
qos.DATA for speed must keep; issue 15)."""
import time

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rosutil import executor_of, spin_until

pytestmark = pytest.mark.ros

N = 3000        # more than the shallow depth, far less than DATA's


def _stalled_delivery(reader_qos, topic):
    """A writer in another context (its own DDS participant) publishes N stamped messages
    with qos.DATA while the reader is not spun; then the reader is spun. The stamps it got."""
    import rclpy
    from rclpy.context import Context
    from nav_msgs.msg import Odometry
    from csad_common.qos import DATA

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        writer_node = rclpy.create_node("qos_lag_writer", context=ctx)
        reader_node = rclpy.create_node("qos_lag_reader")
        got = []
        reader_node.create_subscription(Odometry, topic,
                                        lambda m: got.append(m.header.stamp.sec), reader_qos)
        pub = writer_node.create_publisher(Odometry, topic, DATA)
        t_end = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
            time.sleep(0.05)
        assert pub.get_subscription_count() == 1, "the reader never matched"
        ex = executor_of(reader_node)
        spin_until(ex, lambda: False, 0.5)        # the reader's match settles; nothing sent yet
        msg = Odometry()
        for k in range(N):
            msg.header.stamp.sec = k
            pub.publish(msg)
        time.sleep(1.0)                           # the stall: nothing taken for a second
        # spin until nothing more arrives for 1 s (or every message is there)
        last, quiet_since = -1, time.monotonic()
        deadline = time.monotonic() + 30.0
        while len(got) < N and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            if len(got) != last:
                last, quiet_since = len(got), time.monotonic()
            elif time.monotonic() - quiet_since > 1.0:
                break
        reader_node.destroy_node()
        writer_node.destroy_node()
        return got
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_stalled_reader_of_the_data_qos_gets_every_message_in_order(ros):
    from csad_common.qos import DATA
    got = _stalled_delivery(DATA, "qos_lag_data")
    assert got == list(range(N))


def test_a_shallow_reader_loses_messages_in_the_same_stall(ros):
    shallow = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    got = _stalled_delivery(shallow, "qos_lag_shallow")
    assert 0 < len(got) < N               # the newest ones only
    assert got == sorted(got) and got[-1] == N - 1
