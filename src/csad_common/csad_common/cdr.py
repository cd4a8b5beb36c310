"""Fast decoding of the two stamped types replay reads in bulk (PoseStamped, WrenchStamped).

XCDR1 little/big endian, as rmw_fastrtps writes them; any surprise falls back to rclpy's
deserializer (callers catch ``ValueError``)."""
from __future__ import annotations

import struct


def _header(data: bytes):
    if len(data) < 16:
        raise ValueError("CDR message too short")
    end = "<" if data[1] == 1 else ">"
    sec, nsec, slen = struct.unpack_from(end + "iII", data, 4)
    off = 16 + slen
    # doubles align to 8 relative to the start of the payload (after the 4-byte header)
    off = 4 + ((off - 4 + 7) // 8) * 8
    return end, sec, nsec, off


def pose_stamped(data: bytes):
    """(sec, nanosec, x, y, z, qx, qy, qz, qw) of a serialized geometry_msgs/PoseStamped."""
    end, sec, nsec, off = _header(data)
    if len(data) < off + 56:
        raise ValueError("CDR PoseStamped too short")
    return (sec, nsec) + struct.unpack_from(end + "7d", data, off)


def wrench_stamped(data: bytes):
    """(sec, nanosec, fx, fy, fz, tx, ty, tz) of a serialized geometry_msgs/WrenchStamped."""
    end, sec, nsec, off = _header(data)
    if len(data) < off + 48:
        raise ValueError("CDR WrenchStamped too short")
    return (sec, nsec) + struct.unpack_from(end + "6d", data, off)
