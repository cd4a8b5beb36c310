"""`ros2 run csad_thrusters allocator` as a user starts it, with the remap onto the lab's
driver namespace for one thruster and a method chosen on the command line."""
import signal
import subprocess
import time

import pytest
from rosutil import spin_until as _spin

pytestmark = pytest.mark.system


def test_ros2_run_allocator_with_lab_remap(ros):
    import rclpy
    from geometry_msgs.msg import Wrench, WrenchStamped

    from csad_common.msgs import wrench_msg, wrench_to_tau
    from csad_common.qos import DATA
    from csad_common.spin import make_executor
    from csad_thrusters.config import NAMES

    p = subprocess.Popen(
        ["ros2", "run", "csad_thrusters", "allocator", "--ros-args", "-r", "__ns:=/csad",
         "-p", "method:=qp",
         "-r", "thruster/bow_center/command:=/drillship/thruster/bow_center/command"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        io = rclpy.create_node("io_run", namespace="/csad")
        pub = io.create_publisher(WrenchStamped, "control/tau", DATA)
        got = {n: [] for n in NAMES}
        topics = {n: f"/csad/thruster/{n}/command" for n in NAMES}
        topics["bow_center"] = "/drillship/thruster/bow_center/command"
        for n, t in topics.items():
            io.create_subscription(Wrench, t, lambda m, n=n: got[n].append(m), DATA)
        att = []
        io.create_subscription(WrenchStamped, "control/tau_attained", att.append, DATA)
        ex = make_executor()
        ex.add_node(io)

        def spin_until(cond, timeout=30.0):
            return _spin(ex, cond, timeout, step_s=0.05)

        assert spin_until(lambda: pub.get_subscription_count() > 0 and all(
            io.count_publishers(t) > 0 for t in topics.values())), "allocator did not come up"
        time.sleep(0.5)                                   # let every link match
        pub.publish(wrench_msg((0.4, -0.2, 0.1), io.get_clock().now().to_msg()))
        assert spin_until(lambda: att and all(got[n] for n in NAMES))
        assert wrench_to_tau(att[-1]) == pytest.approx((0.4, -0.2, 0.1), abs=1e-4)
        io.destroy_node()
    finally:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    assert p.returncode in (0, -signal.SIGTERM, 128 + signal.SIGTERM)
