"""A study across two hosts: the scheduler and the client on the "shore" namespace, the worker
on the "vessel" namespace of scripts/netns.sh, joined by a veth pair: every run crosses the
link, and the numbers are those of a serial run."""
import os
import shutil
import subprocess

import pytest
from study_helpers import ROOT, Cluster, by_key, small_study, study_cmd

pytestmark = [pytest.mark.system, pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None,
    reason="network namespaces need root and iproute2 (scripts/netns.sh)")]


def netns(*args):
    return subprocess.run(["bash", str(ROOT / "scripts/netns.sh"), *args], capture_output=True,
                          text=True, timeout=60)


def test_a_worker_on_another_host(tmp_path, pinned_env):
    prefix = f"s{os.getpid() % 100000}"
    study = small_study(tmp_path / "s.yaml", values=(20.0, 60.0), seeds=(1, 2), max_time_s=30.0,
                        name="hosts")
    netns("down", prefix)
    cluster = Cluster(tmp_path, pinned_env, host="10.231.0.1")
    try:
        r = netns("up", prefix)
        assert r.returncode == 0, r.stderr
        shore, vessel = r.stdout.strip().split(",")
        addr = cluster.scheduler(netns=shore)
        cluster.worker("vessel", host="10.231.0.2", netns=vessel)
        out = tmp_path / "out"
        r = subprocess.run(["ip", "netns", "exec", shore,
                            *study_cmd(study, out, "--scheduler", addr)],
                           env=pinned_env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr + cluster.log("vessel.log")
        stats = netns("stats", prefix).stdout.split()
    finally:
        cluster.close()
        netns("down", prefix)
    from csad_bringup.study_table import read_rows
    rows = read_rows(out / "results.csv")
    assert len(rows) == 2 * 2 + 2
    assert all(x["worker"].startswith("tcp://10.231.0.2:") for x in rows)
    assert int(stats[1]) > 10000 and int(stats[4]) > 10000      # bytes received on each side
    r = subprocess.run(study_cmd(study, tmp_path / "serial", "--serial"), env=pinned_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert by_key(out / "results.csv") == by_key(tmp_path / "serial" / "results.csv")
