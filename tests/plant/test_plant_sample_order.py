"""The plant's sample on the wire (its pre-serialized pose and odometries, csad_common.fastsub's
pose_cdr / odom_cdr, are tested bit for bit in tests/common/test_fastsub.py): the order of a
sample's messages: real time publishes the pose first (only a thruster status that starts or
ends a failure goes before it), lockstep keeps truth, thrusters, status, faults, pose."""
import pytest
from rclpy.parameter import Parameter

from csad_common.msgs import ns_to_stamp

pytestmark = pytest.mark.ros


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
