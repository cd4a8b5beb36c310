"""Shared test set-up: every test process gets its own ROS domain and localhost discovery."""
import os
from pathlib import Path

import pytest

os.environ.setdefault("ROS_PYTHON_CHECK_FIELDS", "1")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
# the test suite's domains are 1..69 (run_4corner.sh takes 70..100: scripts/run_helpers.py)
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 69 + 1))
# localhost discovery is not isolation: DDS bound to the loopback interface
if os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST":
    _XML = str(Path(__file__).resolve().parents[1] / "config" / "fastdds" / "loopback.xml")
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", _XML)
    os.environ.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", _XML)


@pytest.fixture
def ros():
    """rclpy initialised for one test (nodes in-process, on the test's own domain)."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()
