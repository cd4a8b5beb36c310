"""``node.per_thruster_topics``: the allocator's six ``thruster/<name>/command`` Wrench topics
(the lab's drivers listen there) are made only when it is on (the default); the pipeline turns
it off wherever the plant is the simulator, which reads ``thrusters/command`` only. Off, the
topics are absent and nothing else changes: the same commands on ``thrusters/command``, the
same attained force, the same run."""
import math
from pathlib import Path

import pytest
from rosutil import spin_until as _spin

pytestmark = pytest.mark.ros

SIX = str(Path(__file__).with_name("lab2_six.yaml"))
KEY = "node.per_thruster_topics"


def _wrench_topics(node):
    return sorted(t for t, _ in node.get_topic_names_and_types() if "/thruster/" in t)


@pytest.mark.core
def test_the_pipeline_turns_them_off_for_every_profile_with_an_allocator():
    from csad_bringup import pipeline as pl
    from csad_bringup.profiles import available
    seen = 0
    for name in [*available(), SIX]:
        p = pl.describe(name)
        if "allocator" in p.names:
            assert dict(p.node("allocator").params)[KEY] is False, name
            seen += 1
    assert seen >= 2                                      # lab2 and the test profile
    # a run that wants them (a bridge to the lab's drivers) says so
    p = pl.describe(SIX, overrides={"allocator": {KEY: True}})
    assert dict(p.node("allocator").params)[KEY] is True
    # the default of the node itself: on (the real CSAD's drivers read them)
    from csad_thrusters.node import AllocatorNodeConfig
    assert AllocatorNodeConfig().per_thruster_topics is True


def test_off_the_wrench_topics_are_absent_and_the_commands_the_same(ros):
    """Two allocators, one with the topics and one without, get the same forces (within and
    beyond reach): both publish the same thrusters/command and control/tau_attained, bit for
    bit; only the first has the six Wrench topics, whose force is effort (cos, sin) position."""
    import rclpy
    from geometry_msgs.msg import Wrench, WrenchStamped
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from csad_common.msgs import ns_to_stamp, stamp_to_ns, wrench_msg, wrench_to_tau
    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    from csad_thrusters.config import NAMES
    from csad_thrusters.node import AllocatorNode

    on = AllocatorNode(namespace="/on")
    off = AllocatorNode(namespace="/off", parameter_overrides=[Parameter(KEY, value=False)])
    io = rclpy.create_node("io_topics")
    got = {"on": ([], []), "off": ([], [])}
    pubs = []
    for ns in ("on", "off"):
        pubs.append(io.create_publisher(WrenchStamped, f"/{ns}/control/tau", DATA))
        io.create_subscription(JointState, f"/{ns}/thrusters/command", got[ns][0].append, DATA)
        io.create_subscription(WrenchStamped, f"/{ns}/control/tau_attained", got[ns][1].append,
                               DATA)
    wrenches = {n: [] for n in NAMES}
    for n in NAMES:
        io.create_subscription(Wrench, f"/on/thruster/{n}/command",
                               lambda m, n=n: wrenches[n].append(m), DATA)
    ex = make_executor()
    for n in (on, off, io):
        ex.add_node(n)
    try:
        assert _spin(ex, lambda: all(p.get_subscription_count() for p in pubs) and all(
            io.count_publishers(f"/on/thruster/{n}/command") for n in NAMES), 10.0)
        assert len(on.pub_cmd) == 6 and off.pub_cmd == []
        assert _wrench_topics(io) == sorted(f"/on/thruster/{n}/command" for n in NAMES)
        assert all(io.count_publishers(f"/off/thruster/{n}/command") == 0 for n in NAMES)
        forces = [(0.6, 0.3, 0.15), (20.0, -3.0, 1.0), (-0.4, 1.9, -0.7), (0.0, 0.0, 0.0)]
        for k, tau in enumerate(forces):
            stamp = ns_to_stamp(on.get_clock().now().nanoseconds - 10**6 * (10 - k))
            for p in pubs:
                p.publish(wrench_msg(tau, stamp))
            assert _spin(ex, lambda: all(len(got[s][0]) == k + 1 and len(got[s][1]) == k + 1
                                         for s in got) and
                         all(len(wrenches[n]) == k + 1 for n in NAMES), 10.0)
            a, b = got["on"][0][-1], got["off"][0][-1]
            assert stamp_to_ns(a.header.stamp) == stamp_to_ns(b.header.stamp)
            assert (list(a.name), list(a.position), list(a.effort)) == \
                (list(b.name), list(b.position), list(b.effort)) and list(a.name) == list(NAMES)
            assert a.header.frame_id == b.header.frame_id == "base_link_frd"
            assert wrench_to_tau(got["on"][1][-1]) == wrench_to_tau(got["off"][1][-1])
            assert got["off"][1][-1].header.frame_id == "base_link_frd"
            assert stamp_to_ns(got["off"][1][-1].header.stamp) == stamp_to_ns(stamp)
            for i, n in enumerate(NAMES):              # the same numbers as the Wrenches
                w = wrenches[n][-1]
                assert w.force.x == a.effort[i] * math.cos(a.position[i])
                assert w.force.y == a.effort[i] * math.sin(a.position[i])
                assert (w.force.z, w.torque.x, w.torque.y, w.torque.z) == (0.0,) * 4
        assert on.counts == off.counts and on.saturated == off.saturated
        assert on.max_residual == off.max_residual > 1.0
        # fixed at start: a change at run time is refused
        res = off.set_parameters([Parameter(KEY, value=True)])
        assert not res[0].successful and off.pub_cmd == []
    finally:
        for n in (on, off, io):
            ex.remove_node(n)
            n.destroy_node()


@pytest.mark.system
def test_the_lockstep_graph_runs_the_same_without_them(ros):
    """The six-thruster lockstep graph as the pipeline makes it (topics off) and with the
    topics on: the same metrics (per-thruster figures included) over 40 s of test, bit for
    bit; the Wrench
    topics are on the graph only in the second."""
    from csad_bringup.graph import build_graph, run_lockstep
    from csad_common.spin import make_executor

    def run(extra):
        ov = {"guidance": {"size_m": 0.5}, "plant": {"seed": 7},
              "metrics": {"max_time_s": 40.0}, **extra}
        nodes = build_graph(SIX, overrides=ov)
        ex = make_executor()
        try:
            assert run_lockstep(nodes, ex, max_wall_s=600)      # the metrics stop at 40 s
            # (the plant and the allocator may be a step further when the loop notices)
            out = {"allocator": dict(nodes["allocator"].counts),
                   "saturated": list(nodes["allocator"].saturated),
                   "summary": nodes["metrics"].summary,
                   "topics": _wrench_topics(nodes["plant"])}
        finally:
            for n in nodes.values():
                ex.remove_node(n)
                n.destroy_node()
        return out

    off = run({})
    on = run({"allocator": {KEY: True}})
    assert off["topics"] == [] and len(on["topics"]) == 6
    assert off["allocator"]["allocations"] > 1000
    assert "thrusters" in off["summary"]["metrics"]     # the per-thruster figures too
    assert off["allocator"]["refused_future"] == off["allocator"]["refused_nonfinite"] == 0
    assert off["summary"] == on["summary"]
