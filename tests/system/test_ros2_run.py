"""`ros2 run` as a user types it: lookup through the ament index, messages and exit codes of
ros2cli, arguments passed through, signals forwarded."""
import os
import shutil
import signal
import subprocess
import time

import pytest

# ros2 run as a user types it: processes through the ament index
pytestmark = pytest.mark.system


def ros2(*args, **kw):
    return subprocess.run(["ros2", *args], capture_output=True, text=True, timeout=60, **kw)


def test_missing_package_and_executable_like_ros2cli():
    r = ros2("run", "no_such_pkg", "x")
    assert r.returncode == 1 and "Package 'no_such_pkg' not found" in r.stderr
    r = ros2("run", "csad_plant", "no_such_exe")
    assert r.returncode == 1 and "No executable found" in r.stderr


def test_arguments_pass_through_and_exit_code_returned(tmp_path):
    r = ros2("run", "csad_metrics", "evaluate", str(tmp_path / "missing_bag"))
    assert r.returncode == 1 and "does not exist" in r.stderr


def test_prefix_runs_before_the_executable():
    r = ros2("run", "--prefix", "echo PREFIXED", "csad_plant", "plant", "--ros-args", "-p",
             "x:=1")
    assert r.returncode == 0
    out = r.stdout.strip()
    assert out.startswith("PREFIXED ") and out.endswith("lib/csad_plant/plant --ros-args -p x:=1")


@pytest.mark.skipif(shutil.which("ros2") and "scripts/ros2" not in os.path.realpath(
    shutil.which("ros2")), reason="the real ros2cli is installed: its verbs are its own")
def test_other_verbs_say_they_are_not_available():
    r = ros2("topic", "list")
    assert r.returncode == 1 and "not available in this installation" in r.stderr


def test_sigterm_is_forwarded_to_the_node():
    p = subprocess.Popen(["ros2", "run", "csad_guidance", "four_corner"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(3.0)
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("the node did not stop on SIGTERM forwarded by ros2 run")
    assert p.returncode in (0, -signal.SIGTERM, 128 + signal.SIGTERM)


def test_every_package_is_an_ament_package():
    """An invalid package.xml silently makes a plain Python package without an index entry."""
    from ament_index_python.packages import get_package_share_directory
    for pkg in ("csad_model", "csad_common", "csad_plant", "csad_estimator", "csad_control",
                "csad_guidance", "csad_metrics", "csad_bringup"):
        assert os.path.isfile(os.path.join(get_package_share_directory(pkg), "package.xml"))
