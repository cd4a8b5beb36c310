"""Beyond one machine: the graph split across two network namespaces joined by a veth pair.

The plant, guidance, metrics and recorder run on the "shore" host, the estimator and controller
on the "vessel" host; DDS discovers over multicast on the link and carries the data over UDP
(shared memory off, so nothing takes a shortcut between the namespaces). The loop must close,
the test complete with the metrics of the offline twin, and the traffic cross the link.
"""
import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from csad_bringup import twin

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.system


def test_the_loop_closes_across_two_hosts(tmp_path, hosts):
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = 0.5
    pfile = tmp_path / "small.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    before = hosts.rx_bytes()
    out = tmp_path / "run"
    # the script chooses a free domain of its own (below the ephemeral ports)
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    r = subprocess.run(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile", str(pfile),
                        "--out", str(out), "--controller", "l1", "--handling", "mrs",
                        "--hosts", hosts.names, "--no-plots"],
                       capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "agrees with the live summary" in r.stdout
    plant_log = (out / "logs" / "plant.log").read_text()
    # the plant's start barrier saw every node the graph's description says it waits for,
    # across the link
    from csad_bringup.pipeline import describe
    want = sorted(f"/csad/{n}" for n in describe(str(pfile), law="l1", handling="mrs")
                  .wait_ready())
    assert f"graph ready: {', '.join(want)}" in plant_log, plant_log[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"]
    # the same run offline: the split graph lost nothing and reordered nothing
    t = twin.run(str(pfile), law="l1", handling="mrs", log=False)
    assert t.completed
    for k in ("iae", "iaew", "iadc"):
        assert s["metrics"]["total"][k] == pytest.approx(t.metrics["total"][k], rel=1e-6)
    # every pose crossed the link to the vessel (about 23000 poses of ~100 bytes with headers),
    # every force crossed back
    after = hosts.rx_bytes()
    assert after[hosts.vessel] - before[hosts.vessel] > 5_000_000
    assert after[hosts.shore] - before[hosts.shore] > 5_000_000
