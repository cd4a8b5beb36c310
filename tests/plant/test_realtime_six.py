"""Issue 17: the REAL-TIME plant (``node.mode: realtime``) with CSAD's six thrusters
(``thrusters.model: six``), in-process with real rclpy: the allocator's per-thruster commands
drive it, it publishes ``state/thrusters``, and a thruster failure is announced on /diagnostics
(and the allocator takes the thruster out) in real time as in lockstep."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from csad_common import diagnostics as dg
from csad_common.msgs import wrench_msg
from csad_common.qos import DATA, DIAG
from rosutil import spin_until

pytestmark = pytest.mark.ros

#: Thruster 1 (bow_center) lost for good at 1 s of the plant's time (csad_thrusters failure
#: code 1; duration 0 = for good).
FAIL_AT_S = 1.0
FAILURE = [1.0, 1.0, FAIL_AT_S, 0.0, 0.0]


def test_allocator_commands_drive_the_realtime_six_thruster_plant_and_a_failure_is_announced(
        ros):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from csad_plant.node import PlantNode
    from csad_thrusters.config import NAMES
    from csad_thrusters.node import AllocatorNode

    plant = PlantNode(parameter_overrides=[
        Parameter("node.mode", value="realtime"),
        Parameter("thrusters.model", value="six"),
        Parameter("mocap.noise_enabled", value=False),
        Parameter("azimuths.failures.scripted", value=FAILURE)])
    alloc = AllocatorNode()
    ctl = rclpy.create_node("fake_controller")
    pub_tau = ctl.create_publisher(WrenchStamped, "control/tau", DATA)
    states, diags = [], []
    ctl.create_subscription(JointState, "state/thrusters", states.append, DATA)
    ctl.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    # the controller's answer: 1 N ahead, stamped with the wall clock, at 50 Hz
    ctl.create_timer(0.02, lambda: pub_tau.publish(
        wrench_msg((1.0, 0.0, 0.0), ctl.get_clock().now().to_msg())))
    ex = SingleThreadedExecutor()
    for n in (plant, alloc, ctl):
        ex.add_node(n)
    plant.start_realtime()                    # in process: no run(), no start barrier

    def thruster_status():
        return [s for a in diags for s in a.status if s.name == "csad/thrusters"]

    def lost_announced():
        return any(s.level == dg.WARN and "thruster 1 lost" in s.message
                   for s in thruster_status())

    try:
        assert plant.six and plant.cmd_topic == "thrusters/command"
        assert plant.pub_clock is None                       # real time: no /clock
        # the allocator's commands reach the plant and move the thrusters
        assert spin_until(ex, lambda: plant.counts["answers"] >= 20, timeout_s=30.0)
        assert spin_until(ex, lambda: any(m.effort[3] > 0.0 for m in states), timeout_s=30.0)
        m = states[-1]
        assert list(m.name) == list(NAMES)
        assert len(m.position) == len(m.velocity) == len(m.effort) == 6
        # before the failure the allocator uses thruster 1 too (reverse thrust: it points aft)
        assert any(m.effort[0] != 0.0 for m in states)
        # the failure is announced on /diagnostics, with thruster 1 as failed ...
        assert spin_until(ex, lost_announced, timeout_s=30.0)
        warn = next(s for s in thruster_status() if "thruster 1 lost" in s.message)
        assert "1" in dg.values_of(warn)["failed"]
        assert plant.plant.t >= FAIL_AT_S - 1e-9
        # ... the allocator takes it out, and from then on it gives nothing
        assert spin_until(ex, lambda: alloc.reported_failed == (1,), timeout_s=30.0)
        n_before = len(states)
        assert spin_until(ex, lambda: len(states) > n_before + 10, timeout_s=30.0)
        assert all(m.effort[0] == 0.0 for m in states[n_before:])
        assert any(m.effort[3] > 0.0 for m in states[n_before:])
        assert plant.plant.nu[0] > 0.0                       # the ship moves ahead
        # the plant's health in real time: no lockstep timeouts, nothing refused
        assert plant.counts["timeouts"] == 0 and plant.counts["refused_nonfinite"] == 0
    finally:
        ex.shutdown()
        for n in (plant, alloc, ctl):
            n.destroy_node()
