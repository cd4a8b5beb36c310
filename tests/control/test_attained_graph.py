"""Twin equals DDS when the loop closes on the attained force (issue 17): the in-process lockstep
graph with CSAD's six thrusters and ``attained.source: topic`` (the controller waits in lockstep
for the allocator's control/tau_attained of the previous tick) against the offline twin (which
calls ``set_attained`` right after the allocator); same seed, 0.5 m square."""
from pathlib import Path

import pytest

pytestmark = pytest.mark.system        # whole runs: the DDS graph and the twin

SIX = str(Path(__file__).parents[1] / "thrusters" / "lab2_six.yaml")
OV = {"guidance": {"size_m": 0.5}, "plant": {"seed": 7},
      "controller": {"law": "l1", "handling": "mrs", "attained.source": "topic"}}


def test_lockstep_graph_on_the_attained_force_equals_the_twin(ros):
    from csad_bringup import twin
    from csad_bringup.graph import build_graph, run_lockstep
    from csad_common.spin import make_executor
    nodes = build_graph(SIX, overrides=OV)
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=600)
    live = nodes["metrics"].summary
    ctl = nodes["controller"]
    used, missing = ctl.core.attained_used, ctl.core.attained_missing
    timeouts = ctl.counts["attained_timeouts"]
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    r = twin.run(SIX, overrides=OV)
    assert r.completed
    assert timeouts == 0 and missing == 0 and used > 1000
    assert r.controller["attained_missing"] == 0
    assert r.controller["attained_used"] == used
    assert [round(t * 100) for t in live["leg_switch_s"]] == r.leg_switch_steps
    for k in ("iae", "iaew", "iadc", "energy"):
        assert live["metrics"]["total"][k] == pytest.approx(r.metrics["total"][k], rel=1e-6)
