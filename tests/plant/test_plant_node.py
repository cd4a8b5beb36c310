"""The plant node's lockstep handshake, in-process with real rclpy: a late answer, a slow
subscriber, refused commands."""
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter

from csad_common.msgs import stamp_to_ns, wrench_msg
from csad_common.qos import DATA
from csad_common.spin import make_executor

pytestmark = pytest.mark.ros


def test_handshake_survives_a_late_answer_and_a_slow_subscriber(ros):
    from csad_plant.node import PlantNode
    plant = PlantNode(namespace="/csad", parameter_overrides=[
        Parameter("node.lockstep_timeout_s", value=0.3),
        Parameter("mocap.capture_rate_hz", value=100.0)])
    ctl = rclpy.create_node("fake_controller", namespace="/csad")
    pub = ctl.create_publisher(WrenchStamped, "control/tau", DATA)
    held = {}
    seen = []

    def answer(msg):
        ns = stamp_to_ns(msg.header.stamp)
        seen.append(ns)
        if len(seen) == 20:              # sample 19: no answer in time ...
            held["late"] = msg.header.stamp
            return
        if "late" in held and len(seen) == 21:
            pub.publish(wrench_msg((9.0, 0.0, 0.0), held.pop("late")))   # ... it comes late
        pub.publish(wrench_msg((float("nan"), 0.0, 0.0), msg.header.stamp)) \
            if len(seen) == 30 else None
        pub.publish(wrench_msg((1.0, 0.0, 0.0), msg.header.stamp))
    ctl.create_subscription(PoseStamped, "qualisys/pose", answer, DATA)
    slow = rclpy.create_node("slow_subscriber", namespace="/csad")
    slow.create_subscription(Odometry, "state/truth", lambda m: time.sleep(0.005), DATA)
    ex = make_executor()
    for n in (plant, ctl, slow):
        ex.add_node(n)
    plant._wait_for_graph(ex)
    for _ in range(60):
        plant.lockstep_step(ex)
    c = plant.counts
    assert c["samples"] == 60
    assert c["timeouts"] == 1 and c["late_answers"] == 1
    assert c["answers"] == 59 and c["refused_nonfinite"] == 1
    assert seen == [k * 10_000_000 for k in range(60)]     # every sample, in order, none skipped
    assert plant.plant.tau_cmd == (1.0, 0.0, 0.0)          # the late 9 N was not applied later
    for n in (plant, ctl, slow):
        n.destroy_node()
