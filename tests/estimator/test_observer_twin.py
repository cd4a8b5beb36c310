"""Twin equality for the model-based observer (issue 11): the observer's input rule is the same
in the lockstep DDS graph and in the offline twin, so the two publish the same estimates bit for
bit (the thesis filter's equality is tested in tests/system/test_graph.py)."""
import numpy as np
import pytest

from csad_bringup import twin
from csad_bringup.graph import build_graph, run_lockstep
from csad_common.msgs import odom_to_state, stamp_to_ns
from csad_common.spin import make_executor

# the whole lockstep graph (every node, in process) and the twin: an end-to-end run
pytestmark = pytest.mark.system
T_END = 15.0
OV = {"estimator": {"kind": "observer"}, "guidance": {"size_m": 0.5}, "plant": {"seed": 5}}


@pytest.mark.parametrize("tau_late", [False, True], ids=["in_order", "tau_after_pose"])
def test_lockstep_graph_equals_the_twin_for_the_observer(ros, tau_late):
    """``tau_after_pose``: the force answering estimate k reaches the estimator only after the
    pose k+1 (DDS does not order two writers' samples): the estimate must not change."""
    nodes = build_graph("lab2", overrides=OV)
    est_node = nodes["estimator"]
    if tau_late:
        deferred = []
        on_pose, on_tau = est_node.sub_pose.callback, est_node.sub_tau.callback

        def pose_then_taus(m):
            on_pose(m)
            while deferred:
                on_tau(deferred.pop(0))
        est_node.sub_pose.callback = pose_then_taus
        est_node.sub_tau.callback = deferred.append
    live = {}
    orig = est_node.pub_est.publish

    def publish(m):
        eta, nu, _ = odom_to_state(m)
        live[stamp_to_ns(m.header.stamp)] = (*eta, *nu)
        orig(m)
    est_node.pub_est.publish = publish
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=300, until=lambda: nodes["plant"].plant.t > T_END)
    assert est_node.core.config.kind == "observer"
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    r = twin.run("lab2", overrides=OV, max_time_s=T_END)
    cols = twin.LOG_COLUMNS
    idx = [cols.index(c) for c in ("x_hat", "y_hat", "psi_hat", "u_hat", "v_hat", "r_hat")]
    rows = {int(round(row[0] * 100)): row[idx] for row in r.log if row[cols.index("mode")] >= 0}
    common = sorted(set(rows) & {int(round(ns * 1e-7)) for ns in live})
    assert len(common) > 0.9 * T_END * 100
    live_by_k = {int(round(ns * 1e-7)): v for ns, v in live.items()}
    diff = max(float(np.max(np.abs(np.array(live_by_k[k]) - rows[k]))) for k in common)
    assert diff <= 1e-12, f"largest difference {diff:g}"
