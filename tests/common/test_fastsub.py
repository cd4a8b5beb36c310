"""Raw subscriptions and pre-serialized publications through DDS, and the nodes' refusal of
messages that cannot be decoded (counted on /diagnostics like their other refusals)."""
import math

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from csad_common import diagnostics as dg
from csad_common import fastsub
from csad_common.msgs import ns_to_stamp, odom_msg, pose_msg, target_msg, wrench_msg

pytestmark = pytest.mark.ros

NS = 1_000_000_000
ZERO = (0.0, 0.0, 0.0)
# a message that is not CDR of anything (too short), one in an encapsulation nobody reads
JUNK = [b"\x00\x01\x00", b"\x00\x01\x00\x00" + bytes(5), b"\x00\x07\x00\x00" + bytes(3)]


@pytest.mark.parametrize("eta", [(1.25, -3.5, 0.7), (0.0, 0.0, -math.pi + 1e-3),
                                 (-1e3, 2e-9, 3.0)])
def test_pose_and_odometry_bytes_are_rclpys(eta):
    """The plant's pre-serialized pose and odometry are the messages msgs.pose_msg / odom_msg
    make, field for field and bit for bit (so lockstep runs stay bit-identical; the bytes
    differ from rclpy's only in padding)."""
    def same(ours, msg):
        data = bytes(ours)
        assert len(data) == len(serialize_message(msg))
        back = deserialize_message(data, type(msg))
        assert back == msg
        # bit for bit: the same bytes once both are written by rclpy (padding aside)
        assert serialize_message(back) == serialize_message(msg)

    stamp = ns_to_stamp(12_345_678_901)
    same(fastsub.pose_cdr(eta, stamp.sec, stamp.nanosec), pose_msg(eta, stamp))
    nu = (0.1, -0.02, 0.003)
    same(fastsub.odom_cdr(eta, nu, stamp.sec, stamp.nanosec), odom_msg(eta, nu, stamp))
    # a quaternion fault: the raw quaternion replaces the yaw's
    q = (0.1, 0.2, 0.3, 0.9)
    m = pose_msg(eta, stamp)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = q
    same(fastsub.pose_cdr(eta, stamp.sec, stamp.nanosec, q), m)
    # and it reads like the message
    assert fastsub.pose_cdr(eta, stamp.sec, stamp.nanosec).pose.position.x == eta[0]


def _diag_values(node, method):
    sent = []
    node.pub_diag.publish = sent.append
    getattr(node, method)()
    st = sent[-1].status[0]
    return st, {kv.key: kv.value for kv in st.values}


def test_publish_bytes_reaches_typed_and_raw_subscribers_unchanged(ros):
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from csad_common.qos import DATA
    node = rclpy.create_node("fastsub_test")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    typed, raw = [], []
    pub = node.create_publisher(WrenchStamped, "fastsub_x", DATA)
    node.create_subscription(WrenchStamped, "fastsub_x", typed.append, DATA)
    node.create_subscription(WrenchStamped, "fastsub_x", raw.append, DATA, raw=True)
    import time
    deadline = time.monotonic() + 10
    while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    out = fastsub.wrench_cdr((1.5, -2.0, 0.25), 7, 8)
    pub.publish(out)                                  # Serialized: publish_raw
    pub.publish(wrench_msg((1.5, -2.0, 0.25), ns_to_stamp(7 * NS + 8)))   # the typed way
    deadline = time.monotonic() + 10
    while (len(typed) < 2 or len(raw) < 2) and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    try:
        assert len(typed) == 2 and len(raw) == 2
        assert typed[0] == typed[1] == out.to_msg()
        assert isinstance(raw[0], bytes) and raw[0] == bytes(out)   # the bytes as sent
        assert fastsub.wrench_stamped(raw[1]) == fastsub.wrench_stamped(raw[0])
        assert deserialize_message(raw[1], WrenchStamped) == typed[0]
    finally:
        node.destroy_node()


def _controller(**params):
    from rclpy.parameter import Parameter
    from csad_control.node import ControllerNode
    return ControllerNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


def test_controller_counts_undecodable_inputs_and_answers_raw_ones(ros):
    node = _controller(law="npnv", handling="none")
    taus = []
    node.pub_tau.publish = taus.append
    try:
        for junk in JUNK:
            node._on_estimate(junk)
            node._on_target(junk)
            node._on_attained(junk)
        assert node.counts["refused_undecodable"] == 3 * len(JUNK)
        assert node.counts["answers"] == 0
        now = node.get_clock().now().nanoseconds
        st = ns_to_stamp(now)
        # the CDR bytes (what a raw subscription hands over) answer as the messages did
        node._on_target(serialize_message(target_msg(ZERO, ZERO, ZERO, st)))
        node._on_estimate(serialize_message(odom_msg((0.1, 0.0, 0.0), ZERO, st)))
        assert node.counts["answers"] == 1
        assert taus[0].header.stamp == st and isinstance(taus[0], bytes)
        status, vals = _diag_values(node, "_diagnostics")
        assert vals["refused_undecodable"] == str(3 * len(JUNK))
        assert "undecodable" in status.message and status.level == dg.WARN
    finally:
        node.destroy_node()


def test_controller_same_answer_from_bytes_and_from_messages(ros):
    outs = []
    now = None
    for as_bytes in (False, True):
        node = _controller(law="npnv", handling="none")
        taus = []
        node.pub_tau.publish = taus.append
        try:
            now = now or node.get_clock().now().nanoseconds
            for k in range(5):
                st = ns_to_stamp(now + k * 10_000_000)
                tm = target_msg((1.0, 0.5, 0.2), (0.01, 0.0, 0.0), ZERO, st, "leg:0")
                om = odom_msg((0.1 * k, 0.05, 0.1), (0.01, 0.0, 0.001), st)
                node._on_target(serialize_message(tm) if as_bytes else tm)
                node._on_estimate(serialize_message(om) if as_bytes else om)
            outs.append([(t.header.stamp.sec, t.header.stamp.nanosec, t.wrench.force.x,
                          t.wrench.force.y, t.wrench.torque.z) for t in taus])
        finally:
            node.destroy_node()
    assert len(outs[0]) == 5 and outs[0] == outs[1]


def test_guidance_counts_undecodable_estimates(ros):
    from csad_guidance.node import GuidanceNode
    node = GuidanceNode()
    try:
        for junk in JUNK:
            node._on_estimate(junk)
        status, vals = _diag_values(node, "_diagnostics")
        assert vals["refused_undecodable"] == str(len(JUNK))
        assert status.level == dg.WARN and "undecodable" in status.message
    finally:
        node.destroy_node()


def test_estimator_counts_undecodable_inputs(ros):
    from csad_estimator.node import EstimatorNode
    node = EstimatorNode()
    try:
        for junk in JUNK:
            node._on_pose(junk)
            node._on_tau(junk)
        _status, vals = _diag_values(node, "_publish_diagnostics")
        assert vals["refused_undecodable"] == str(2 * len(JUNK))
        assert node.published == 0
    finally:
        node.destroy_node()


def test_metrics_counts_undecodable_inputs_as_invalid(ros):
    from rclpy.parameter import Parameter
    from csad_metrics.node import MetricsNode
    node = MetricsNode(parameter_overrides=[Parameter("node.thrusters", value=True)])
    try:
        for junk in JUNK:
            for cb in (node._on_est, node._on_tgt, node._on_tau, node._on_thrusters):
                cb(junk)
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        node._on_tgt(serialize_message(MultiDOFJointTrajectory()))       # no point
        assert node.join.refused_invalid_total == 4 * len(JUNK) + 1
        status, vals = _diag_values(node, "_diagnostics")
        assert vals["refused_invalid"] == str(4 * len(JUNK) + 1)
        assert status.level == dg.WARN
    finally:
        node.destroy_node()
