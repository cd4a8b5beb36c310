"""The node graph in one process, on one executor, in lockstep (real rclpy, real DDS): whole
4-corner runs, and the twin == DDS equality (lab2 with the estimator, thesis_sim with the
measurements)."""
import math

import numpy as np
import pytest
import rclpy

from csad_bringup import twin
from csad_bringup.graph import build_graph, run_lockstep
from csad_common.msgs import stamp_to_s
from csad_common.spin import make_executor

pytestmark = pytest.mark.system        # whole runs of the graph

SMALL = {"guidance": {"size_m": 0.5}}


def _graph(law, handling, extra=None, profile="lab2"):
    ov = {"controller": {"law": law, "handling": handling}, "guidance": {"size_m": 0.5},
          "metrics": {"node.truth": True}}
    for k, v in (extra or {}).items():
        ov.setdefault(k, {}).update(v)
    return build_graph(profile, overrides=ov)


def _close(nodes, ex):
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()


@pytest.mark.parametrize("law", ["npnv", "nplv", "l1", "ii"])
def test_full_4corner_completes_with_every_law(ros, law):
    nodes = _graph(law, "mrs")
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=600)
    s = nodes["metrics"].summary
    assert s["completed"] and len(s["leg_switch_s"]) == 4
    assert nodes["plant"].counts["timeouts"] == 0
    _close(nodes, ex)


@pytest.mark.parametrize("profile", ["lab2", "thesis_sim"])
def test_lockstep_graph_equals_the_offline_twin(ros, profile):
    """Same seed: the same leg-switch steps and the same metrics (1e-6 relative; bit for bit
    in practice) from the DDS graph and from the twin (the estimator in the loop with lab2,
    the plant's measurements with thesis_sim)."""
    nodes = _graph("l1", "mrs", {"plant": {"seed": 7}}, profile=profile)
    assert ("estimator" in nodes) == (profile == "lab2")
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=600)
    live = nodes["metrics"].summary
    _close(nodes, ex)
    r = twin.run(profile, law="l1", handling="mrs", seed=7,
                 overrides={"guidance": {"size_m": 0.5}})
    assert live["completed"] and r.completed
    assert [round(t * 100) for t in live["leg_switch_s"]] == r.leg_switch_steps
    for k in ("iae", "iaew", "iadc", "energy"):
        assert live["metrics"]["total"][k] == pytest.approx(r.metrics["total"][k], rel=1e-6)


def test_frozen_capture_mid_leg_gives_no_spike_in_the_force(ros):
    """A 1.5 s freeze in the middle of the first leg, without MRS: the applied force does not
    jump at the freeze or at the recovery by more than twice its largest move elsewhere in
    the leg (with the lab's plain derivative filter it jumps by about 8 times, see the note)."""
    nodes = _graph("npnv", "none", {"plant": {"mocap.faults.scripted": [1.0, 6.0, 1.5, 0.0],
                                              "mocap.faults.freeze_rate": 0.0,
                                              "mocap.faults.jump_rate": 0.0}})
    taus = []
    nodes["controller"].pub_tau.publish = (lambda orig: (lambda m: (taus.append(
        (stamp_to_s(m.header.stamp), m.wrench.force.x,
         m.wrench.force.y, m.wrench.torque.z)), orig(m))[1]))(nodes["controller"].pub_tau.publish)
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=300, until=lambda: nodes["plant"].plant.t > 14.0)
    assert nodes["estimator"].core.counters.freezes >= 1
    a = np.array(taus)
    d = np.abs(np.diff(a[:, 1:], axis=0))
    t = a[1:, 0]
    near = (t > 5.9) & (t < 8.5)
    elsewhere = (t > 0.5) & ~near
    assert np.all(d[near].max(axis=0) <= 2.0 * d[elsewhere].max(axis=0) + 1e-6)
    _close(nodes, ex)


def test_law_switch_mid_run_through_parameters(ros):
    from rclpy.parameter import Parameter
    nodes = _graph("l1", "mrs")
    ex = make_executor()
    ctl = nodes["controller"]
    switched = {"done": False, "refused": None}

    def until():
        if not switched["done"] and nodes["plant"].plant.t > 8.0:
            r = ctl.set_parameters([Parameter("law", value="l2")])[0]
            switched["refused"] = r
            assert ctl.set_parameters([Parameter("law", value="npnv")])[0].successful
            switched["done"] = True
        return False
    assert run_lockstep(nodes, ex, max_wall_s=600, until=until)
    assert not switched["refused"].successful
    assert "unknown law 'l2'" in switched["refused"].reason
    assert ctl.core.config.law == "npnv" and ctl.core.switches == 1
    assert nodes["metrics"].summary["completed"]
    _close(nodes, ex)


def test_estimator_destroyed_and_recreated_controller_goes_safe_and_recovers(ros):
    from csad_estimator.node import EstimatorNode
    from csad_bringup.graph import node_overrides
    nodes = _graph("l1", "mrs", {"plant": {"node.lockstep_timeout_s": 0.02},
                                 "controller": {"node.max_estimate_age_s": 0.3,
                                                "node.watchdog_in_sim": True}})
    ex = make_executor()
    state = {"phase": 0, "safe_seen": 0}

    def until():
        t = nodes["plant"].plant.t
        if state["phase"] == 0 and t > 5.0:
            ex.remove_node(nodes["estimator"])
            nodes["estimator"].destroy_node()
            state["phase"] = 1
        elif state["phase"] == 1:
            state["safe_seen"] = max(state["safe_seen"], nodes["controller"].counts["safe_steps"])
            if t > 7.0:
                nodes["estimator"] = EstimatorNode(
                    namespace="/csad", parameter_overrides=node_overrides("lab2", "estimator"))
                ex.add_node(nodes["estimator"])
                state["phase"] = 2
        return False
    assert run_lockstep(nodes, ex, max_wall_s=600, until=until)
    assert state["safe_seen"] > 0
    assert nodes["plant"].counts["timeouts"] > 0          # the answers were missing
    assert nodes["metrics"].summary["completed"]          # and the test completed after
    _close(nodes, ex)
