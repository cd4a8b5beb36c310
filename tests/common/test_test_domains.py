"""tests/conftest.py gives each test process a ROS domain of its own: two processes that start
at the same time (two people's test runs on one host) lock different domains."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.core

TESTS = Path(__file__).resolve().parents[1]
CLAIM = f"""
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("csad_tests_conftest", {str(TESTS / "conftest.py")!r})
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
import os
print(os.environ["ROS_DOMAIN_ID"], mod._domain_lock is not None, flush=True)
sys.stdin.read()          # hold the lock until the test lets go
"""


def _start(env):
    return subprocess.Popen([sys.executable, "-c", CLAIM], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_processes_lock_two_domains_and_the_callers_choice_stands(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    env["CSAD_DOMAIN_LOCKS"] = str(tmp_path)
    # this test holds every domain but 7 and 50: the two processes must take those two
    import fcntl
    held = []
    for d in range(1, 70):
        if d not in (7, 50):
            fh = open(tmp_path / f"{d}.lock", "w")
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(fh)
    procs = [_start(env)]
    try:
        got = [procs[0].stdout.readline().split()]
        procs.append(_start(env))
        got.append(procs[1].stdout.readline().split())
    finally:
        for p in procs:
            p.communicate("", timeout=30)
        for fh in held:
            fh.close()
    assert all(g[1] == "True" for g in got), got
    assert {int(g[0]) for g in got} == {7, 50}, got
    # a domain the caller set is used as it is, and nothing is locked for it
    p = _start(dict(env, ROS_DOMAIN_ID="42"))
    out, _ = p.communicate("", timeout=30)
    assert out.split() == ["42", "False"]
