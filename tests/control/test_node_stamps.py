"""The controller node and stamps from the future (issue 10.4, controller side).

The callbacks are called directly with messages (no transport), so the test is deterministic.
"""
import pytest

from csad_common.msgs import ns_to_stamp, odom_msg, target_msg

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)
NS = 1_000_000_000


def _node(**params):
    from rclpy.parameter import Parameter
    from csad_control.node import ControllerNode
    ov = [Parameter(k, value=v) for k, v in params.items()]
    return ControllerNode(parameter_overrides=ov)


def _pair(node, ns, eta=(0.1, 0.0, 0.0)):
    stamp = ns_to_stamp(ns)
    node._on_target(target_msg(ZERO, ZERO, ZERO, stamp))
    node._on_estimate(odom_msg(eta, ZERO, stamp))


def test_a_stamp_10_s_in_the_future_does_not_stop_control(ros):
    node = _node(law="npnv", handling="none")
    try:
        now = node.get_clock().now().nanoseconds
        _pair(node, now)
        assert node.counts["answers"] == 1
        _pair(node, now + 10 * NS)                      # one pose stamped 10 s ahead
        assert node.counts["answers"] == 1
        assert node.counts["refused_future"] == 2       # the estimate and its target
        assert node.answered_ns == now
        for k in range(1, 6):                           # the true samples that follow
            _pair(node, now + k * 10_000_000)
        assert node.counts["answers"] == 6
        assert node.counts["refused_old"] == 0
        node._on_watchdog()
        assert node.counts["safe_steps"] == 0
    finally:
        node.destroy_node()


def test_a_stamp_ahead_within_the_tolerance_is_answered(ros):
    node = _node(law="npnv", handling="none")
    try:
        now = node.get_clock().now().nanoseconds
        _pair(node, now + NS // 10)                      # 0.1 s ahead: tolerance 0.5 s
        assert node.counts["answers"] == 1
        assert node.counts["refused_future"] == 0
    finally:
        node.destroy_node()


def test_watchdog_treats_a_negative_age_as_stale(ros):
    """The clock goes back (simulated time restarted) behind the last estimate: the old
    watchdog computed a negative age and never went safe."""
    from rclpy.time import Time
    node = _node(law="npnv", handling="none", use_sim_time=True)
    try:
        clock = node.get_clock()
        clock._set_ros_time_is_active(True)
        clock.set_ros_time_override(Time(nanoseconds=100 * NS, clock_type=clock.clock_type))
        _pair(node, 100 * NS)
        assert node.counts["answers"] == 1
        node._on_watchdog()
        assert node.counts["safe_steps"] == 0
        clock.set_ros_time_override(Time(nanoseconds=90 * NS, clock_type=clock.clock_type))
        node._on_watchdog()
        assert node.counts["safe_steps"] == 1
        assert "ahead" in node.safe_reason
    finally:
        node.destroy_node()


def test_demand_above_the_actuator_limit_is_a_warning_with_numbers(ros):
    """Without MRS and a target 1 km away the law asks far more than the thrusters give."""
    from diagnostic_msgs.msg import DiagnosticArray
    node = _node(law="npnv", handling="none", actuator_limit=[3.436, 1.979, 1.728])
    got = []
    node.pub_diag.publish = got.append
    try:
        now = node.get_clock().now().nanoseconds
        for k in range(20):
            stamp = ns_to_stamp(now + k * 10_000_000)
            node._on_target(target_msg((1000.0, 1000.0, 0.0), ZERO, ZERO, stamp))
            node._on_estimate(odom_msg(ZERO, ZERO, stamp))
        node._diagnostics()
        st = got[-1].status[0]
        assert isinstance(got[-1], DiagnosticArray)
        assert st.level == b"\x01", st                   # WARN
        assert "above the actuator limit" in st.message and "3.44" in st.message, st.message
        node._diagnostics()                              # nothing new in the window: OK
        assert got[-1].status[0].level == b"\x00", got[-1].status[0].message
    finally:
        node.destroy_node()
