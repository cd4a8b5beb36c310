"""The allocator node in-process with real rclpy: per-thruster Wrench commands on the lab's
topic names, tau_attained, parameters at run time, failures from a parameter and from the
plant's /diagnostics, the stamp policy, /diagnostics."""
import math

import numpy as np
import pytest
from rosutil import spin_until as _spin

RUNG = np.random.default_rng(5)


@pytest.mark.ros
def test_allocator_node_end_to_end(ros):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Wrench, WrenchStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from csad_common import diagnostics as dg
    from csad_common.msgs import ns_to_stamp, stamp_to_ns, wrench_msg, wrench_to_tau
    from csad_common.qos import DATA, DIAG
    from csad_common.spin import make_executor
    from csad_thrusters.allocation import b_matrix
    from csad_thrusters.config import LX_M, LY_M, NAMES, ThrusterSetConfig
    from csad_thrusters.msgs import command_from_msg
    from csad_thrusters.node import AllocatorNode

    node = AllocatorNode(namespace="/csad")
    io = rclpy.create_node("io", namespace="/csad")
    pub_tau = io.create_publisher(WrenchStamped, "control/tau", DATA)
    pub_diag = io.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
    cmds = {n: [] for n in NAMES}
    for n in NAMES:
        io.create_subscription(Wrench, f"/csad/thruster/{n}/command",
                               lambda m, n=n: cmds[n].append(m), DATA)
    attained, diags, joint = [], [], []
    io.create_subscription(WrenchStamped, "control/tau_attained", attained.append, DATA)
    io.create_subscription(JointState, "thrusters/command", joint.append, DATA)
    io.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex = make_executor()
    for n in (node, io):
        ex.add_node(n)

    def spin_until(cond, timeout=10.0):
        return _spin(ex, cond, timeout)

    assert spin_until(lambda: pub_tau.get_subscription_count() > 0 and
                      all(len(io.get_publishers_info_by_topic(f"/csad/thruster/{n}/command"))
                          for n in NAMES) and node.pub_att.get_subscription_count() > 0)
    th = ThrusterSetConfig()
    k = th.loss.forward_factor
    delta = th.geometry.delta_rad

    def send(tau, ns=None):
        ns = node.get_clock().now().nanoseconds if ns is None else ns
        pub_tau.publish(wrench_msg(tau, ns_to_stamp(ns)))
        return ns

    def effective(i):
        w = cmds[NAMES[i]][-1]
        f = w.force.x * math.cos(delta[i]) + w.force.y * math.sin(delta[i])
        # the vector lies along the fixed azimuth
        assert -w.force.x * math.sin(delta[i]) + w.force.y * math.cos(delta[i]) == \
            pytest.approx(0.0, abs=1e-12)
        return f * k                                    # loss factors equal: forward = reverse

    # 1. a reachable force: reproduced, and the attained force is B(delta) f_eff
    tau = (0.6, 0.3, 0.15)
    ns = send(tau)
    assert spin_until(lambda: len(attained) == 1 and all(len(cmds[n]) == 1 for n in NAMES))
    assert stamp_to_ns(attained[0].header.stamp) == ns
    f = np.array([effective(i) for i in range(6)])
    B = b_matrix(LX_M, LY_M, delta)
    assert B @ f == pytest.approx(tau, abs=1e-9)
    assert wrench_to_tau(attained[0]) == pytest.approx(tau, abs=1e-9)
    # the stamped all-six message carries the same commands
    assert spin_until(lambda: len(joint) == 1)
    assert stamp_to_ns(joint[0].header.stamp) == ns
    thrust, alpha = command_from_msg(joint[0])
    assert alpha == pytest.approx(list(delta))
    assert np.array(thrust) * k == pytest.approx(f, abs=1e-12)

    # 2. thruster 1 failed by parameter: zero command, the others still give the force
    # a double array (an empty list has no type in ROS 2: declared DOUBLE_ARRAY)
    res = node.set_parameters([Parameter("failed", value=[1.0])])
    assert res[0].successful
    send(tau)
    assert spin_until(lambda: len(attained) == 2 and len(cmds["bow_center"]) == 2)
    assert spin_until(lambda: all(len(cmds[n]) == 2 for n in NAMES))
    w = cmds["bow_center"][-1]
    assert w.force.x == 0.0 and w.force.y == 0.0
    assert wrench_to_tau(attained[-1]) == pytest.approx(tau, abs=1e-9)

    # 3. a bad method is refused with the reason; the running one stays
    res = node.set_parameters([Parameter("method", value="lp")])
    assert not res[0].successful and "unknown method 'lp'" in res[0].reason
    assert node.core.config.method == "pinv"
    res = node.set_parameters([Parameter("method", value="qp")])
    assert res[0].successful and node.core.config.method == "qp"

    # 4. the plant reports thruster 4 failed on /diagnostics: taken out, then put back
    pub_diag.publish(dg.array(io.get_clock().now().to_msg(), dg.status(
        "csad/thrusters", dg.WARN, "thruster 4 lost", {"failed": [4]})))
    assert spin_until(lambda: node.core.config.failed == (1, 4))
    send(tau)
    assert spin_until(lambda: len(attained) == 3 and all(len(cmds[n]) == 3 for n in NAMES))
    assert cmds["stern_center"][-1].force.x == 0.0 and cmds["bow_center"][-1].force.x == 0.0
    pub_diag.publish(dg.array(io.get_clock().now().to_msg(), dg.status(
        "csad/thrusters", dg.OK, "all thrusters well", {"failed": []})))
    assert spin_until(lambda: node.core.config.failed == (1,))

    # 5. beyond the limits: the attained force is reported, never beyond the thrusters
    send((20.0, 0.0, 0.0))
    assert spin_until(lambda: len(attained) == 4 and all(len(cmds[n]) == 4 for n in NAMES))
    att = wrench_to_tau(attained[-1])
    assert 0.0 < att[0] < 20.0
    for n in NAMES:
        m = cmds[n][-1]
        assert math.hypot(m.force.x, m.force.y) <= 1.5 + 1e-9

    # 6. the stamp policy and non-finite forces: refused and counted
    send(tau, node.get_clock().now().nanoseconds + 10**10)
    pub_tau.publish(wrench_msg((math.nan, 0.0, 0.0), node.get_clock().now().to_msg()))
    assert spin_until(lambda: node.counts["refused_future"] == 1 and
                      node.counts["refused_nonfinite"] == 1)
    assert len(attained) == 4

    # 7. /diagnostics: failed list, saturation shares, residual, refusals
    node._diagnostics()
    assert spin_until(lambda: any(s.name == "csad/allocator" for a in diags for s in a.status))
    st = [s for a in diags for s in a.status if s.name == "csad/allocator"][-1]
    v = dg.values_of(st)
    assert v["failed"] == "[1]" and v["refused_future"] == "1"
    assert float(v["residual_max"]) > 1.0
    assert float(v["saturated_share.4.stern_center"]) > 0.0
    assert st.level == dg.WARN
    for n in (node, io):
        n.destroy_node()


@pytest.mark.core
def test_parse_failed_lists():
    from csad_thrusters.node import parse_failed
    assert parse_failed("[2, 5]") == (2, 5)
    assert parse_failed("5,2,2") == (2, 5)
    assert parse_failed("") == ()
    assert parse_failed("[0, 7, 3]") == (3,)


@pytest.mark.ros
def test_thruster_command_message_round_trip_and_refusals():
    from csad_common.msgs import s_to_stamp
    from csad_thrusters.msgs import command_from_msg, command_msg, state_msg
    m = command_msg([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [1.0, -0.5, 0.0, 0.2, 0.3, 1.5],
                    s_to_stamp(2.5))
    # the order of joints in a message is its own: shuffled, read back by name
    order = [3, 0, 5, 1, 4, 2]
    m.name = [m.name[i] for i in order]
    m.position = [m.position[i] for i in order]
    m.effort = [m.effort[i] for i in order]
    thrust, alpha = command_from_msg(m)
    assert alpha == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert thrust == pytest.approx([1.0, -0.5, 0.0, 0.2, 0.3, 1.5])
    m.name = m.name[:5]
    with pytest.raises(ValueError, match="missing bow_port"):
        command_from_msg(m)
    m = command_msg([0.0] * 6, [math.nan] + [0.0] * 5, s_to_stamp(0.0))
    with pytest.raises(ValueError, match="non-finite"):
        command_from_msg(m)
    s = state_msg([0.0] * 6, [10.0] * 6, [0.5] * 6, s_to_stamp(1.0))
    assert s.velocity == pytest.approx([2 * math.pi * 10.0] * 6)
