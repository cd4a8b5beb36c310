"""The plant's sample on the wire: the pre-serialized pose and odometries are the messages
msgs.pose_msg / odom_msg make, field for field and bit for bit (so lockstep runs stay
bit-identical; the bytes differ from rclpy's only in padding), and the order of a
sample's messages: real time publishes the pose first (only a thruster status that starts or
ends a failure goes before it), lockstep keeps truth, thrusters, status, faults, pose."""
import math

import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message

from csad_common import fastsub
from csad_common.msgs import ns_to_stamp, odom_msg, pose_msg

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("eta", [(1.25, -3.5, 0.7), (0.0, 0.0, -math.pi + 1e-3),
                                 (-1e3, 2e-9, 3.0)])
def test_pose_and_odometry_bytes_are_rclpys(eta):
    from csad_plant.node import pose_cdr

    def same(ours, msg):
        data = bytes(ours)
        assert len(data) == len(serialize_message(msg))
        back = deserialize_message(data, type(msg))
        assert back == msg
        # bit for bit: the same bytes once both are written by rclpy (padding aside)
        assert serialize_message(back) == serialize_message(msg)

    stamp = ns_to_stamp(12_345_678_901)
    same(pose_cdr(eta, stamp.sec, stamp.nanosec), pose_msg(eta, stamp))
    nu = (0.1, -0.02, 0.003)
    same(fastsub.odom_cdr(eta, nu, stamp.sec, stamp.nanosec), odom_msg(eta, nu, stamp))
    # a quaternion fault: the raw quaternion replaces the yaw's
    q = (0.1, 0.2, 0.3, 0.9)
    m = pose_msg(eta, stamp)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = q
    same(pose_cdr(eta, stamp.sec, stamp.nanosec, q), m)
    # and it reads like the message
    assert pose_cdr(eta, stamp.sec, stamp.nanosec).pose.position.x == eta[0]


def _record(node):
    order = []
    for name in ("pub_pose", "pub_truth", "pub_meas", "pub_thr", "pub_diag"):
        pub = getattr(node, name)

        def publish(msg, name=name):
            if name == "pub_diag":
                order.append(msg.status[0].name)
            else:
                order.append(name[4:])
        pub.publish = publish
    return order


def _sample_with_failure_start(node):
    """Advance until the sample where the scripted failure starts; its messages."""
    from csad_common.msgs import ns_to_stamp
    for k in range(200):
        order = _record(node)
        node._publish_sample(ns_to_stamp(node.plant.k * node.ns))
        out = node.plant.thruster_out
        if out is not None and out.started:
            return order, True
        node.plant.advance()
    return None, False


@pytest.mark.parametrize("lockstep", [True, False])
def test_sample_order(ros, lockstep):
    from csad_plant.node import PlantNode
    node = PlantNode(parameter_overrides=[
        Parameter("node.mode", value="lockstep"),
        Parameter("thrusters.model", value="six"),
        Parameter("mocap.noise_enabled", value=False),
        Parameter("mocap.capture_rate_hz", value=100.0),
        Parameter("azimuths.failures.scripted", value=[1.0, 1.0, 0.3, 0.0, 0.0])])
    try:
        node.lockstep = lockstep          # the order is all this flag changes here
        order = _record(node)
        node._publish_sample(ns_to_stamp(0))          # t = 0: no thruster output yet
        assert order == (["truth", "pose"] if lockstep else ["pose", "truth"])
        node.plant.advance()
        order = _record(node)
        node._publish_sample(ns_to_stamp(node.ns))
        assert order == (["truth", "thr", "pose"] if lockstep else ["pose", "truth", "thr"])
        node.plant.advance()
        order, found = _sample_with_failure_start(node)
        assert found, "the scripted failure never started"
        if lockstep:
            assert order == ["truth", "thr", "csad/thrusters", "pose"]
        else:
            # the status before the pose: the allocator reconfigures before it answers
            assert order == ["csad/thrusters", "pose", "truth", "thr"]
    finally:
        node.destroy_node()
