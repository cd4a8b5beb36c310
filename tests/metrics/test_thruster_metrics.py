"""Per-thruster IADC and shaft energy (issue #17; ours, not the thesis'), from the mathematics:
a constant thrust has zero IADC and energy P t with P = 2 pi n Q written out here from the
open-water laws; a ramp's IADC is |delta thrust|; the azimuth IADC takes the short way round;
the join waits for the command and refuses bad stamps and bad commands as for the other
streams; evaluate recomputes the figures from a bag and checks them against the live summary."""
import math
from pathlib import Path

import pytest

from csad_metrics.core import THRUSTER_LABELS, LABELS, Metrics, shaft_power_w
from csad_metrics.join import MetricsJoin
from csad_thrusters.config import DELTA_RAD, K_Q, K_T, PropellerConfig

RHO, D = 1000.0, 0.03          # the basin's water and CSAD's propellers (cRIO initfile)
ZERO3 = (0.0, 0.0, 0.0)
MS = 1_000_000


def _power_by_hand(i, f):
    """2 pi n Q, n from f = K_T rho D^4 n|n|, Q = K_Q rho D^5 n|n| (both signs: n, Q alike)."""
    n = math.sqrt(abs(f) / (K_T[i] * RHO * D ** 4))
    return 2 * math.pi * K_Q[i] * RHO * D ** 5 * n ** 3


def _feed(m, k, dt, thrust, alpha=DELTA_RAD, leg=0):
    m.update(k * dt, ZERO3, ZERO3, ZERO3, ZERO3, leg, thrust_n=thrust, alpha_rad=alpha)


@pytest.mark.core
def test_shaft_power_from_the_open_water_laws():
    f = (1.5, 0.7, -0.8, 0.0, 1.0, -0.3)
    p = shaft_power_w(PropellerConfig(), f)
    for i in range(6):
        assert p[i] == pytest.approx(_power_by_hand(i, f[i]), rel=1e-12)
        assert p[i] >= 0.0
    # reverse thrust costs the power of the same forward thrust (forward = reverse K_T, K_Q)
    assert shaft_power_w(PropellerConfig(), [-x for x in f]) == pytest.approx(p, rel=1e-12)
    # P grows as f^(3/2): four times the thrust, eight times the power
    q = shaft_power_w(PropellerConfig(), [4 * x for x in f])
    assert q == pytest.approx([8 * x for x in p], rel=1e-12)


@pytest.mark.core
def test_the_loops_scaled_power_equals_the_function_form():
    """The core's hot loop uses P(f) = P(1 N) |f|^(3/2); it must equal shaft_power_w."""
    import random
    rng = random.Random(17)
    for _ in range(200):
        f = [rng.uniform(-0.8, 1.5) for _ in range(6)]
        m = Metrics()
        _feed(m, 0, 0.01, f)
        _feed(m, 1, 0.01, f)
        want = shaft_power_w(PropellerConfig(), f)
        assert [e / 0.01 for e in m.thrusters.shaft_energy_j] == pytest.approx(want, rel=1e-12)


@pytest.mark.core
def test_constant_thrust_zero_iadc_and_energy_p_t():
    m, dt = Metrics(), 0.01
    f = (1.2, 0.4, 0.9, -0.5, 0.0, 1.5)
    for k in range(1001):                                   # 10 s
        _feed(m, k, dt, f)
    d = m.summary()["thrusters"]["total"]
    assert d["thrust_iadc_n"] == [0.0] * 6 and d["azimuth_iadc_rad"] == [0.0] * 6
    for i in range(6):
        assert d["shaft_energy_j"][i] == pytest.approx(_power_by_hand(i, f[i]) * 10.0,
                                                       rel=1e-9)
    assert d["shaft_energy_j_total"] == pytest.approx(
        sum(_power_by_hand(i, f[i]) for i in range(6)) * 10.0, rel=1e-9)
    # the generalized figures are untouched by the per-thruster ones (zero force fed)
    assert m.total.iadc == 0.0 and m.total.energy == 0.0


@pytest.mark.core
def test_ramp_iadc_is_the_change_of_thrust_and_energy_the_held_command():
    m, dt, n = Metrics(), 0.01, 500
    f0, f1 = 0.2, 1.4
    for k in range(n + 1):                                  # thruster 1 ramps f0 -> f1
        f = f0 + (f1 - f0) * k / n
        _feed(m, k, dt, (f, 0.0, 0.0, 0.0, 0.0, 0.0))
    d = m.thrusters
    assert d.thrust_iadc_n[0] == pytest.approx(f1 - f0, rel=1e-9)
    assert d.thrust_iadc_n[1:] == [0.0] * 5
    # zero-order hold: each command for its interval, the last one not yet held
    want = sum(_power_by_hand(0, f0 + (f1 - f0) * k / n) * dt for k in range(n))
    assert d.shaft_energy_j[0] == pytest.approx(want, rel=1e-9)
    # up and back down: twice the change (total variation)
    for k in range(n + 1, 2 * n + 1):
        _feed(m, k, dt, (f1 - (f1 - f0) * (k - n) / n, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert d.thrust_iadc_n[0] == pytest.approx(2 * (f1 - f0), rel=1e-9)


@pytest.mark.core
def test_azimuth_iadc_takes_the_short_way_round():
    m = Metrics()
    a0 = list(DELTA_RAD)
    a1 = list(a0)
    a1[0] = -3.0                                            # pi -> -3.0: 0.1416 rad, not 6.14
    a1[3] = 0.5
    _feed(m, 0, 0.01, (0.0,) * 6, a0)
    _feed(m, 1, 0.01, (0.0,) * 6, a1)
    d = m.thrusters.azimuth_iadc_rad
    assert d[0] == pytest.approx(math.pi - 3.0, rel=1e-12)
    assert d[3] == pytest.approx(0.5, rel=1e-12)
    assert d[1] == d[2] == d[4] == d[5] == 0.0


@pytest.mark.core
def test_per_leg_sums_to_the_total_and_labels_follow():
    m = Metrics()
    assert m.labels() == LABELS and len(m.vector(0)) == len(LABELS)
    for k in range(300):
        _feed(m, k, 0.01, (0.5 + 0.001 * k, 0.3, -0.2, 0.1, 0.0, 0.0), leg=k // 100)
    s = m.summary()["thrusters"]
    for key in ("thrust_iadc_n", "shaft_energy_j"):
        for i in range(6):
            assert sum(leg[key][i] for leg in s["legs"].values()) == pytest.approx(
                s["total"][key][i], rel=1e-12)
    assert m.labels() == LABELS + THRUSTER_LABELS
    v = m.vector(2)
    assert len(v) == len(LABELS) + 3 + 18
    assert v[len(LABELS) + 2] == pytest.approx(s["total"]["shaft_energy_j_total"])


@pytest.mark.core
def test_a_bad_command_is_refused_by_the_core():
    m = Metrics()
    with pytest.raises(ValueError, match="6 thrusts"):
        m.update_thrusters(0.0, (1.0,) * 5, DELTA_RAD)
    with pytest.raises(ValueError, match="non-finite"):
        m.update_thrusters(0.0, (1.0, math.nan, 0, 0, 0, 0), DELTA_RAD)
    assert m.thrusters is None
    # through update: refused before anything is added (review of #17: the generalized
    # figures were added first, and a missing azimuth list was a TypeError)
    with pytest.raises(ValueError, match="non-finite"):
        m.update(0.1, ZERO3, ZERO3, (1.0, 0.0, 0.0), (0.5, 0.0, 0.0),
                 thrust_n=(math.inf,) + (0.0,) * 5, alpha_rad=DELTA_RAD)
    with pytest.raises(ValueError, match="both"):
        m.update(0.1, ZERO3, ZERO3, (1.0, 0.0, 0.0), (0.5, 0.0, 0.0), thrust_n=(0.0,) * 6)
    assert m.samples == 0 and m.total.iae == 0.0 and m.thrusters is None


def _sample(j, ns, now=None, thrust=(0.5,) * 6):
    j.add_estimate(ns, (0.01, 0.0, 0.0), ZERO3, now_ns=now)
    j.add_target(ns, ZERO3, 0, False, now_ns=now)
    j.add_tau(ns, (0.1, 0.0, 0.0), now_ns=now)
    return j.add_thrusters(ns, thrust, DELTA_RAD, now_ns=now)


@pytest.mark.core
def test_join_waits_for_the_command_and_feeds_the_headline_only():
    j = MetricsJoin(expect_thrusters=True, expect_truth=True)
    j.add_estimate(10, (0.01, 0.0, 0.0), ZERO3)
    j.add_target(10, ZERO3, 0, False)
    j.add_tau(10, (0.1, 0.0, 0.0))
    assert j.add_truth(10, ZERO3, ZERO3) == []             # no command yet
    assert j.add_thrusters(10, (0.5,) * 6, DELTA_RAD) == [10]
    assert j.target.thrusters is not None and j.truth.thrusters is None
    s = j.summary()
    assert "thrusters" in s["metrics"] and "thrusters" not in s["metrics_truth"]
    assert s["refused_invalid_messages"] == 0


@pytest.mark.core
def test_join_refuses_bad_stamps_of_the_command_as_for_the_other_streams():
    ref, j = MetricsJoin(expect_thrusters=True), MetricsJoin(expect_thrusters=True)
    t0 = 5_000 * MS
    for k in range(30):
        now = t0 + k * 10 * MS
        _sample(ref, now, now)
        _sample(j, now, now)
        if k == 10:                      # a command stamped 10 s ahead of the clock
            assert j.add_thrusters(now + 10_000 * MS, (1.5,) * 6, DELTA_RAD, now_ns=now) == []
        if k == 20:                      # a command older than the last processed stamp
            assert j.add_thrusters(now - 50 * MS, (1.5,) * 6, DELTA_RAD, now_ns=now) == []
    assert j.refused_future == {"thrusters": 1} and "thrusters stamped 10.000 s" in \
        j.last_refusal
    assert j.target.samples == ref.target.samples == 30
    assert j.summary()["metrics"]["thrusters"] == ref.summary()["metrics"]["thrusters"]


@pytest.mark.core
def test_join_refuses_and_counts_a_bad_command():
    j = MetricsJoin(expect_thrusters=True)
    assert _sample(j, 10, thrust=(0.5,) * 5) == []
    assert _sample(j, 20, thrust=(0.5, math.inf, 0, 0, 0, 0)) == []
    assert j.refused_invalid == {"thrusters": 2} and "non-finite" in j.last_refusal
    assert j.target.samples == 0
    assert _sample(j, 30) == [30]                           # the stale incomplete ones dropped
    assert j.dropped == 2 and j.summary()["refused_invalid_messages"] == 2


@pytest.mark.core
def test_compare_sees_a_per_thruster_difference():
    from csad_metrics.evaluate import compare
    j = MetricsJoin(expect_thrusters=True)
    for k in range(20):
        _sample(j, (k + 1) * 10 * MS, thrust=(0.5 + 0.01 * k,) * 6)
    a = j.summary()["metrics"]
    import copy
    b = copy.deepcopy(a)
    assert compare(a, b) == []
    b["thrusters"]["total"]["shaft_energy_j"][3] *= 1.0 + 1e-6
    assert [k for k, _x, _y in compare(a, b)] == ["thrusters.total.shaft_energy_j[4]"]
    del b["thrusters"]
    assert compare(a, b) == [("thrusters", "present", "missing")]


def _messages(n=300):
    """A short run with a rotating-azimuth command: (ns, topic, type, message) in the order
    a lockstep graph publishes them (estimate, target, force, then the allocator's command)."""
    from csad_common.msgs import ns_to_stamp, odom_msg, target_msg, wrench_msg
    from csad_thrusters.msgs import command_msg
    out = []
    for k in range(n):
        ns = 5_000 * MS + k * 10 * MS
        st = ns_to_stamp(ns)
        leg = k * 2 // n
        label = f"leg:{leg}" + (":done" if k == n - 1 else "")
        thrust = [0.3 + 0.8 * math.sin(0.05 * k + i) for i in range(6)]
        alpha = [a + 0.3 * math.sin(0.02 * k) for a in DELTA_RAD]
        out += [(ns, "state/estimate", "nav_msgs/msg/Odometry",
                 odom_msg((0.01 * k, 0.0, 0.1), (0.01, 0.0, 0.0), st)),
                (ns, "guidance/target", "trajectory_msgs/msg/MultiDOFJointTrajectory",
                 target_msg((1.0, 0.0, 0.0), ZERO3, ZERO3, st, label=label)),
                (ns, "control/tau", "geometry_msgs/msg/WrenchStamped",
                 wrench_msg((0.1 + 0.001 * k, 0.0, 0.0), st)),
                (ns, "thrusters/command", "sensor_msgs/msg/JointState",
                 command_msg(alpha, thrust, st))]
    return out


@pytest.mark.ros
def test_live_node_and_evaluate_of_its_bag_agree_per_thruster(ros, tmp_path, capsys):
    """The metrics node (node.thrusters) on the messages of a run writes summary.json with the
    per-thruster figures; the same messages in a bag, ``evaluate`` recomputes and checks them
    (and a summary that differs in one thruster's energy is caught)."""
    import json

    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from csad_common.bag import BagWriter
    from csad_common.msgtypes import message_class
    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    from csad_metrics import evaluate
    from csad_metrics.node import MetricsNode
    from rosutil import spin_until

    msgs = _messages()
    run = tmp_path / "run"
    node = MetricsNode(namespace="/csad", parameter_overrides=[
        Parameter("node.thrusters", value=True), Parameter("run_dir", value=str(run))])
    io = rclpy.create_node("io", namespace="/csad")
    pubs = {}
    for _ns, topic, ty, _m in msgs[:4]:
        pubs[topic] = io.create_publisher(message_class(ty), topic, DATA)
    from std_msgs.msg import Float64MultiArray
    topic_msgs = []
    io.create_subscription(Float64MultiArray, "metrics", topic_msgs.append, DATA)
    ex = make_executor()
    for n in (node, io):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: all(p.get_subscription_count() > 0
                                          for p in pubs.values()))
        for i, (_ns, topic, _ty, m) in enumerate(msgs):
            pubs[topic].publish(m)
            if i % 4 == 3:                          # one sample at a time (DATA keeps 10)
                k = i // 4
                assert spin_until(ex, lambda: node.join.target.samples >= k + 1 or
                                  node.finished), f"sample {k} not processed"
        assert spin_until(ex, lambda: node.finished)
        final = node.summary["metrics"]["thrusters"]["total"]["shaft_energy_j_total"]
        # the message published at the end carries the final figures (wait for it)
        assert spin_until(ex, lambda: topic_msgs and topic_msgs[-1].data[
            len(LABELS) + 2] == final)
        last = topic_msgs[-1]
        labels = last.layout.dim[0].label.split(",")
        assert tuple(labels) == LABELS + THRUSTER_LABELS and len(last.data) == len(labels)
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()
    live = json.loads((run / "summary.json").read_text())
    th = live["metrics"]["thrusters"]
    assert live["completed"] and live["metrics"]["samples"] == len(msgs) // 4
    assert th["total"]["azimuth_iadc_rad_total"] > 0.0 and set(th["legs"]) == {"0", "1"}
    # the join fed directly gives the same figures (the node adds nothing of its own)
    from csad_common.msgs import odom_to_state, target_from_msg, wrench_to_tau
    from csad_thrusters.msgs import command_from_msg
    j = MetricsJoin(expect_thrusters=True)
    for ns, topic, _ty, m in msgs:
        if topic == "state/estimate":
            eta, nu, _ = odom_to_state(m)
            j.add_estimate(ns, eta, nu)
        elif topic == "guidance/target":
            eta, _d, _dd, leg, done = target_from_msg(m)
            j.add_target(ns, eta, leg, done)
        elif topic == "control/tau":
            j.add_tau(ns, wrench_to_tau(m))
        else:
            j.add_thrusters(ns, *command_from_msg(m))
    assert j.summary()["metrics"]["thrusters"] == th
    got = dict(zip(labels, last.data))
    assert got["shaft_energy"] == th["total"]["shaft_energy_j_total"]
    assert got["thrust_iadc_6"] == th["total"]["thrust_iadc_n"][5]
    # the bag of the run: evaluate agrees, and sees one thruster's energy changed
    with BagWriter(run / "bag") as w:
        for _ns, topic, ty, _m in msgs[:4]:
            w.add_topic(f"/csad/{topic}", ty)
        for ns, topic, _ty, m in msgs:
            w.write(f"/csad/{topic}", ns, serialize_message(m))
    capsys.readouterr()
    assert evaluate.main([str(run)]) == 0
    out = capsys.readouterr().out
    assert "per thruster" in out and "agrees with the live summary" in out
    live["metrics"]["thrusters"]["legs"]["1"]["shaft_energy_j"][4] *= 1.001
    (tmp_path / "changed.json").write_text(json.dumps(live))
    assert evaluate.main([str(run), "--summary", str(tmp_path / "changed.json")]) == 2
    assert "thrusters.legs.1.shaft_energy_j[5]" in capsys.readouterr().err
    # a live node that ran without node.thrusters: evaluate follows it (no per-thruster figures
    # of its own to disagree with)
    del live["metrics"]["thrusters"]
    (run / "summary.json").write_text(json.dumps(live))
    assert evaluate.main([str(run)]) == 0
    assert "per thruster" not in capsys.readouterr().out


@pytest.mark.ros
def test_metrics_node_refuses_a_malformed_command_and_reports_it(ros):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from csad_common import diagnostics as dg
    from csad_common.msgs import ns_to_stamp
    from csad_common.qos import DATA, DIAG
    from csad_common.spin import make_executor
    from csad_metrics.node import MetricsNode
    from rosutil import spin_until

    node = MetricsNode(namespace="/csad", parameter_overrides=[
        Parameter("node.thrusters", value=True)])
    io = rclpy.create_node("io", namespace="/csad")
    pub = io.create_publisher(JointState, "thrusters/command", DATA)
    diags = []
    io.create_subscription(DiagnosticArray, "/diagnostics", diags.append, DIAG)
    ex = make_executor()
    for n in (node, io):
        ex.add_node(n)
    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
        m = JointState()
        m.header.stamp = ns_to_stamp(5_000 * MS)
        m.name = ["bow_center"]
        m.position, m.effort = [0.0], [1.0]
        pub.publish(m)
        assert spin_until(ex, lambda: node.join.refused_invalid_total == 1)
        node._diagnostics()
        assert spin_until(ex, lambda: any(s.name == "csad/metrics" for d in diags
                                          for s in d.status))
        st = [s for d in diags for s in d.status if s.name == "csad/metrics"][-1]
        assert st.level == dg.WARN and "invalid messages refused" in st.message
        assert {kv.key: kv.value for kv in st.values}["refused_invalid"] == "1"
    finally:
        ex.shutdown()
        node.destroy_node()
        io.destroy_node()


@pytest.mark.core
def test_a_join_stuck_on_a_missing_input_names_it():
    """Samples that wait for an input which never comes (node.thrusters on, no allocator):
    the join names what the oldest one lacks, so the node can report it instead of OK."""
    from csad_metrics.join import MetricsJoin
    j = MetricsJoin(expect_thrusters=True)
    assert j.missing() == []
    for k in range(1, 4):
        ns = k * 10 * MS
        j.add_estimate(ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        j.add_target(ns, (0.0, 0.0, 0.0), 0, False)
        j.add_tau(ns, (0.0, 0.0, 0.0))
    assert len(j.pending) == 3 and j.target.samples == 0
    assert j.missing() == ["thrusters"]


@pytest.mark.ros
def test_metrics_node_without_its_thruster_input_is_not_ok(ros):
    """node.thrusters on and no thrusters/command: the diagnostic is WARN and says what is
    missing (it said OK, "recording", while no sample ever completed)."""
    from csad_common import diagnostics as dg
    from csad_metrics.node import STUCK_SAMPLES, MetricsNode
    from rclpy.parameter import Parameter
    node = MetricsNode(namespace="/csad", parameter_overrides=[
        Parameter("node.thrusters", value=True)])
    sent = []
    node.pub_diag.publish = sent.append
    try:
        for k in range(1, STUCK_SAMPLES + 2):
            ns = k * 10 * MS
            node.join.add_estimate(ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            node.join.add_target(ns, (0.0, 0.0, 0.0), 0, False)
            node.join.add_tau(ns, (0.0, 0.0, 0.0))
        node._diagnostics()
        st = [s for d in sent for s in d.status if s.name == "csad/metrics"][-1]
        assert st.level == dg.WARN
        assert "none complete: no thrusters" in st.message
    finally:
        node.destroy_node()


def _profiles():
    from csad_bringup.profiles import available
    return [*available(), str(Path(__file__).parents[1] / "thrusters" / "lab2_six.yaml")]


@pytest.mark.core
@pytest.mark.parametrize("profile", _profiles())
def test_the_metrics_propellers_are_the_allocators_in_every_profile(profile):
    """The metrics node's ``propeller.*`` are a copy of the allocator's ``thrusters.propeller.*``
    (ROS 2 parameters are per node, and the metrics node runs on the shore host, apart from the
    allocator on the vessel: it holds its own). Nothing else holds the two equal, so this test
    does, for every profile shipped, as the twin reads them (csad_bringup.profiles, twin's
    allocator_config) and as the graph's nodes get them (csad_bringup.pipeline): the shaft
    energy is computed with the propellers of the thrusters the allocator commands."""
    from csad_bringup.pipeline import describe
    from csad_bringup.profiles import load_profile
    from csad_bringup.twin import allocator_config
    from csad_common.paramfile import core_parameters
    from csad_metrics.config import MetricsConfig
    from csad_model.config import build
    from csad_thrusters.config import AllocatorConfig
    prof = load_profile(profile)
    assert prof.metrics.propeller == allocator_config(prof.path).thrusters.propeller
    pipe = describe(profile)

    def built(cls, node):
        values = core_parameters(pipe.node(node).parameters())
        values.pop("use_sim_time", None)
        return build(cls, values)
    if pipe.six:
        assert built(MetricsConfig, "metrics").propeller == \
            built(AllocatorConfig, "allocator").thrusters.propeller
