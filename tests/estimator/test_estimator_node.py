"""The estimator node in real-time mode, in-process with real rclpy: a best-effort driver
connects, a future stamp is refused, stale poses (a flood) are dropped and reported; on
simulated time (lockstep) the first pose after a long drop-out is estimated."""
import math
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock

from csad_common import diagnostics as dg
from csad_common.diagnostics import values_of
from csad_common.msgs import ns_to_stamp, pose_msg, stamp_to_ns
from csad_common.qos import CLOCK, DATA, DIAG
from csad_common.spin import make_executor
from rosutil import spin_until

pytestmark = pytest.mark.ros
#: the deadline of every wait on a condition (s): generous, the machine may be loaded
WAIT_S = 20.0


def _setup(extra=()):
    from csad_estimator.node import EstimatorNode
    est = EstimatorNode(namespace="/csad", parameter_overrides=[
        Parameter("node.diagnostics_period_s", value=0.2), *extra])
    drv = rclpy.create_node("driver", namespace="/csad")
    got, diags = [], []
    drv.create_subscription(Odometry, "state/estimate", lambda m: got.append(
        stamp_to_ns(m.header.stamp)), DATA)
    drv.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(
        s for s in m.status if s.name == "csad/estimator"), DIAG)
    ex = make_executor()
    ex.add_node(est)
    ex.add_node(drv)
    return est, drv, ex, got, diags


def _stream(ex, drv, pub, n, offset_ns=0, period_s=0.01):
    """n poses of a ship moving north at 0.1 m/s, stamped now + offset_ns, at about 100 Hz."""
    for k in range(n):
        now = drv.get_clock().now().nanoseconds
        pub.publish(pose_msg((0.001 * k, 0.0, 0.2), ns_to_stamp(now + offset_ns)))
        t_end = time.monotonic() + period_s
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.002)


def test_a_best_effort_driver_drives_the_estimator(ros):
    est, drv, ex, got, diags = _setup()
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", qos_profile_sensor_data)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    _stream(ex, drv, pub, 150)
    assert spin_until(ex, lambda: len(got) >= 100, WAIT_S)
    # every sample new: 100 Hz learned; the learning mode was reported at the start
    assert est.core.learner.rate_hz == pytest.approx(100.0)
    assert spin_until(ex, lambda: any(values_of(d)["mode"] == "normal" for d in diags), WAIT_S)


def test_a_future_stamp_is_refused_and_control_goes_on(ros):
    est, drv, ex, got, diags = _setup()
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    _stream(ex, drv, pub, 30)
    now = drv.get_clock().now().nanoseconds
    future = now + 10_000_000_000
    pub.publish(pose_msg((0.03, 0.0, 0.2), ns_to_stamp(future)))
    _stream(ex, drv, pub, 30)
    assert spin_until(ex, lambda: len(got) >= 55, WAIT_S)
    assert future not in got and est.refused_future == 1
    assert max(got) < future - 5_000_000_000          # the later true samples were estimated
    assert spin_until(ex, lambda: any(values_of(d).get("refused_future_stamp") == "1"
                                       for d in diags), WAIT_S)


def test_stale_poses_of_a_flood_are_dropped_and_reported_as_overload(ros):
    est, drv, ex, got, diags = _setup([Parameter("node.max_age_s", value=0.5)])
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    _stream(ex, drv, pub, 20, offset_ns=-2_000_000_000, period_s=0.0)   # 2 s old on arrival
    # a burst into a depth of 10: DDS keeps the newest, the node drops what is stale
    assert spin_until(ex, lambda: est.dropped_old >= 10, WAIT_S)
    spin_until(ex, lambda: False, timeout_s=0.3)
    assert got == [] and est.core.counters.samples == 0
    n = est.dropped_old
    assert spin_until(ex, lambda: any(f"overload: {n} poses older than 0.5 s dropped"
                                       in d.message for d in diags), WAIT_S)
    assert all(d.level >= b"\x01" for d in diags if "overload" in d.message)
    _stream(ex, drv, pub, 20)
    assert spin_until(ex, lambda: len(got) >= 15, WAIT_S)
    assert math.isfinite(est.core.eta_hat_u[0])


def test_learning_and_a_disagreeing_configured_rate_are_reported_on_diagnostics(ros):
    est, drv, ex, got, diags = _setup([Parameter("capture_rate_hz", value=20.0)])
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    _stream(ex, drv, pub, 120)                 # every sample new: 100 Hz, not the 20 configured
    assert spin_until(ex, lambda: any(
        "configured capture rate 20 Hz disagrees with the stream's 100.0 Hz" in d.message
        and d.level == b"\x01" for d in diags), WAIT_S)
    assert est.core.capture_hz == pytest.approx(100.0) and est.core.freeze_run == 3


def test_learning_mode_is_reported_until_the_rate_is_known(ros):
    est, drv, ex, got, diags = _setup()
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    now = drv.get_clock().now().nanoseconds
    pub.publish(pose_msg((0.0, 0.0, 0.2), ns_to_stamp(now)))
    assert spin_until(ex, lambda: any(values_of(d)["mode"] == "learning" and d.level == b"\x01"
                                       and "learning the capture rate" in d.message
                                       for d in diags), WAIT_S)


def test_a_failed_variance_test_is_not_ok(ros):
    """Poses noisier than the filter's variance limit (1 mm here; alternating +-3 mm across the
    track, inside the 1 cm jump threshold): the variance test fails and /diagnostics says so at
    WARN (it said OK while the test was failing)."""
    est, drv, ex, got, diags = _setup([Parameter("variance_limit_m", value=0.001)])
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", qos_profile_sensor_data)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    for k in range(300):
        now = drv.get_clock().now().nanoseconds
        pub.publish(pose_msg((0.001 * k, 0.003 * (-1) ** k, 0.2), ns_to_stamp(now)))
        t_end = time.monotonic() + 0.01
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.002)
    assert est.core.diagnostics()["variance_test_failed"]
    assert spin_until(ex, lambda: any("variance test failed" in d.message and d.level == dg.WARN
                                      for d in diags), WAIT_S)


def test_the_first_pose_after_a_long_drop_out_is_estimated_on_simulated_time(ros):
    """Simulated time, watchdog off (lockstep): the stream stops for 1.5 s, longer than
    max_stamp_jump_s (1 s), while /clock goes on, then resumes. The first pose after the gap is
    estimated and published with its stamp (before: refused as a stamp jump and not answered,
    so the lockstep plant waited its timeout), no sample is counted refused, and /diagnostics
    says the stream resumed (resumed_after_gap 1, one silence)."""
    est, drv, ex, got, diags = _setup([Parameter("use_sim_time", value=True)])
    clock = drv.create_publisher(Clock, "/clock", CLOCK)
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                      and clock.get_subscription_count() > 0, WAIT_S)
    resume = 450

    def sample(k, pose):
        ns = (k + 1) * 10_000_000
        clock.publish(Clock(clock=ns_to_stamp(ns)))
        assert spin_until(ex, lambda: est.get_clock().now().nanoseconds >= ns, WAIT_S)
        if pose:
            pub.publish(pose_msg((0.001 * k, 0.0, 0.2), ns_to_stamp(ns)))
            assert spin_until(ex, lambda: ns in got, WAIT_S), f"pose {k} not answered"
    for k in range(300):                       # 3 s of poses, each answered (lockstep)
        sample(k, True)
    for k in range(300, resume):               # 1.5 s drop-out: /clock only
        sample(k, False)
    for k in range(resume, resume + 20):
        sample(k, True)
    c = est.core.counters
    assert c.refused() == 0 and c.refused_stamp_jump == 0
    assert c.resumed_after_gap == 1 and c.silences == 1
    assert est.watchdog is None and est.published == 320
    assert spin_until(ex, lambda: any(values_of(d).get("resumed_after_gap") == "1"
                                       and "0 samples refused" in d.message
                                       for d in diags), WAIT_S)


def _lockstep_run(future_at=None, ahead_ns=5_000_000_000, n=120, observer=False):
    """Simulated time, node.max_future_s 30 s: n poses at 100 Hz, each answered before the next;
    with ``future_at`` one more pose, stamped ``ahead_ns`` ahead, after that sample. The
    estimates (stamp, x, y, u, v, r) of the true samples and the node. ``observer``: kind
    observer, whose next pose waits for the force answering the last estimate (lockstep); a
    force answers every true estimate, none the far-ahead one (the controller refuses it)."""
    from geometry_msgs.msg import WrenchStamped

    from csad_common.msgs import wrench_msg
    extra = [Parameter("kind", value="observer")] if observer else []
    est, drv, ex, got, diags = _setup([Parameter("use_sim_time", value=True),
                                       Parameter("node.max_future_s", value=30.0), *extra])
    tau = drv.create_publisher(WrenchStamped, "control/tau", DATA)
    out = {}
    drv.create_subscription(Odometry, "state/estimate", lambda m: out.setdefault(
        stamp_to_ns(m.header.stamp), (m.pose.pose.position.x, m.pose.pose.position.y,
                                      m.twist.twist.linear.x, m.twist.twist.linear.y,
                                      m.twist.twist.angular.z)), DATA)
    clock = drv.create_publisher(Clock, "/clock", CLOCK)
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0
                      and clock.get_subscription_count() > 0, WAIT_S)
    for k in range(n):
        ns = (k + 1) * 10_000_000
        clock.publish(Clock(clock=ns_to_stamp(ns)))
        assert spin_until(ex, lambda: est.get_clock().now().nanoseconds >= ns, WAIT_S)
        pub.publish(pose_msg((0.001 * k, 0.0, 0.2), ns_to_stamp(ns)))
        assert spin_until(ex, lambda: ns in got, WAIT_S), f"pose {k} not answered"
        if observer:
            tau.publish(wrench_msg((0.1 + 0.001 * k, 0.0, 0.0), ns_to_stamp(ns)))
        if k == future_at:
            pub.publish(pose_msg((0.001 * k, 0.0, 0.2), ns_to_stamp(ns + ahead_ns)))
            assert spin_until(ex, lambda: ns + ahead_ns in got, WAIT_S)
    true = {k: v for k, v in out.items() if k <= n * 10_000_000}
    return true, est, diags, ex


def test_a_single_future_stamp_taken_provisionally_does_not_reset_the_estimator(ros):
    """Issue 15 review: node.max_future_s raised to 30 s, one pose 5 s ahead reaches the core,
    which takes it provisionally and publishes it. The next true pose is not a clock jump back
    for the node (before: its check against the provisional stamp fired first and reset the
    estimator): no reset, the core undoes the future stamp (refused_stamp_jump 1), and the
    estimates of the true poses equal a run without it. The counters never went down."""
    ref, ref_est, _, ref_ex = _lockstep_run()
    ref_counts = ref_est.core.counters.as_dict()
    ref_ex.shutdown()
    ref_est.destroy_node()
    got, est, diags, ex = _lockstep_run(future_at=60)
    c = est.core.counters
    assert est.clock_jumps == 0 and c.resets == 0 and c.clock_jumps_back == 0
    assert c.refused_stamp_jump == 1 and c.refused() == 1
    assert c.resumed_after_gap == 0 and c.samples == ref_counts["samples"]
    both = got.keys() & ref.keys()            # a best-effort sample lost by DDS is not compared
    assert len(both) >= 110 and {k: got[k] for k in both} == {k: ref[k] for k in both}
    assert spin_until(ex, lambda: any(values_of(d).get("refused_stamp_jump") == "1"
                                       and values_of(d).get("clock_jumps") == "0"
                                       for d in diags), WAIT_S)


def test_an_observer_in_lockstep_does_not_wait_for_a_force_of_a_provisional_estimate(ros):
    """Review: kind observer on simulated time gates each pose on the force answering the last
    estimate; after a far-ahead pose taken provisionally it waited for a force of that estimate,
    which never comes (in lockstep: a plant timeout, then a fallback force). It gates on the last
    settled estimate: every true pose answered at once, the estimates those of a run without
    the future pose."""
    ref, ref_est, _, ref_ex = _lockstep_run(observer=True)
    ref_ex.shutdown()
    ref_est.destroy_node()
    got, est, _diags, ex = _lockstep_run(future_at=60, observer=True)
    c = est.core.counters
    assert est.clock_jumps == 0 and c.resets == 0 and c.refused_stamp_jump == 1
    both = got.keys() & ref.keys()
    assert len(both) >= 110 and {k: got[k] for k in both} == {k: ref[k] for k in both}


def test_a_single_future_stamp_in_real_time_does_not_reset_the_estimator(ros):
    """The reviewer's case in real time: node.max_future_s 30 s, node.max_age_s 3600 s, one pose
    5 s ahead between true ones: no clock jump, no reset, refused_stamp_jump 1, and the true
    poses after it are estimated."""
    est, drv, ex, got, diags = _setup([Parameter("node.max_future_s", value=30.0),
                                       Parameter("node.max_age_s", value=3600.0)])
    pub = drv.create_publisher(PoseStamped, "qualisys/pose", DATA)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, WAIT_S)
    _stream(ex, drv, pub, 50)
    assert spin_until(ex, lambda: len(got) >= 40, WAIT_S)
    future = drv.get_clock().now().nanoseconds + 5_000_000_000
    pub.publish(pose_msg((0.05, 0.0, 0.2), ns_to_stamp(future)))
    assert spin_until(ex, lambda: future in got, WAIT_S)
    n = len(got)
    _stream(ex, drv, pub, 50)
    assert spin_until(ex, lambda: len(got) >= n + 40, WAIT_S)
    c = est.core.counters
    assert est.clock_jumps == 0 and c.resets == 0
    assert c.refused_stamp_jump == 1 and c.resumed_after_gap == 0
    assert max(got) == future and sorted(got[n:])[-1] < future - 4_000_000_000
