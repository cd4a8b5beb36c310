"""The real-time start (issue 15): ``run()`` publishes the first sample only after the start
barrier (an answerer on the force topic, the ready nodes, the plant's own links matched), so no
sample is published into a graph that cannot answer it yet and the process's executor and policy
are in place before the first one."""
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter

from csad_common.msgs import stamp_to_ns, wrench_msg
from csad_common.qos import REALTIME_INPUT
from rosutil import executor_of

pytestmark = pytest.mark.ros


def test_the_real_time_plant_waits_for_the_answerer_before_its_first_sample(ros):
    from csad_plant.node import PlantNode
    plant = PlantNode(parameter_overrides=[
        Parameter("node.mode", value="realtime"),
        Parameter("node.startup_timeout_s", value=60.0),
        Parameter("node.start_settle_s", value=0.05)])
    ctl = rclpy.create_node("fake_controller")
    poses = []
    ctl.create_subscription(PoseStamped, "qualisys/pose", poses.append, REALTIME_INPUT)
    ex = executor_of(plant, ctl)
    code = []
    th = threading.Thread(target=lambda: code.append(plant.run(ex)), daemon=True)
    th.start()
    try:
        time.sleep(1.0)                        # a second with a reader but no answerer
        assert plant.counts["samples"] == 0 and plant.loop is None
        pub = ctl.create_publisher(WrenchStamped, "control/tau", REALTIME_INPUT)
        t_answerer = ctl.get_clock().now().nanoseconds
        deadline = time.monotonic() + 30.0
        while plant.counts["samples"] < 20 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert plant.counts["samples"] >= 20 and plant.loop is not None
        assert poses, "no pose reached the reader"
        assert stamp_to_ns(poses[0].header.stamp) > t_answerer
        pub.publish(wrench_msg((1.0, 0.0, 0.0), poses[-1].header.stamp))
    finally:
        plant.stopped = True                   # run() returns; the loop publishes no more
        th.join(10.0)
        ex.shutdown()
        plant.destroy_node()
        ctl.destroy_node()
    assert not th.is_alive() and code == [1]
