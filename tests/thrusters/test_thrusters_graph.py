"""Twin equals DDS with CSAD's six thrusters: the in-process lockstep graph (plant with
thrusters.model six, allocator node, estimator, controller, guidance, metrics) against the
offline twin, same seed, 0.5 m square; and with thruster 2 lost mid-run, reconfigured in both
through the plant's csad/thrusters status."""
from pathlib import Path

import pytest

pytestmark = pytest.mark.system        # whole runs: the DDS graph and the twin

SIX = str(Path(__file__).with_name("lab2_six.yaml"))


def _run_both(extra_plant):
    from csad_bringup import twin
    from csad_bringup.graph import build_graph, run_lockstep
    from csad_common.spin import make_executor
    ov = {"guidance": {"size_m": 0.5}, "plant": {"seed": 7, **extra_plant}}
    nodes = build_graph(SIX, overrides=ov)
    assert "allocator" in nodes
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=600)
    live = nodes["metrics"].summary
    failed = nodes["allocator"].core.config.failed
    timeouts = nodes["plant"].counts["timeouts"]
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    r = twin.run(SIX, seed=7, overrides={"guidance": {"size_m": 0.5},
                                         "plant": dict(extra_plant)})
    return live, r, failed, timeouts


def _same(live, r):
    assert [round(t * 100) for t in live["leg_switch_s"]] == r.leg_switch_steps
    for k in ("iae", "iaew", "iadc", "energy"):
        assert live["metrics"]["total"][k] == pytest.approx(r.metrics["total"][k], rel=1e-6)


def test_lockstep_graph_with_six_thrusters_equals_the_twin(ros):
    live, r, failed, timeouts = _run_both({})
    assert r.completed and timeouts == 0 and failed == ()
    _same(live, r)


def test_lost_thruster_reconfigured_alike_in_the_graph_and_the_twin(ros):
    live, r, failed, timeouts = _run_both({"azimuths.failures.scripted": [1, 2, 20.0, 0, 0]})
    assert r.completed and timeouts == 0
    assert failed == (2,)                    # the allocator node took thruster 2 out
    _same(live, r)
