"""Raw subscriptions and pre-serialized publications for the per-step topics.

A node subscribes its per-step inputs with ``raw=True`` (the executor hands the callback the
CDR bytes, rclpy builds no message object) and decodes them here into plain tuples
(:mod:`csad_common.cdr`): the numbers rclpy's ``deserialize_message`` gives, bit for bit, in a
few microseconds instead of 17-40. Every decoder also takes a message object (a test that calls
a callback directly, or the fallback below) and gives the same tuple, so a callback has one code
path for both.

Fallback and refusal: a message in an encapsulation the fast reader does not read (not XCDR1)
is deserialized by rclpy and converted; a message neither can read raises
:class:`csad_common.cdr.CdrError` (a ``ValueError``), which the node counts and reports on
/diagnostics with its other refusals.

Publishing: ``Publisher.publish`` in rclpy (Jazzy) takes ``bytes`` as well as a message and
then writes them as they are (``publish_raw``: no message object is built or converted, and
``ROS_PYTHON_CHECK_FIELDS`` checks nothing then -- the encoders below check the shapes and
refuse what cannot be encoded with ``ValueError``). The builders (``pose_cdr``, ``odom_cdr``,
``wrench_cdr``, ``target_cdr``, ``multiarray_cdr``) mirror ``csad_common.msgs``' ``pose_msg``,
``odom_msg``, ``wrench_msg``, ``target_msg`` field for field and return a :class:`Serialized`: the CDR bytes, which also read
like the message (``m.header.stamp``, ``m.wrench.force.x``: the first such read deserializes the
bytes once with rclpy), so code that inspects what a node publishes sees the message it sent.
"""
from __future__ import annotations

from rclpy.serialization import deserialize_message

from csad_model.frames import quat_to_yaw, yaw_to_quat

from . import cdr
from .cdr import CdrError
from .msgs import BODY, WORLD, leg_label

_RAW = (bytes, bytearray, memoryview)
__all__ = ["CdrError", "Serialized", "pose_stamped", "wrench_stamped", "odometry",
           "trajectory", "joint_state", "pose_cdr", "odom_cdr", "wrench_cdr", "target_cdr",
           "multiarray_cdr"]


def _types():
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    return {"pose": PoseStamped, "wrench": WrenchStamped, "odom": Odometry,
            "joints": JointState, "multiarray": Float64MultiArray,
            "trajectory": MultiDOFJointTrajectory}


_T = _types()


# ----------------------------------------------------------------- message object -> tuple
def _v3(v):
    return (float(v.x), float(v.y), float(v.z))


def _q(q):
    return (float(q.x), float(q.y), float(q.z), float(q.w))


def _twist(t):
    return _v3(t.linear) + _v3(t.angular)


def _pose_from_msg(m) -> cdr.PoseStampedFields:
    h = m.header
    return cdr.PoseStampedFields(h.stamp.sec, h.stamp.nanosec, h.frame_id,
                                 _v3(m.pose.position), _q(m.pose.orientation))


def _wrench_from_msg(m) -> cdr.WrenchStampedFields:
    h = m.header
    return cdr.WrenchStampedFields(h.stamp.sec, h.stamp.nanosec, h.frame_id,
                                   _v3(m.wrench.force), _v3(m.wrench.torque))


def _odom_from_msg(m) -> cdr.OdometryFields:
    h = m.header
    p = m.pose.pose
    return cdr.OdometryFields(h.stamp.sec, h.stamp.nanosec, h.frame_id, m.child_frame_id,
                              _v3(p.position) + _q(p.orientation),
                              tuple(float(x) for x in m.pose.covariance),
                              _twist(m.twist.twist), tuple(float(x) for x in m.twist.covariance))


def _trajectory_from_msg(m) -> cdr.TrajectoryFields:
    h = m.header
    pts = tuple(cdr.TrajectoryPointFields(
        tuple(_v3(t.translation) + _q(t.rotation) for t in p.transforms),
        tuple(_twist(v) for v in p.velocities), tuple(_twist(a) for a in p.accelerations),
        (p.time_from_start.sec, p.time_from_start.nanosec)) for p in m.points)
    return cdr.TrajectoryFields(h.stamp.sec, h.stamp.nanosec, h.frame_id,
                                tuple(m.joint_names), pts)


def _joints_from_msg(m) -> cdr.JointStateFields:
    h = m.header
    return cdr.JointStateFields(h.stamp.sec, h.stamp.nanosec, h.frame_id, tuple(m.name),
                                tuple(float(x) for x in m.position),
                                tuple(float(x) for x in m.velocity),
                                tuple(float(x) for x in m.effort))


def _decoder(fast, msg_type, from_msg, doc):
    def decode(m):
        if isinstance(m, _RAW):
            if isinstance(m, memoryview):
                m = bytes(m)
            try:
                return fast(m)
            except cdr.Unsupported:
                try:
                    obj = deserialize_message(bytes(m), msg_type)
                except Exception as exc:  # noqa: BLE001 - rclpy raises several kinds
                    raise CdrError(f"{msg_type.__name__} undecodable (neither XCDR1 nor "
                                   f"readable by rclpy: {exc})") from None
                return from_msg(obj)
        if isinstance(m, msg_type):
            return from_msg(m)
        raise CdrError(f"a {msg_type.__name__} or its CDR bytes expected, not "
                       f"{type(m).__name__}")
    decode.__doc__ = doc
    return decode


pose_stamped = _decoder(cdr.pose_stamped_fields, _T["pose"], _pose_from_msg,
                        "PoseStampedFields of CDR bytes or a geometry_msgs/PoseStamped.")
wrench_stamped = _decoder(cdr.wrench_stamped_fields, _T["wrench"], _wrench_from_msg,
                          "WrenchStampedFields of CDR bytes or a geometry_msgs/WrenchStamped.")
odometry = _decoder(cdr.odometry, _T["odom"], _odom_from_msg,
                    "OdometryFields of CDR bytes or a nav_msgs/Odometry.")
trajectory = _decoder(cdr.trajectory, _T["trajectory"], _trajectory_from_msg,
                      "TrajectoryFields of CDR bytes or a MultiDOFJointTrajectory.")
joint_state = _decoder(cdr.joint_state, _T["joints"], _joints_from_msg,
                       "JointStateFields of CDR bytes or a sensor_msgs/JointState.")


# ----------------------------------------------------------------- what the nodes read
def odom_state(f: cdr.OdometryFields):
    """(eta_ned, nu_body, pose x-variance) of decoded Odometry: ``msgs.odom_to_state``."""
    p, t = f.pose, f.twist
    return ((p[0], p[1], _yaw(p[3:7])), (t[0], t[1], t[5]), f.pose_covariance[0])


def _yaw(q):
    return quat_to_yaw(q[0], q[1], q[2], q[3])


_ZERO6 = (0.0,) * 6


def target_state(f: cdr.TrajectoryFields):
    """(eta, deta, ddeta, leg, done) of a decoded target: ``msgs.target_from_msg`` (IndexError
    without a point or a transform, as it)."""
    p = f.points[0]
    tr = p.transforms[0]
    eta = (tr[0], tr[1], _yaw(tr[3:7]))
    v = p.velocities[0] if p.velocities else _ZERO6
    a = p.accelerations[0] if p.accelerations else _ZERO6
    leg, done = leg_label(f.joint_names[0] if f.joint_names else "")
    return eta, (v[0], v[1], v[5]), (a[0], a[1], a[5]), leg, done


# ----------------------------------------------------------------- publishing
class Serialized(bytes):
    """The CDR bytes of one message (what ``Publisher.publish`` sends as they are) that also
    read like the message: an attribute the bytes do not have (``header``, ``wrench``...) is
    the message's, deserialized once by rclpy on first use. ``msg_type`` is the type."""

    msg_type = None

    def __getattr__(self, name):
        if name.startswith("__") or name == "_msg":
            raise AttributeError(name)
        msg = self.__dict__.get("_msg")
        if msg is None:
            msg = self.__dict__["_msg"] = deserialize_message(bytes(self), self.msg_type)
        return getattr(msg, name)

    def to_msg(self):
        """The message these bytes hold (rclpy's deserialization)."""
        self.__getattr__("header" if self.msg_type is not _T["multiarray"] else "layout")
        return self.__dict__["_msg"]


class PoseStampedCdr(Serialized):
    msg_type = _T["pose"]


class OdometryCdr(Serialized):
    msg_type = _T["odom"]


class WrenchStampedCdr(Serialized):
    msg_type = _T["wrench"]


class TrajectoryCdr(Serialized):
    msg_type = _T["trajectory"]


class MultiArrayCdr(Serialized):
    msg_type = _T["multiarray"]


def _cov(variance):
    c = [0.0] * 36
    for i, j in ((0, 0), (1, 7), (2, 35)):
        c[j] = float(variance[i])
    return c


def pose_cdr(eta_ned, sec: int, nanosec: int, quat=None) -> PoseStampedCdr:
    """``msgs.pose_msg(eta_ned, stamp)`` as CDR bytes; ``quat`` (x, y, z, w), when given,
    replaces the orientation (a quaternion fault's raw quaternion)."""
    q = yaw_to_quat(float(eta_ned[2])) if quat is None else tuple(float(v) for v in quat)
    return PoseStampedCdr(cdr.encode_pose_stamped(
        sec, nanosec, WORLD, (float(eta_ned[0]), float(eta_ned[1]), 0.0), q))


def odom_cdr(eta_ned, nu_body, sec: int, nanosec: int, pose_variance=(0.0, 0.0, 0.0),
             twist_variance=(0.0, 0.0, 0.0)) -> OdometryCdr:
    """``msgs.odom_msg`` as CDR bytes (stamp given as sec, nanosec)."""
    q = yaw_to_quat(float(eta_ned[2]))
    return OdometryCdr(cdr.encode_odometry(
        sec, nanosec, WORLD, BODY, (float(eta_ned[0]), float(eta_ned[1]), 0.0, *q),
        _cov(pose_variance), (float(nu_body[0]), float(nu_body[1]), 0.0, 0.0, 0.0,
                              float(nu_body[2])), _cov(twist_variance)))


def wrench_cdr(tau_body, sec: int, nanosec: int) -> WrenchStampedCdr:
    """``msgs.wrench_msg`` as CDR bytes."""
    return WrenchStampedCdr(cdr.encode_wrench_stamped(
        sec, nanosec, BODY, (float(tau_body[0]), float(tau_body[1]), 0.0),
        (0.0, 0.0, float(tau_body[2]))))


def target_cdr(eta, deta, ddeta, sec: int, nanosec: int, label: str = "") -> TrajectoryCdr:
    """``msgs.target_msg`` as CDR bytes."""
    q = yaw_to_quat(float(eta[2]))
    vel = tuple(float(x) for x in deta)
    acc = tuple(float(x) for x in ddeta)
    if len(vel) != 3 or len(acc) != 3:
        raise ValueError("target: deta and ddeta need 3 values each")
    point = (((float(eta[0]), float(eta[1]), 0.0, *q),),
             ((vel[0], vel[1], 0.0, 0.0, 0.0, vel[2]),),
             ((acc[0], acc[1], 0.0, 0.0, 0.0, acc[2]),), (0, 0))
    return TrajectoryCdr(cdr.encode_trajectory(sec, nanosec, WORLD, (label or "csad",),
                                               (point,)))


def multiarray_cdr(labels, values) -> MultiArrayCdr:
    """A Float64MultiArray of ``values`` with one dimension labelled ``",".join(labels)``
    (the metrics topic)."""
    labels = list(labels)
    return MultiArrayCdr(cdr.encode_float64_multiarray(
        ((",".join(labels), len(labels), len(labels)),), 0, [float(x) for x in values]))
