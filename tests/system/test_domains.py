"""Issue 10 item 13: a run's ROS domain keeps its Fast DDS ports below the ephemeral range, apart
from the test suite's domains, and a second graph on a domain is refused before it starts."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import run_helpers  # noqa: E402


@pytest.mark.core
def test_the_run_domains_keep_their_ports_below_the_ephemeral_range():
    r = subprocess.run([sys.executable, str(ROOT / "scripts/run_helpers.py"), "domains"],
                       capture_output=True, text=True, timeout=30)
    lo, hi = map(int, r.stdout.split())
    eph = run_helpers.ephemeral_low()
    assert lo == run_helpers.TEST_DOMAIN_MAX + 1 and lo <= hi
    assert 7400 + 250 * hi + 249 < eph              # the highest port of the highest domain
    assert 7400 + 250 * (hi + 1) + 249 >= eph or hi == 232
    # the test suite's own domains (tests/conftest.py claims one of 1..TEST_DOMAIN_MAX) stay
    # below the range and below the script's
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= run_helpers.TEST_DOMAIN_MAX
    conftest = (ROOT / "tests/conftest.py").read_text()
    assert re.search(rf"^TEST_DOMAIN_MAX = {run_helpers.TEST_DOMAIN_MAX}\b", conftest, re.M)
    assert run_helpers.max_domain(32768) == 100 and run_helpers.max_domain(7650) == 0


@pytest.mark.system
def test_a_second_graph_on_the_same_domain_is_refused(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rosgraph_msgs.msg import Clock
    from csad_common.qos import CLOCK
    domain = None
    for k in range(10):                  # a domain nobody else uses now
        d = run_helpers.TEST_DOMAIN_MAX + 1 + (os.getpid() + k) % 25
        if subprocess.run([sys.executable, str(ROOT / "scripts/run_helpers.py"), "domain-free",
                           str(d), "1.0"], capture_output=True, timeout=60).returncode == 0:
            domain = d
            break
    assert domain is not None
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        other = rclpy.create_node("plant", namespace="/csad", context=ctx)
        other.create_publisher(Clock, "/clock", CLOCK)
        time.sleep(0.5)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        r = subprocess.run(["bash", str(ROOT / "scripts/run_4corner.sh"), "--out",
                            str(tmp_path / "run")], capture_output=True, text=True, timeout=120,
                           env=env)
        assert r.returncode == 2, r.stdout + r.stderr
        assert (f"run_4corner: domain {domain} (ROS_DOMAIN_ID) is in use by another graph: "
                "a plant (/csad/plant); 1 /clock publisher(s)") in r.stderr
        assert not (tmp_path / "run").exists()           # nothing started
        # without ROS_DOMAIN_ID the script takes a free domain: the helper says this one is not
        r = subprocess.run([sys.executable, str(ROOT / "scripts/run_helpers.py"),
                            "domain-free", str(domain), "6.0"], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 1 and "a plant (/csad/plant)" in r.stdout
        other.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    r = subprocess.run([sys.executable, str(ROOT / "scripts/run_helpers.py"), "domain-free",
                        str(domain), "1.0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout
