"""Guidance: the 4-corner sequence of Section 2.4, switching tolerance, hold, reference model."""
import math

import pytest

from csad_guidance.core import Guidance, GuidanceConfig
from csad_model.config import ConfigError, build


def test_four_corner_sequence_and_tolerance():
    g = Guidance(GuidanceConfig())
    expected = [(2, 0, 0), (2, 2, 0), (2, 2, 45), (0, 2, 45), (0, 0, 0)]
    legs = []
    t = 0.0
    for k, (x, y, d) in enumerate(expected):
        out = g.step(t, (0.0, 0.0, 0.0) if k == 0 else prev)
        assert out.eta == pytest.approx((x, y, math.radians(d)))
        # just outside the tolerance: no switch
        out = g.step(t + 1, (x + 0.0031, y, math.radians(d)))
        assert out.leg == k and not out.switched
        out = g.step(t + 2, (x + 0.0029, y - 0.0029, math.radians(d + 0.19)))
        legs.append(out.leg)
        prev = (x, y, math.radians(d))
        t += 3
    assert g.done and legs[-1] == 4


def test_hold_time_at_a_corner():
    g = Guidance(GuidanceConfig(hold_s=5.0))
    g.step(0.0, (2.0, 0.0, 0.0))
    assert g.step(4.0, (2.0, 0.0, 0.0)).leg == 0
    assert g.step(5.0, (2.0, 0.0, 0.0)).switched


def test_shifted_origin_and_size():
    g = Guidance(build(GuidanceConfig, {"size_m": 1.0, "origin": (3.0, 0.5, 10.0)}))
    assert g.points[1] == pytest.approx((4.0, 0.5, math.radians(10)))
    assert g.points[3] == pytest.approx((4.0, 1.5, math.radians(55)))


def test_waypoints_from_configuration():
    g = Guidance(build(GuidanceConfig, {"pattern": "waypoints",
                                        "waypoints": (0, 0, 0, 1, 1, 90, 0, 0, 0)}))
    assert g.n_legs == 2
    with pytest.raises(ConfigError, match="waypoints"):
        build(GuidanceConfig, {"pattern": "waypoints", "waypoints": (0, 0)})


def test_reference_model_is_smooth_and_reaches_the_corner():
    g = Guidance(GuidanceConfig(reference="model"))
    prev = None
    for k in range(20000):
        out = g.step(k * 0.01, (0.0, 0.0, 0.0))
        if prev is not None:
            assert abs(out.eta[0] - prev.eta[0]) < 0.01 * 0.5
        prev = out
    assert out.eta[0] == pytest.approx(2.0, abs=1e-3)
    assert abs(out.deta[0]) < 1e-3


@pytest.mark.ros
def test_an_estimate_stamped_in_the_future_is_refused_and_reported(ros):
    """Issue 10 item 4: a pose 10 s in the future was answered; its stamp then stopped
    control for 10 s. Guidance refuses it (counted, /diagnostics) and answers the next one."""
    import time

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

    def spin_until(cond, timeout=5.0):
        t_end = time.monotonic() + timeout
        while not cond() and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
        return cond()

    assert spin_until(lambda: est.get_subscription_count() > 0 and
                      g.sub.get_publisher_count() > 0 and clock.get_subscription_count() > 0)
    now = 5_000_000_000
    c = Clock()
    c.clock = ns_to_stamp(now)
    clock.publish(c)
    assert spin_until(lambda: g.get_clock().now().nanoseconds == now)
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now)))
    assert spin_until(lambda: len(targets) == 1)
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now + 10**10)))
    assert spin_until(lambda: g.refused_future == 1)
    # within the tolerance (the order of /clock and a pose of one lockstep step): answered
    est.publish(odom_msg((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ns_to_stamp(now + 10_000_000)))
    assert spin_until(lambda: len(targets) == 2)
    assert [stamp_to_ns(t.header.stamp) for t in targets] == [now, now + 10_000_000]
    g._diagnostics()
    assert spin_until(lambda: any(s.name == "csad/guidance" and s.level == b"\x01"
                                  for a in diags for s in a.status))
    st = [s for a in diags for s in a.status if s.name == "csad/guidance"][-1]
    assert "ahead of the clock" in st.message
    assert {kv.key: kv.value for kv in st.values}["refused_future"] == "1"
    for n in (g, io):
        n.destroy_node()
