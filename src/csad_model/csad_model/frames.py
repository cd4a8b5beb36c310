"""Heading <-> quaternion for messages (a pure rotation about z of map_ned / base_link_frd).

The nodes and the offline twin both pass every heading through these, so the twin sees the same
floating-point values as the DDS graph.
"""
import math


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


def ns_to_s(ns: int) -> float:
    """Seconds from integer nanoseconds, exactly as a message stamp (sec, nanosec) converts."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return sec + nsec * 1e-9
