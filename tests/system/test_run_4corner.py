"""The main command, as a user runs it: every node through `ros2 run`, in separate processes."""
import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.system


def test_run_4corner_through_ros2_run(tmp_path):
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = 0.5
    pfile = tmp_path / "small.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    out = tmp_path / "run"
    # the script chooses a free domain of its own (below the ephemeral ports)
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    r = subprocess.run(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile", str(pfile),
                        "--out", str(out), "--controller", "l1", "--handling", "mrs"],
                       capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] and len(s["leg_switch_s"]) == 4
    assert "agrees with the live summary" in r.stdout          # the bag reproduces the run
    for f in ("path.png", "errors.png", "metrics.png", "inputs.png", "metrics.csv"):
        assert (out / f).stat().st_size > 1000
    assert (out / "bag" / "metadata.yaml").is_file()
    assert "| target (estimated pose) |" in r.stdout


def test_run_4corner_refuses_an_unknown_controller(tmp_path):
    r = subprocess.run(["bash", str(ROOT / "scripts/run_4corner.sh"), "--controller", "l2"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "unknown controller 'l2'; expected one of npnv, nplv, l1, ii" in r.stderr
