"""Shared test set-up: every test process gets its own ROS domain and localhost discovery."""
import os

import pytest

os.environ.setdefault("ROS_PYTHON_CHECK_FIELDS", "1")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))


@pytest.fixture
def ros():
    """rclpy initialised for one test (nodes in-process, on the test's own domain)."""
    import rclpy
    rclpy.init()
    yield
    rclpy.try_shutdown()
