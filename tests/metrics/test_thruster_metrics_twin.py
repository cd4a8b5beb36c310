"""Twin equals DDS for the per-thruster figures (issue #17): the in-process lockstep graph with
CSAD's six thrusters and the metrics node joining ``thrusters/command`` (``node.thrusters``)
against the offline twin feeding the allocator's output to the same core; same seed, 0.5 m
square. Both compute from the same commands in the same order, so every figure (generalized and
per thruster, total and per leg) agrees, to 1e-6 relative as the other twin-equality tests
(tests/system/test_graph.py) hold them; bit for bit when the two runs are."""
from pathlib import Path

import pytest

pytestmark = pytest.mark.system        # a whole 4-corner run, graph and twin

SIX = str(Path(__file__).parents[1] / "thrusters" / "lab2_six.yaml")


def test_per_thruster_metrics_of_the_graph_equal_the_twin(ros):
    from csad_bringup import twin
    from csad_bringup.graph import build_graph, run_lockstep
    from csad_common.spin import make_executor
    from csad_metrics.evaluate import compare
    ov = {"guidance": {"size_m": 0.5}, "plant": {"seed": 7},
          "metrics": {"node.thrusters": True}}
    nodes = build_graph(SIX, overrides=ov)
    ex = make_executor()
    try:
        assert run_lockstep(nodes, ex, max_wall_s=600)
        live = nodes["metrics"].summary
    finally:
        for n in nodes.values():
            ex.remove_node(n)
            n.destroy_node()
    r = twin.run(SIX, seed=7, overrides={"guidance": {"size_m": 0.5}}, log=False)
    assert r.completed and live["completed"]
    th = live["metrics"]["thrusters"]["total"]
    assert th["shaft_energy_j_total"] > 0.0 and th["thrust_iadc_n_total"] > 0.0
    assert th["azimuth_iadc_rad"] == [0.0] * 6           # the basin's fixed azimuths
    assert compare(live["metrics"], r.metrics, rel=1e-6) == []
