"""The plant node's lockstep handshake, in-process with real rclpy: a late answer, a slow
subscriber, refused commands."""
import math
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from csad_common.msgs import stamp_to_ns, stamp_to_s, wrench_msg
from csad_common.qos import DATA
from csad_common.spin import make_executor
from rosutil import spin_until

pytestmark = pytest.mark.ros


def test_handshake_survives_a_late_answer_and_a_slow_subscriber(ros):
    from csad_plant.node import PlantNode
    plant = PlantNode(namespace="/csad", parameter_overrides=[
        Parameter("node.lockstep_timeout_s", value=0.3),
        Parameter("mocap.capture_rate_hz", value=100.0)])
    ctl = rclpy.create_node("fake_controller", namespace="/csad")
    pub = ctl.create_publisher(WrenchStamped, "control/tau", DATA)
    held = {}
    seen = []

    def answer(msg):
        ns = stamp_to_ns(msg.header.stamp)
        seen.append(ns)
        if len(seen) == 20:              # sample 19: no answer in time ...
            held["late"] = msg.header.stamp
            return
        if "late" in held and len(seen) == 21:
            pub.publish(wrench_msg((9.0, 0.0, 0.0), held.pop("late")))   # ... it comes late
        pub.publish(wrench_msg((float("nan"), 0.0, 0.0), msg.header.stamp)) \
            if len(seen) == 30 else None
        pub.publish(wrench_msg((1.0, 0.0, 0.0), msg.header.stamp))
    ctl.create_subscription(PoseStamped, "qualisys/pose", answer, DATA)
    slow = rclpy.create_node("slow_subscriber", namespace="/csad")
    slow.create_subscription(Odometry, "state/truth", lambda m: time.sleep(0.005), DATA)
    ex = make_executor()
    for n in (plant, ctl, slow):
        ex.add_node(n)
    plant.wait_for_graph(ex)
    c = plant.counts
    for _ in range(19):
        plant.lockstep_step(ex)
    before = dict(c)
    plant.lockstep_step(ex)              # sample 19: its answer comes only after sample 20
    assert c["timeouts"] == before["timeouts"] + 1
    for _ in range(40):
        plant.lockstep_step(ex)
    assert c["samples"] == 60
    # under load another answer may miss the 0.3 s too: every sample is either answered in
    # time or timed out, never both, and the graph recovers after the missing answer
    assert c["timeouts"] >= 1 and c["answers"] + c["timeouts"] == 60
    assert c["answers"] - before["answers"] >= 1        # answered again after the timeout
    assert c["late_answers"] >= 1 and c["refused_nonfinite"] == 1
    assert seen == [k * 10_000_000 for k in range(60)]     # every sample, in order, none skipped
    assert plant.plant.tau_cmd == (1.0, 0.0, 0.0)          # the late 9 N was not applied later
    for n in (plant, ctl, slow):
        n.destroy_node()


def _graph(plant_params, answer_stamp=None):
    """A plant and a fake controller that answers every pose (with ``answer_stamp(ns)`` as the
    stamp when given); returns plant, nodes, executor, the poses seen, the publisher."""
    from csad_plant.node import PlantNode
    from csad_common.msgs import ns_to_stamp
    plant = PlantNode(namespace="/csad", parameter_overrides=[
        Parameter("mocap.capture_rate_hz", value=100.0), *plant_params])
    ctl = rclpy.create_node("fake_controller", namespace="/csad")
    pub = ctl.create_publisher(WrenchStamped, "control/tau", DATA)
    seen = []

    def answer(msg):
        seen.append(msg)
        pub.publish(wrench_msg((1.0, 0.0, 0.0), msg.header.stamp))
    ctl.create_subscription(PoseStamped, "qualisys/pose", answer, DATA)
    ex = make_executor()
    for n in (plant, ctl):
        ex.add_node(n)
    plant.wait_for_graph(ex)
    return plant, (plant, ctl), ex, seen, pub


def test_a_command_stamped_in_the_future_is_refused(ros):
    """Issue 10 item 4: a 10 s future stamp must not become 'the newest command'."""
    from csad_common.msgs import ns_to_stamp
    # a generous timeout: no answer is missed even under load (none is withheld here)
    plant, nodes, ex, seen, pub = _graph([Parameter("node.lockstep_timeout_s", value=5.0)])
    for _ in range(5):
        plant.lockstep_step(ex)
    pub.publish(wrench_msg((9.0, 9.0, 9.0), ns_to_stamp(plant.plant.k * plant.ns + 10**10)))
    for _ in range(20):
        plant.lockstep_step(ex)
    c = plant.counts
    assert c["refused_future"] == 1
    assert c["answers"] == 25 and c["timeouts"] == 0
    assert plant.plant.tau_cmd == (1.0, 0.0, 0.0)          # the future 9 N never applied
    # a late answer (older sample) is still taken when it is the newest command
    pub.publish(wrench_msg((2.0, 0.0, 0.0), ns_to_stamp(plant.plant.k * plant.ns)))
    assert spin_until(ex, lambda: plant.plant.tau_cmd == (2.0, 0.0, 0.0), timeout_s=5.0)
    for n in nodes:
        n.destroy_node()


def test_a_diverged_plant_says_so_at_error_and_stops_publishing(ros):
    """Issue 10 item 5: never NaN on the graph with diagnostics 'running'."""
    from diagnostic_msgs.msg import DiagnosticArray
    from csad_common.qos import DIAG
    plant, nodes, ex, seen, _pub = _graph([])
    diags = []
    mon = rclpy.create_node("monitor")
    mon.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex.add_node(mon)
    for _ in range(10):
        plant.lockstep_step(ex)
    nan = float("nan")
    plant.plant._step_fn = lambda model, st, tau, dt, unc, w: (nan,) * 6
    plant.lockstep_step(ex)
    assert plant.stopped
    n_seen = len(seen)
    for _ in range(5):
        plant.lockstep_step(ex)
    spin_until(ex, lambda: False, timeout_s=2.0)          # time for anything still queued
    assert len(seen) == n_seen == 11                       # nothing after the divergence
    assert all(math.isfinite(m.pose.position.x) for m in seen)
    errors = [s for a in diags for s in a.status if s.name == "csad/plant" and s.level == b"\x02"]
    assert errors and "diverged" in errors[-1].message
    assert plant.run(ex) == 1                              # the node ends with an error
    for n in (*nodes, mon):
        n.destroy_node()


def test_a_zero_quaternion_fault_reaches_the_pose_message(ros):
    plant, nodes, ex, seen, _pub = _graph([Parameter(
        "mocap.faults.scripted", value=[5.0, 0.05, 0.01, 0.0, 6.0, 0.1, 0.01, 2.0])])
    for _ in range(15):
        plant.lockstep_step(ex)
    q = {round(stamp_to_s(m.header.stamp), 2): m.pose.orientation for m in seen}
    assert (q[0.05].x, q[0.05].y, q[0.05].z, q[0.05].w) == (0.0, 0.0, 0.0, 0.0)
    n = math.sqrt(q[0.1].z ** 2 + q[0.1].w ** 2 + q[0.1].x ** 2 + q[0.1].y ** 2)
    assert n == pytest.approx(2.0)
    assert q[0.04].w == pytest.approx(1.0, abs=1e-3)
    for n_ in nodes:
        n_.destroy_node()


def test_the_barrier_is_public_and_its_timings_are_node_parameters(ros):
    """A plant alone: the barrier gives up at node.startup_timeout_s (0: at once) and says so;
    the protocol's timings are declared ROS parameters that refuse out-of-range values."""
    from csad_plant.node import PlantNode
    plant = PlantNode(parameter_overrides=[Parameter("node.startup_timeout_s", value=0.0),
                                           Parameter("node.start_settle_s", value=0.0)])
    ex = make_executor()
    ex.add_node(plant)
    try:
        assert plant.wait_for_graph(ex) == "timed_out"
        assert not hasattr(plant, "_wait_for_graph")
        for name, default in (("node.recorder_wait_max_s", 10.0), ("node.progress_period_s", 10.0),
                              ("node.realtime_warmup_s", 1.0)):
            assert plant.get_parameter(name).value == default
        res = plant.set_parameters([Parameter("node.recorder_wait_max_s", value=-1.0)])
        assert not res[0].successful
        assert plant.get_parameter("node.recorder_wait_max_s").value == 10.0
        # read once at start (review of #16): refused at run time, not accepted and ignored
        for name, value in (("node.mode", "realtime"), ("node.realtime_warmup_s", 5.0)):
            res = plant.set_parameters([Parameter(name, value=value)])
            assert not res[0].successful, name
        assert plant.get_parameter("node.mode").value == "lockstep"
    finally:
        plant.destroy_node()


@pytest.mark.parametrize("period_s,want_ms", [
    (0.1, [0, 100, 200, 250]),                   # the default: 10 Hz and the last sample
    (0.0, list(range(0, 260, 10)))])             # at most the step: every sample
def test_lockstep_publishes_the_clock_every_clock_period_and_at_the_last_sample(
        ros, period_s, want_ms):
    """Issue 15: /clock at t = 0, at the first sample of each node.clock_period_s and at the
    last sample of node.run_time_s; every sample is still published and answered."""
    from rosgraph_msgs.msg import Clock
    from csad_common.qos import CLOCK
    plant, nodes, ex, seen, _pub = _graph([Parameter("node.lockstep_timeout_s", value=5.0),
                                           Parameter("node.run_time_s", value=0.25),
                                           Parameter("node.clock_period_s", value=period_s)])
    clocks = []
    mon = rclpy.create_node("clock_monitor")
    mon.create_subscription(Clock, "/clock", lambda m: clocks.append(stamp_to_ns(m.clock)),
                            CLOCK)
    ex.add_node(mon)
    assert spin_until(ex, lambda: plant.pub_clock.get_subscription_count() > 0)
    try:
        assert plant.run(ex) == 0                           # stops after t = 0.25 s
        want = [ms * 1_000_000 for ms in want_ms]
        assert spin_until(ex, lambda: len(clocks) >= len(want), timeout_s=5.0)
        spin_until(ex, lambda: False, timeout_s=0.3)         # nothing more comes
        assert clocks == want
        assert [stamp_to_ns(m.header.stamp) for m in seen] == [k * 10_000_000
                                                              for k in range(26)]
        assert plant.counts["answers"] == 26 and plant.counts["timeouts"] == 0
    finally:
        for n in (*nodes, mon):
            n.destroy_node()
