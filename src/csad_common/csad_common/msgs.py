"""Message conversion (contract in docs/CONTRACT.md): stamps, poses, odometry, wrenches, targets.

Frames: world ``map_ned``, body ``base_link_frd``. Headings travel as quaternions about z.
"""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from csad_model.frames import quat_to_yaw, yaw_to_quat
from csad_model.timebase import join_ns, ns_to_s, s_to_ns, split_ns

WORLD = "map_ned"
BODY = "base_link_frd"
#: Pose variance at or above this in an estimate means "lost" (documented in the contract).
LOST_VARIANCE = 1.0e4


def s_to_stamp(t_s: float) -> Time:
    return ns_to_stamp(s_to_ns(t_s))


def ns_to_stamp(ns: int) -> Time:
    sec, nsec = split_ns(ns)
    return Time(sec=sec, nanosec=nsec)


def stamp_to_ns(stamp) -> int:
    return join_ns(stamp.sec, stamp.nanosec)


def stamp_to_s(stamp) -> float:
    return ns_to_s(stamp_to_ns(stamp))


def pose_msg(eta_ned, stamp) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp = stamp
    m.header.frame_id = WORLD
    m.pose.position.x = float(eta_ned[0])
    m.pose.position.y = float(eta_ned[1])
    m.pose.position.z = 0.0
    q = yaw_to_quat(float(eta_ned[2]))
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = q
    return m


def pose_to_eta(pose) -> tuple:
    o = pose.orientation
    return (pose.position.x, pose.position.y, quat_to_yaw(o.x, o.y, o.z, o.w))


def odom_msg(eta_ned, nu_body, stamp, pose_variance=(0.0, 0.0, 0.0),
             twist_variance=(0.0, 0.0, 0.0)) -> Odometry:
    m = Odometry()
    m.header.stamp = stamp
    m.header.frame_id = WORLD
    m.child_frame_id = BODY
    m.pose.pose = pose_msg(eta_ned, stamp).pose
    m.twist.twist.linear.x = float(nu_body[0])
    m.twist.twist.linear.y = float(nu_body[1])
    m.twist.twist.angular.z = float(nu_body[2])
    pc = [0.0] * 36
    tc = [0.0] * 36
    for i, j in ((0, 0), (1, 7), (2, 35)):
        pc[j] = float(pose_variance[i])
        tc[j] = float(twist_variance[i])
    m.pose.covariance = pc
    m.twist.covariance = tc
    return m


def odom_to_state(m: Odometry):
    """(eta_ned, nu_body, pose x-variance)."""
    t = m.twist.twist
    return (pose_to_eta(m.pose.pose), (t.linear.x, t.linear.y, t.angular.z),
            m.pose.covariance[0])


def wrench_msg(tau_body, stamp) -> WrenchStamped:
    m = WrenchStamped()
    m.header.stamp = stamp
    m.header.frame_id = BODY
    m.wrench.force.x = float(tau_body[0])
    m.wrench.force.y = float(tau_body[1])
    m.wrench.torque.z = float(tau_body[2])
    return m


def wrench_to_tau(m: WrenchStamped) -> tuple:
    w = m.wrench
    return (w.force.x, w.force.y, w.torque.z)


def target_msg(eta, deta, ddeta, stamp, label: str = "") -> MultiDOFJointTrajectory:
    """eta_t and its two derivatives as a one-point MultiDOFJointTrajectory in map_ned.

    ``joint_names[0]`` carries the leg as ``leg:<k>`` (``leg:<k>:done`` once complete)."""
    m = MultiDOFJointTrajectory()
    m.header.stamp = stamp
    m.header.frame_id = WORLD
    m.joint_names = [label or "csad"]
    p = MultiDOFJointTrajectoryPoint()
    tr = Transform()
    tr.translation.x, tr.translation.y = float(eta[0]), float(eta[1])
    q = yaw_to_quat(float(eta[2]))
    tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w = q
    vel, acc = Twist(), Twist()
    vel.linear.x, vel.linear.y, vel.angular.z = (float(x) for x in deta)
    acc.linear.x, acc.linear.y, acc.angular.z = (float(x) for x in ddeta)
    p.transforms, p.velocities, p.accelerations = [tr], [vel], [acc]
    m.points = [p]
    return m


def leg_label(label: str) -> tuple[int, bool]:
    """(leg, done) of a target's ``joint_names[0]``: ``leg:<k>`` or ``leg:<k>:done``
    (docs/CONTRACT.md); anything else is leg 0, not done."""
    leg, done = 0, False
    if label.startswith("leg:"):
        parts = label.split(":")
        try:
            leg = int(parts[1])
        except (IndexError, ValueError):
            leg = 0
        done = len(parts) > 2 and parts[2] == "done"
    return leg, done


def target_from_msg(m: MultiDOFJointTrajectory):
    """(eta, deta, ddeta, leg, done) from a target message."""
    p = m.points[0]
    tr = p.transforms[0]
    r = tr.rotation
    eta = (tr.translation.x, tr.translation.y, quat_to_yaw(r.x, r.y, r.z, r.w))
    v = p.velocities[0] if p.velocities else Twist()
    a = p.accelerations[0] if p.accelerations else Twist()
    leg, done = leg_label(m.joint_names[0] if m.joint_names else "")
    return (eta, (v.linear.x, v.linear.y, v.angular.z), (a.linear.x, a.linear.y, a.angular.z),
            leg, done)


def finite(*values) -> bool:
    return all(math.isfinite(float(x)) for v in values for x in v)
