"""Issue 10 item 14: with LOCALHOST discovery nothing outside the loopback interface reaches a
node. A participant on another host (a network namespace joined by a veth pair, UDP only: no
shared memory, as between two machines) names the victim's address in ROS_STATIC_PEERS and
publishes poses. With Fast DDS's built-in transports (sockets on 0.0.0.0) the poses arrive; with
config/fastdds/loopback.xml (what scripts/run_4corner.sh, scripts/test.sh and tests/conftest.py
use) none does."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rosutil import SHORE_IP

ROOT = Path(__file__).resolve().parents[2]
XML = ROOT / "config" / "fastdds" / "loopback.xml"

VICTIM = r"""
import sys, time, rclpy
from geometry_msgs.msg import PoseStamped
from csad_common.qos import DATA
rclpy.init()
n = rclpy.create_node("estimator", namespace="/csad")
got = []
n.create_subscription(PoseStamped, "qualisys/pose", got.append, DATA)
print("up", flush=True)
t_end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < t_end:
    rclpy.spin_once(n, timeout_sec=0.05)
print("received", len(got), flush=True)
"""

ATTACKER = r"""
import sys, time, rclpy
from geometry_msgs.msg import PoseStamped
from csad_common.qos import DATA
rclpy.init()
n = rclpy.create_node("intruder")
pub = n.create_publisher(PoseStamped, "/csad/qualisys/pose", DATA)
matched = 0
t_end = time.monotonic() + float(sys.argv[1])
k = 0
while time.monotonic() < t_end:
    m = PoseStamped()
    m.header.frame_id = "world"
    m.pose.position.x = 7.0
    m.pose.orientation.w = 1.0
    pub.publish(m)
    k += 1
    matched = max(matched, pub.get_subscription_count())
    time.sleep(0.01)
print("sent", k, "matched", matched, flush=True)
"""


def _attack(shore, vessel, victim_env):
    domain = os.environ["ROS_DOMAIN_ID"]
    base = {k: v for k, v in os.environ.items()
            if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE",
                         "ROS_STATIC_PEERS", "FASTDDS_BUILTIN_TRANSPORTS")}
    venv = dict(base, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                **victim_env)
    victim = subprocess.Popen(["ip", "netns", "exec", shore, sys.executable, "-c", VICTIM,
                               "14"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=venv)
    try:
        assert victim.stdout.readline().strip() == "up", victim.stderr.read()
        # another host: its own address, the victim's in ROS_STATIC_PEERS, UDP only
        aenv = dict(base, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                    ROS_STATIC_PEERS=SHORE_IP, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        a = subprocess.run(["ip", "netns", "exec", vessel, sys.executable, "-c", ATTACKER,
                            "8"], capture_output=True, text=True, env=aenv, timeout=120)
        assert a.returncode == 0, a.stderr
        out, err = victim.communicate(timeout=60)
    finally:
        if victim.poll() is None:
            victim.kill()
    received = int(out.split("received")[1].split()[0])
    matched = int(a.stdout.split("matched")[1].split()[0])
    return received, matched


@pytest.mark.system
def test_a_remote_static_peer_cannot_inject_poses_with_the_loopback_profile(hosts):
    shore, vessel = hosts.shore, hosts.vessel
    # the built-in transports: the injection of the issue (the test can see it)
    received, matched = _attack(shore, vessel, {})
    assert matched >= 1 and received > 100, (received, matched)
    # the project's profile: nothing from outside the loopback interface
    received, matched = _attack(shore, vessel, {"FASTRTPS_DEFAULT_PROFILES_FILE": str(XML),
                                                "FASTDDS_DEFAULT_PROFILES_FILE": str(XML)})
    assert received == 0 and matched == 0, (received, matched)


@pytest.mark.core
def test_the_scripts_and_the_tests_use_the_loopback_profile():
    assert os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(XML)
    for f in ("scripts/run_4corner.sh", "scripts/test.sh"):
        assert "config/fastdds/loopback.xml" in (ROOT / f).read_text()
