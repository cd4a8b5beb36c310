"""The per-test watchdog of tests/conftest.py (CSAD_TEST_WATCHDOG_S): a test that hangs ends
its pytest process with a non-zero code, its name and every thread's stack printed (even when
a thread holds the GIL), its child processes killed; tests that each finish in time pass.
Each case is a pytest subprocess on a tiny test file with tests/conftest.py as a plugin."""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.core

TESTS = Path(__file__).resolve().parents[1]
WATCHDOG_EXIT = 70              # tests/conftest.py WATCHDOG_EXIT


def _pytest(tmp_path, source, watchdog_s, timeout=180):
    (tmp_path / "test_tiny.py").write_text(textwrap.dedent(source))
    env = dict(os.environ, CSAD_TEST_WATCHDOG_S=str(watchdog_s),
               PYTHONPATH=os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]))
    # default capture (fd): the stack must reach the real stderr all the same
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "conftest", "-p",
                           "no:cacheprovider", "-q", "test_tiny.py"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_a_hung_test_is_named_its_stacks_printed_its_children_killed(tmp_path):
    pidfile = tmp_path / "child.pid"
    r = _pytest(tmp_path, f"""
        import subprocess, threading, time
        import pytest
        pytestmark = pytest.mark.core

        def helper_waits_forever(ev):
            ev.wait()

        def test_hangs():
            child = subprocess.Popen(["sleep", "600"], start_new_session=True)
            open({str(pidfile)!r}, "w").write(str(child.pid))
            threading.Thread(target=helper_waits_forever, args=(threading.Event(),),
                             daemon=True).start()
            time.sleep(600)
        """, watchdog_s=2)
    out = r.stdout + r.stderr
    assert r.returncode == WATCHDOG_EXIT, out
    assert "[watchdog] test_tiny.py::test_hangs still running after 2 s" in out, out
    # every thread: the test's own frame and the helper thread's
    assert 'test_tiny.py", line 14 in test_hangs' in out, out   # time.sleep(600)
    assert "in helper_waits_forever" in out, out
    assert "[watchdog] test_tiny.py::test_hangs: hung, process ended" in out, out
    # the kernel's view of each thread, and the native stacks where gdb is installed
    assert "[watchdog] threads (tid name: wchan)" in out, out
    if shutil.which("gdb"):
        assert "[watchdog] native stacks (gdb)" in out and "Thread 1 " in out, out
    pid = int(pidfile.read_text())
    try:
        os.kill(pid, 0)
        alive = open(f"/proc/{pid}/stat").read().split()[2] != "Z"
    except OSError:
        alive = False
    assert not alive, f"the hung test's child {pid} is still running"


def test_a_test_holding_the_gil_is_caught_by_the_backstop(tmp_path):
    """A regular expression backtracking for hours never lets the Python timer run:
    faulthandler's own thread dumps the stacks and exits, WATCHDOG_BACKSTOP_S later."""
    r = _pytest(tmp_path, """
        import re
        import pytest
        pytestmark = pytest.mark.core

        def test_spins_holding_the_gil():
            re.match(r"(a+)+$", "a" * 60 + "b")
        """, watchdog_s=1)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert "Timeout (0:00:31)!" in out, out
    assert "in test_spins_holding_the_gil" in out, out


def test_tests_that_each_finish_in_time_pass(tmp_path):
    """The watchdog is per test: two tests of 1.5 s under a 2.5 s watchdog both pass."""
    r = _pytest(tmp_path, """
        import time
        import pytest
        pytestmark = pytest.mark.core

        def test_one():
            time.sleep(1.5)

        def test_two():
            time.sleep(1.5)
        """, watchdog_s=2.5)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "2 passed" in out and "[watchdog]" not in out, out


def test_a_bad_value_is_refused(tmp_path):
    r = _pytest(tmp_path, """
        import pytest
        pytestmark = pytest.mark.core

        def test_nothing():
            pass
        """, watchdog_s="ten")
    assert r.returncode != 0
    assert "CSAD_TEST_WATCHDOG_S='ten': expected seconds" in r.stdout + r.stderr
