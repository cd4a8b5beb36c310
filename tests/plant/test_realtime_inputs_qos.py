"""Real-time inputs of the controller and the plant accept best-effort publishers (issue 11's
QoS review): a driver or bridge publishing with the sensor-data profile (best effort) cannot
connect to a reliable subscription. In lockstep the subscriptions stay deep and reliable."""
import pytest
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

from csad_common.msgs import ns_to_stamp, odom_msg, target_msg, wrench_msg
from rosutil import spin_until

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)


def _executor(*nodes):
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
    for n in nodes:
        ex.add_node(n)
    return ex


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
