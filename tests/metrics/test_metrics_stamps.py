"""Issue 10 item 4, metrics side: a message stamped further ahead of the node's clock than
``node.max_future_s`` is refused, counted and reported on /diagnostics; it must not become the
latest stamp (on the old code the true samples after it were ignored as old)."""
import pytest

from csad_metrics.join import MetricsJoin
from rosutil import spin_until

MS = 1_000_000


def _feed(j, ns, now_ns):
    j.add_estimate(ns, (0.01, 0.0, 0.0), (0.0, 0.0, 0.0), now_ns=now_ns)
    j.add_target(ns, (0.0, 0.0, 0.0), 0, False, now_ns=now_ns)
    return j.add_tau(ns, (0.1, 0.0, 0.0), now_ns=now_ns)


@pytest.mark.core
def test_join_refuses_a_future_stamp_and_keeps_the_true_samples():
    ref, j = MetricsJoin(), MetricsJoin()
    t0 = 5_000 * MS
    for k in range(40):
        now = t0 + k * 10 * MS
        _feed(ref, now, now)
        _feed(j, now, now)
        if k == 20:                                  # a sample stamped 10 s ahead
            assert _feed(j, now + 10_000 * MS, now) == []
            _feed(j, now + 400 * MS, now)            # within the 0.5 s tolerance: taken
    assert j.refused_future == {"estimate": 1, "target": 1, "tau": 1}
    assert "10.000 s ahead" in j.last_refusal
    assert j.summary()["refused_future_stamps"] == 3
    # the true samples after it all counted (the one 0.4 s ahead ended the join early there)
    assert j.target.samples == 22 and ref.target.samples == 40


@pytest.mark.core
def test_join_without_a_clock_accepts_every_stamp():
    j = MetricsJoin()
    _feed(j, 10_000 * MS, None)
    _feed(j, 10 * MS, 0)                             # clock unknown (no /clock yet)
    assert j.refused_future_total == 0


@pytest.mark.ros
def test_metrics_node_refuses_a_future_stamp_and_reports_it(ros):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from csad_common import diagnostics as dg
    from csad_common.msgs import ns_to_stamp, odom_msg, target_msg, wrench_msg
    from csad_common.qos import CLOCK, DATA, DIAG
    from csad_common.spin import make_executor
    from csad_metrics.node import MetricsNode

    node = MetricsNode(namespace="/csad", parameter_overrides=[
        Parameter("use_sim_time", value=True)])
    io = rclpy.create_node("io", namespace="/csad")
    clock = io.create_publisher(Clock, "/clock", CLOCK)
    est = io.create_publisher(Odometry, "state/estimate", DATA)
    tgt = io.create_publisher(MultiDOFJointTrajectory, "guidance/target", DATA)
    tau = io.create_publisher(WrenchStamped, "control/tau", DATA)
    diags = []
    io.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex = make_executor()
    for n in (node, io):
        ex.add_node(n)

    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0
                                          for p in (clock, est, tgt, tau)))
        t0 = 5_000 * MS

        def publish(ns):
            st = ns_to_stamp(ns)
            est.publish(odom_msg((0.01, 0.0, 0.0), (0.0, 0.0, 0.0), st))
            tgt.publish(target_msg((0.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), st, label="leg:0"))
            tau.publish(wrench_msg((0.1, 0.0, 0.0), st))

        for k in range(40):
            now = t0 + k * 10 * MS
            c = Clock()
            c.clock = ns_to_stamp(now)
            clock.publish(c)
            assert spin_until(ex, lambda: node.get_clock().now().nanoseconds >= now)
            publish(now)
            if k == 20:
                publish(now + 10_000 * MS)          # one sample stamped 10 s ahead
            assert spin_until(ex, lambda: node.join.target.samples >= k + 1), \
                f"sample {k} not processed (samples {node.join.target.samples})"
        assert node.join.target.samples == 40
        assert node.join.refused_future == {"estimate": 1, "target": 1, "tau": 1}
        diags.clear()
        node._diagnostics()
        assert spin_until(ex, lambda: any(s.name == "csad/metrics" for d in diags
                                          for s in d.status))
        st = [s for d in diags for s in d.status if s.name == "csad/metrics"][-1]
        vals = {kv.key: kv.value for kv in st.values}
        assert st.level == dg.WARN
        assert vals["refused_future"] == "3" and "ahead of the clock" in st.message
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()


@pytest.mark.ros
def test_metrics_node_finishing_while_the_graph_stops_is_no_failure(ros):
    """The launcher stops the graph once summary.json is there: a completion flag published
    after the context's shutdown must not turn a complete run into a node failure."""
    import rclpy

    from csad_metrics.node import MetricsNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = MetricsNode(namespace="/csad", context=ctx)
    try:
        for k in range(5):
            _feed(node.join, 5_000 * MS + k * 10 * MS, None)
        rclpy.shutdown(context=ctx)               # SIGINT from the launcher
        node._finish()                            # raised RCLError before
        assert node.finished and node.summary is not None
        assert node.summary["metrics"]["total"]["iae"] > 0.0
    finally:
        node.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
