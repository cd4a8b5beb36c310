"""A capture drop-out longer than the controller's estimate age, in lockstep (issue 16 review).

In lockstep the estimator answers nothing during a drop-out (its silence watchdog runs on wall
time only), the plant holds the thrust, and the offline twin does the same. The controller's
staleness watchdog must not run on simulated time by default: its safe step, stamped on the
clock the plant had just published, was taken by the plant as the answer to the first sample
after the gap (the law's real answer then dropped as a repeat), so the DDS run left the twin.
"""
import pytest

from csad_bringup import twin
from csad_bringup.graph import build_graph, run_lockstep
from csad_common.msgs import stamp_to_s
from csad_common.spin import make_executor

pytestmark = pytest.mark.system        # a piece of a whole run of the graph

#: a 1 s drop-out at t = 3 s (FaultConfig.scripted: type 3 = dropout, start, duration, size)
FAULTS = {"mocap.faults.scripted": [3.0, 3.0, 1.0, 0.0], "seed": 3}
T_END_S = 6.0


def _dds_forces(extra_controller=None):
    ov = {"controller": {"law": "l1", "handling": "mrs", **(extra_controller or {})},
          "guidance": {"size_m": 0.5}, "plant": dict(FAULTS)}
    nodes = build_graph("lab2", overrides=ov)
    taus = []
    pub = nodes["controller"].pub_tau
    orig = pub.publish

    def spy(m):
        taus.append((stamp_to_s(m.header.stamp), m.wrench.force.x, m.wrench.force.y,
                     m.wrench.torque.z))
        orig(m)
    pub.publish = spy
    ex = make_executor()
    try:
        assert run_lockstep(nodes, ex, max_wall_s=300,
                            until=lambda: nodes["plant"].plant.t > T_END_S)
        safe = nodes["controller"].counts["safe_steps"]
    finally:
        for n in nodes.values():
            ex.remove_node(n)
            n.destroy_node()
    return taus, safe


def test_a_long_drop_out_in_lockstep_equals_the_twin(ros):
    taus, safe = _dds_forces()
    assert safe == 0, "no safe step: the estimate was never lost, only silent"
    r = twin.run("lab2", law="l1", handling="mrs", max_time_s=T_END_S,
                 overrides={"plant": dict(FAULTS), "guidance": {"size_m": 0.5}})
    cols = {c: i for i, c in enumerate(twin.LOG_COLUMNS)}
    answered = r.log[r.log[:, cols["mode"]] != -1]
    twin_taus = {round(row[cols["t"]] * 100): (row[cols["tau_x"]], row[cols["tau_y"]],
                                               row[cols["tau_n"]]) for row in answered}
    dds = {round(t * 100): f for t, *f in taus if t < T_END_S - 0.05}
    # the gap is there (no answers in [3, 4) s), the first answer after it is the twin's, and
    # every DDS force is the twin's, step for step
    assert not any(300 <= k < 400 for k in dds)
    assert min(k for k in dds if k >= 300) == min(k for k in twin_taus if k >= 300)
    assert set(dds) == {k for k in twin_taus if k < max(dds) + 1}
    for k, f in dds.items():
        assert f == pytest.approx(twin_taus[k], rel=1e-9, abs=1e-12), f"t = {k / 100} s"


def test_the_watchdog_on_simulated_time_is_an_option(ros):
    """With node.watchdog_in_sim the old behaviour is there on request: safe steps in the gap."""
    _, safe = _dds_forces({"node.watchdog_in_sim": True})
    assert safe > 0
