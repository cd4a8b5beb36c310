"""Real-time inputs of the controller and the plant accept best-effort publishers (issue 11's
QoS review): a driver or bridge publishing with the sensor-data profile (best effort) cannot
connect to a reliable subscription. In lockstep the subscriptions stay deep and reliable."""
import pytest
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

from csad_common.msgs import ns_to_stamp, odom_msg, target_msg, wrench_msg
from rosutil import executor_of as _executor, spin_until

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)


def test_best_effort_estimates_and_targets_drive_the_realtime_controller(ros):
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from csad_control.node import ControllerNode
    ctl = ControllerNode(parameter_overrides=[Parameter("law", value="npnv"),
                                              Parameter("handling", value="none")])
    drv = rclpy.create_node("be_driver")
    got = []
    drv.create_subscription(WrenchStamped, "control/tau", got.append, 10)
    pub_est = drv.create_publisher(Odometry, "state/estimate", qos_profile_sensor_data)
    pub_tgt = drv.create_publisher(MultiDOFJointTrajectory, "guidance/target",
                                   qos_profile_sensor_data)
    ex = _executor(ctl, drv)
    try:
        assert ctl.sub_est.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert spin_until(ex, lambda: pub_est.get_subscription_count() > 0
                           and pub_tgt.get_subscription_count() > 0)
        for k in range(20):
            stamp = ns_to_stamp(drv.get_clock().now().nanoseconds)
            pub_tgt.publish(target_msg((0.5, 0.0, 0.0), ZERO, ZERO, stamp))
            pub_est.publish(odom_msg(ZERO, ZERO, stamp))
            spin_until(ex, lambda: False, timeout_s=0.01)
        assert spin_until(ex, lambda: ctl.counts["answers"] >= 10)
        assert spin_until(ex, lambda: any(m.wrench.force.x > 0.0 for m in got))
    finally:
        ex.shutdown()
        ctl.destroy_node()
        drv.destroy_node()


def test_lockstep_controller_keeps_reliable_inputs(ros):
    from rclpy.parameter import Parameter
    from csad_control.node import ControllerNode
    ctl = ControllerNode(parameter_overrides=[Parameter("use_sim_time", value=True)])
    try:
        assert ctl.sub_est.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert ctl.sub_est.qos_profile.depth >= 10000
    finally:
        ctl.destroy_node()


def test_a_best_effort_force_reaches_the_realtime_plant(ros):
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.parameter import Parameter

    from csad_plant.node import PlantNode
    plant = PlantNode(parameter_overrides=[Parameter("node.mode", value="realtime")])
    drv = rclpy.create_node("be_force")
    pub = drv.create_publisher(WrenchStamped, "control/tau", qos_profile_sensor_data)
    ex = _executor(plant, drv)
    plant.start_realtime()                    # in process: no run(), no start barrier
    try:
        assert plant.sub_tau.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        for _ in range(10):
            pub.publish(wrench_msg((1.0, 0.0, 0.0), drv.get_clock().now().to_msg()))
            spin_until(ex, lambda: False, timeout_s=0.02)
        assert spin_until(ex, lambda: plant.counts["answers"] >= 5)
    finally:
        ex.shutdown()
        plant.destroy_node()
        drv.destroy_node()


def test_a_force_older_than_max_force_age_is_refused_counted_and_warned(ros):
    """Issue 15: a force that answers a sample older than ``node.max_force_age_s`` (seconds
    old, from a backlog) is never applied: refused, counted (refused_stale) and reported WARN
    on /diagnostics; fresh forces before and after it are applied."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from rclpy.parameter import Parameter

    from csad_common import diagnostics as dg
    from csad_common.qos import DIAG
    from csad_plant.node import PlantNode
    plant = PlantNode(parameter_overrides=[Parameter("node.mode", value="realtime"),
                                           Parameter("node.max_force_age_s", value=0.2),
                                           Parameter("node.realtime_warmup_s", value=0.0),
                                           Parameter("node.diagnostics_period_s", value=0.1),
                                           # no thrust timeout masks the refusal under load
                                           Parameter("thrusters.timeout_s", value=60.0),
                                           Parameter("mocap.noise_enabled", value=False)])
    drv = rclpy.create_node("stale_force")
    pub = drv.create_publisher(WrenchStamped, "control/tau", qos_profile_sensor_data)
    diags = []
    drv.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex = _executor(plant, drv)
    plant.start_realtime()

    def now_ns():
        return drv.get_clock().now().nanoseconds

    def plant_status():
        return [s for a in diags for s in a.status if s.name == "csad/plant"]
    try:
        assert plant.loop is not None and plant.loop.running      # the loop thread
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        pub.publish(wrench_msg((1.0, 0.0, 0.0), ns_to_stamp(now_ns())))
        assert spin_until(ex, lambda: plant.counts["answers"] >= 1)
        assert plant.plant.tau_cmd == (1.0, 0.0, 0.0)
        # 2 s old (a backlog's answer): refused; the fresh force stays applied
        pub.publish(wrench_msg((2.0, 0.0, 0.0), ns_to_stamp(now_ns() - 2_000_000_000)))
        assert spin_until(ex, lambda: plant.counts["refused_stale"] >= 1)
        assert plant.plant.tau_cmd == (1.0, 0.0, 0.0)
        assert plant.counts["answers"] == 1
        assert spin_until(ex, lambda: any(
            s.level == dg.WARN and "max_force_age_s" in s.message
            and dg.values_of(s).get("refused_stale") == "1" for s in plant_status()))
        # 50 ms old: within the limit, applied
        pub.publish(wrench_msg((1.5, 0.0, 0.0), ns_to_stamp(now_ns() - 50_000_000)))
        assert spin_until(ex, lambda: plant.counts["answers"] >= 2)
        assert plant.plant.tau_cmd == (1.5, 0.0, 0.0)
        assert plant.counts["refused_stale"] == 1
        # every sample is accounted for: nobody answered the poses, so they count as lost
        assert spin_until(ex, lambda: int(dg.values_of(plant_status()[-1])["samples_lost"]))
        v = dg.values_of(plant_status()[-1])
        pub_n, ans, lost, pend = (int(v[k]) for k in (
            "samples_published", "samples_answered", "samples_lost", "samples_pending"))
        assert pub_n > 0 and pub_n == ans + lost + pend and lost > 0
        assert float(v["latency_run_max_ms"]) >= 2000.0      # the refused one is in the tail
    finally:
        ex.shutdown()
        plant.destroy_node()
        drv.destroy_node()
    assert not plant.loop.thread.is_alive()                 # destroy_node stopped the loop


def test_the_timer_loop_remains_selectable(ros):
    from rclpy.parameter import Parameter
    from csad_plant.node import PlantNode
    plant = PlantNode(parameter_overrides=[Parameter("node.mode", value="realtime"),
                                           Parameter("node.realtime_loop", value="timer")])
    ex = _executor(plant)
    try:
        assert plant.loop is None and plant.timer is None    # nothing before the start
        plant.start_realtime()
        plant.start_realtime()                                 # twice is once
        assert plant.loop is None and plant.timer is not None
        assert spin_until(ex, lambda: plant.counts["samples"] >= 5)
    finally:
        ex.shutdown()
        plant.destroy_node()
