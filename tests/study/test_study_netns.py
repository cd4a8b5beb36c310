"""A study across two hosts: the scheduler and the client on the "shore" namespace, the worker
on the "vessel" namespace of scripts/netns.sh, joined by a veth pair: every run crosses the
link, and the numbers are those of a serial run. The two hosts are ``rosutil.two_hosts`` (the
one helper of the system tests' ``hosts`` fixture)."""
import os
import subprocess

import pytest
from rosutil import SHORE_IP, VESSEL_IP, netns_unavailable, two_hosts
from study_helpers import Cluster, by_key, small_study, study_cmd

pytestmark = [pytest.mark.system, pytest.mark.skipif(
    netns_unavailable() is not None, reason=str(netns_unavailable()))]


def test_a_worker_on_another_host(tmp_path, pinned_env):
    study = small_study(tmp_path / "s.yaml", values=(20.0, 60.0), seeds=(1, 2), max_time_s=30.0,
                        name="hosts")
    out = tmp_path / "out"
    with two_hosts(f"s{os.getpid() % 100000}") as hosts:
        cluster = Cluster(tmp_path, pinned_env, host=SHORE_IP)
        try:
            addr = cluster.scheduler(netns=hosts.shore)
            cluster.worker("vessel", host=VESSEL_IP, netns=hosts.vessel)
            r = subprocess.run(["ip", "netns", "exec", hosts.shore,
                                *study_cmd(study, out, "--scheduler", addr)],
                               env=pinned_env, capture_output=True, text=True, timeout=300)
            assert r.returncode == 0, r.stdout + r.stderr + cluster.log("vessel.log")
            rx = hosts.rx_bytes()
        finally:
            cluster.close()
    from csad_bringup.study_table import read_rows
    rows = read_rows(out / "results.csv")
    assert len(rows) == 2 * 2 + 2
    assert all(x["worker"].startswith(f"tcp://{VESSEL_IP}:") for x in rows)
    # bytes received on each side of the link
    assert sorted(rx) == sorted((hosts.shore, hosts.vessel))
    assert all(b > 10000 for b in rx.values()), rx
    r = subprocess.run(study_cmd(study, tmp_path / "serial", "--serial"), env=pinned_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert by_key(out / "results.csv") == by_key(tmp_path / "serial" / "results.csv")
