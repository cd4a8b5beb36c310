"""The controller node decodes the wire once and leaves the policies to the core (issue 16), and
passes the allocator's attained force on (issue 17). Callbacks are called directly with messages
(no transport), so the tests are deterministic."""
import pytest

from csad_common.msgs import LOST_VARIANCE, ns_to_stamp, odom_msg, target_msg, wrench_msg

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)
NS = 1_000_000_000
TICK = 10_000_000


def _node(**params):
    from rclpy.parameter import Parameter
    from csad_control.node import ControllerNode
    ov = [Parameter(k, value=v) for k, v in params.items()]
    return ControllerNode(parameter_overrides=ov)


def _sim_clock(node, ns):
    from rclpy.time import Time
    clock = node.get_clock()
    clock._set_ros_time_is_active(True)
    clock.set_ros_time_override(Time(nanoseconds=ns, clock_type=clock.clock_type))


def _pair(node, ns, eta=(0.1, 0.0, 0.0), variance=0.0):
    stamp = ns_to_stamp(ns)
    node._on_target(target_msg((2.0, 1.0, 0.0), ZERO, ZERO, stamp))
    node._on_estimate(odom_msg(eta, ZERO, stamp, pose_variance=(variance,) * 3))


def test_the_lost_variance_is_decoded_once_into_the_named_state():
    from csad_control.core import EstimateState
    from csad_control.node import estimate_state
    assert estimate_state(LOST_VARIANCE) is EstimateState.LOST
    assert estimate_state(10 * LOST_VARIANCE) is EstimateState.LOST
    assert estimate_state(0.999 * LOST_VARIANCE) is EstimateState.TRACKED
    assert estimate_state(0.0) is EstimateState.TRACKED


def test_a_lost_estimate_is_a_safe_step_reported_at_error(ros):
    node = _node(law="npnv", handling="mrs")
    got = []
    node.pub_diag.publish = got.append
    try:
        now = node.get_clock().now().nanoseconds - NS    # stamps in the past: none refused
        for k in range(50):
            _pair(node, now + k * TICK)
        for k in range(50, 60):
            _pair(node, now + k * TICK, variance=LOST_VARIANCE)
        c = node.counts
        assert (c["answers"], c["lost"], c["safe_steps"], c["law_errors"]) == (60, 10, 10, 0)
        node._diagnostics()
        st = got[-1].status[0]
        assert st.level == b"\x02" and "lost" in st.message, st.message
        _pair(node, now + 60 * TICK)                 # tracked again: the reason is cleared
        assert node.safe_reason == "" and node.counts["safe_steps"] == 10
    finally:
        node.destroy_node()


def test_an_unknown_law_is_refused_by_the_parameter_and_the_running_one_stays(ros):
    from rclpy.parameter import Parameter
    node = _node(law="l1", handling="mrs")
    try:
        res = node.set_parameters([Parameter("law", value="l2")])
        assert not res[0].successful
        assert "unknown law 'l2'; expected one of npnv, nplv, l1, ii" in res[0].reason
        assert node.core.config.law == "l1" and node.params.config.law == "l1"
        res = node.set_parameters([Parameter("attained.source", value="topic")])
        assert res[0].successful and node.core.config.attained.source == "topic"
    finally:
        node.destroy_node()


def test_lockstep_waits_for_the_attained_force_of_the_previous_tick(ros):
    t0 = 100 * NS
    node = _node(law="l1", handling="mrs", use_sim_time=True, **{"attained.source": "topic"})
    taus = []
    node.pub_tau.publish = taus.append
    try:
        _sim_clock(node, t0)
        _pair(node, t0)
        assert node.counts["answers"] == 1            # the first tick has nothing to wait for
        _sim_clock(node, t0 + TICK)
        _pair(node, t0 + TICK)
        assert node.counts["answers"] == 1 and node.held_ns == t0 + TICK
        # an attained force for another stamp does not release it ...
        node._on_attained(wrench_msg((0.1, 0.0, 0.0), ns_to_stamp(t0 - TICK)))
        assert node.counts["answers"] == 1
        # ... the allocator's answer to the first tick does
        node._on_attained(wrench_msg((0.1, 0.0, 0.0), taus[0].header.stamp))
        assert node.counts["answers"] == 2 and node.held_ns is None
        assert node.core.attained_used == 1 and node.core.attained_missing == 0
        # no answer from the allocator: after the wait the applied force is used, counted
        _sim_clock(node, t0 + 2 * TICK)
        _pair(node, t0 + 2 * TICK)
        assert node.held_ns == t0 + 2 * TICK
        node._on_attained_timeout()
        assert node.counts["answers"] == 3 and node.counts["attained_timeouts"] == 1
        assert node.core.attained_missing == 1
    finally:
        node.destroy_node()


def test_real_time_does_not_wait_for_the_attained_force(ros):
    node = _node(law="l1", handling="mrs", **{"attained.source": "topic"})
    try:
        now = node.get_clock().now().nanoseconds - NS
        for k in range(5):
            _pair(node, now + k * TICK)
        assert node.counts["answers"] == 5 and node.held_ns is None
        assert node.core.attained_missing == 4
    finally:
        node.destroy_node()


def test_with_the_attained_force_from_the_topic_it_is_ready_only_once_that_has_a_publisher(ros):
    """``attained.source: topic``: the laws integrate the allocator's answer, so the start
    barrier's announcement waits for control/tau_attained as for the estimate and the target;
    with the applied force it does not."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    from rosutil import spin_until
    topic = _node(law="l1", handling="mrs", **{"attained.source": "topic"})
    applied = _node(law="l1", handling="mrs")
    src = rclpy.create_node("sources")
    ex = make_executor()
    for n in (topic, applied, src):
        ex.add_node(n)
    try:
        src.create_publisher(Odometry, "state/estimate", DATA)
        src.create_publisher(MultiDOFJointTrajectory, "guidance/target", DATA)
        assert spin_until(ex, lambda: applied.ready.ready, 10.0)
        spin_until(ex, lambda: False, 0.5)
        assert not topic.ready.ready
        src.create_publisher(WrenchStamped, "control/tau_attained", DATA)
        assert spin_until(ex, lambda: topic.ready.ready, 10.0)
    finally:
        for n in (topic, applied, src):
            ex.remove_node(n)
            n.destroy_node()
