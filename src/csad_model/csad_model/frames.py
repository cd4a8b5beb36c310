"""The frames: R(psi) between body (base_link_frd) and NED (map_ned), and heading <->
quaternion for messages (a pure rotation about z).

R(psi) exists here (scalar, :func:`body_to_ned` / :func:`ned_to_body`) and in
``csad_model.model.rot`` (the 3x3 matrix). The one other place that writes it out is the RK4
hot path (``csad_model.integrate.rk4_step``, inlined for speed; a test holds it equal to
:func:`body_to_ned` bit for bit).

The nodes and the offline twin both pass every heading through these, so the twin sees the same
floating-point values as the DDS graph.
"""
import math

from csad_model.model import ssa


def body_to_ned(psi: float, u: float, v: float) -> tuple[float, float]:
    """(x_dot, y_dot) = R(psi)[:2, :2] (u, v), eq. (2.1)/(2.3): a body-frame planar vector in NED."""
    c, s = math.cos(psi), math.sin(psi)
    return c * u - s * v, s * u + c * v


def ned_to_body(psi: float, x: float, y: float) -> tuple[float, float]:
    """R(psi)^T (x, y): a NED planar vector in the body frame (the transpose of eq. (2.3))."""
    c, s = math.cos(psi), math.sin(psi)
    return c * x + s * y, -s * x + c * y


def pose_error_body(eta_ned, eta_ref_ned) -> tuple[float, float, float]:
    """z1 = R(psi)^T (eta - eta_ref) with the heading error wrapped (eq. 2.35; ERRATA: the
    paper's (29) prints R). The control laws' error and the metrics' scaled error (2.87) both
    start from it."""
    psi = eta_ned[2]
    ex, ey = ned_to_body(psi, eta_ned[0] - eta_ref_ned[0], eta_ned[1] - eta_ref_ned[1])
    return ex, ey, ssa(psi - eta_ref_ned[2])


def yaw_to_quat(psi: float):
    """(x, y, z, w) of a rotation psi (rad) about z."""
    return (0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi))


def quat_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Heading (rad, [-pi, pi]) of a quaternion (the z rotation of a general one)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def roundtrip(psi: float) -> float:
    """What a heading becomes after a trip through a message.

    quat_to_yaw(*yaw_to_quat(psi)) written out with x = y = 0.0, operation for operation (the
    same floating-point result, signed zeros included; a test holds the two together).
    """
    z, w = math.sin(0.5 * psi), math.cos(0.5 * psi)
    return math.atan2(2.0 * (w * z + 0.0), 1.0 - 2.0 * (0.0 + z * z))

