"""The guidance node in-process: stamps checked against the node's clock, refusals reported."""
import pytest
from rosutil import spin_until

pytestmark = pytest.mark.ros

def test_an_estimate_stamped_in_the_future_is_refused_and_reported(ros):
    """Issue 10 item 4: a pose 10 s in the future was answered; its stamp then stopped
    control for 10 s. Guidance refuses it (counted, /diagnostics) and answers the next one."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from csad_common.msgs import ns_to_stamp, odom_msg, stamp_to_ns
    from csad_common.qos import CLOCK, DATA, DIAG
    from csad_common.spin import make_executor
    from csad_guidance.node import GuidanceNode

    g = GuidanceNode(namespace="/csad", parameter_overrides=[
        Parameter("use_sim_time", value=True)])
    io = rclpy.create_node("io", namespace="/csad")
    clock = io.create_publisher(Clock, "/clock", CLOCK)
    est = io.create_publisher(type(odom_msg((0, 0, 0), (0, 0, 0), ns_to_stamp(0))),
                              "state/estimate", DATA)
    targets, diags = [], []
    io.create_subscription(MultiDOFJointTrajectory, "guidance/target", targets.append, DATA)
    io.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex = make_executor()
    for n in (g, io):
        ex.add_node(n)

    def spin(cond):
        return spin_until(ex, cond, 5.0)

    assert spin(lambda: est.get_subscription_count() > 0 and
                      g.sub.get_publisher_count() > 0 and clock.get_subscription_count() > 0)
    now = 5_000_000_000
    c = Clock()
    c.clock = ns_to_stamp(now)
    clock.publish(c)
    assert spin(lambda: g.get_clock().now().nanoseconds == now)
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now)))
    assert spin(lambda: len(targets) == 1)
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now + 10**10)))
    assert spin(lambda: g.refused_future == 1)
    # within the tolerance (the order of /clock and a pose of one lockstep step): answered
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now + 10_000_000)))
    assert spin(lambda: len(targets) == 2)
    assert [stamp_to_ns(t.header.stamp) for t in targets] == [now, now + 10_000_000]
    g._diagnostics()
    assert spin(lambda: any(s.name == "csad/guidance" and s.level == b"\x01"
                                  for a in diags for s in a.status))
    st = [s for a in diags for s in a.status if s.name == "csad/guidance"][-1]
    assert "ahead of the clock" in st.message
    assert {kv.key: kv.value for kv in st.values}["refused_future"] == "1"
    for n in (g, io):
        n.destroy_node()
