"""Real time, the rest of the chain (issue 15's tail): guidance's estimate input and the
allocator's force input are shallow best-effort queues as the estimator's and controller's are
(a slow node gets the newest input, not a backlog of old ones), so a best-effort publisher
drives them; in lockstep both stay deep and reliable."""
import pytest
from rclpy.qos import ReliabilityPolicy, qos_profile_sensor_data

from csad_common.msgs import ns_to_stamp, odom_msg, wrench_msg
from rosutil import executor_of as _executor, spin_until

pytestmark = pytest.mark.ros

ZERO = (0.0, 0.0, 0.0)


def _drive(node, topic, msg_type, make, answered, reply_type, reply_topic):
    import rclpy
    drv = rclpy.create_node("be_driver")
    got = []
    drv.create_subscription(reply_type, reply_topic, got.append, 10)
    pub = drv.create_publisher(msg_type, topic, qos_profile_sensor_data)
    ex = _executor(node, drv)
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        for _ in range(20):
            pub.publish(make(ns_to_stamp(drv.get_clock().now().nanoseconds)))
            spin_until(ex, lambda: False, timeout_s=0.01)
        assert spin_until(ex, lambda: answered() >= 5 and len(got) >= 5)
    finally:
        ex.shutdown()
        drv.destroy_node()


def test_best_effort_estimates_drive_realtime_guidance(ros):
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from csad_guidance.node import GuidanceNode
    node = GuidanceNode()
    try:
        assert node.sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        assert node.sub.qos_profile.depth <= 10
        _drive(node, "state/estimate", Odometry, lambda st: odom_msg(ZERO, ZERO, st),
               lambda: 5, MultiDOFJointTrajectory, "guidance/target")
    finally:
        node.destroy_node()


def test_best_effort_forces_drive_the_realtime_allocator(ros):
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from csad_thrusters.node import AllocatorNode
    node = AllocatorNode()
    try:
        assert node.sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        _drive(node, "control/tau", WrenchStamped, lambda st: wrench_msg((0.5, 0.0, 0.0), st),
               lambda: node.counts["allocations"], JointState, "thrusters/command")
    finally:
        node.destroy_node()


def test_lockstep_guidance_and_allocator_keep_reliable_inputs(ros):
    from rclpy.parameter import Parameter
    from csad_guidance.node import GuidanceNode
    from csad_thrusters.node import AllocatorNode
    for cls in (GuidanceNode, AllocatorNode):
        node = cls(parameter_overrides=[Parameter("use_sim_time", value=True)])
        try:
            assert node.sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            assert node.sub.qos_profile.depth >= 10000
        finally:
            node.destroy_node()
