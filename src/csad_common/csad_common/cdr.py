"""Fast CDR decoding and encoding of the graph's per-step message types (no rclpy).

What rmw_fastrtps puts on the wire is XCDR1 ("plain CDR"): a 4-byte encapsulation header
(``00 01`` little endian, ``00 00`` big endian, two option bytes), then the fields in order,
each primitive aligned to its size counted from the end of the header; a string is a uint32
length that includes its NUL, then the bytes; a sequence is a uint32 count, then the elements;
an empty sequence of doubles is not aligned. rclpy's ``deserialize_message`` builds a Python
message object field by field (PoseStamped 18 us, Odometry 40 us on this machine); the readers
here take only what the nodes need in one ``struct`` call per block of doubles (1-3 us).

Readers (``pose_stamped_fields``, ``wrench_stamped_fields``, ``odometry``, ``trajectory``,
``joint_state``, ``clock``) take XCDR1 in either byte order and return plain tuples of
Python ints, floats and strings, bit for bit what ``deserialize_message`` gives
(tests/common/test_cdr.py compares them over random messages). They are strict: a truncated,
inconsistent or hostile message (a count larger than the bytes left, a string without its NUL
or with one inside, a string that is not UTF-8) raises :class:`CdrError` (a ``ValueError``),
never returns a wrong number, and the work is bounded by the message's length. Other
encapsulations (XCDR2, parameter lists) raise :class:`Unsupported` (also a ``CdrError``): a
caller that wants them read falls back to rclpy's deserializer (``csad_common.fastsub`` does).
Bytes after the last field are ignored, as rclpy ignores them (a transport may pad).

Writers (``encode_*``) give little-endian XCDR1, the bytes rclpy's ``serialize_message``
gives for the same message (padding bytes zero; rclpy leaves whatever memory held there and
appends its buffer's slack). ``pose_stamped`` and ``wrench_stamped`` keep their old shape
(stamp and numbers, no frame) for replay.
"""
from __future__ import annotations

import struct
from typing import NamedTuple


class CdrError(ValueError):
    """A message this module refuses: truncated, inconsistent, or not decodable."""


class Unsupported(CdrError):
    """An encapsulation other than XCDR1 (the caller may fall back to rclpy's deserializer)."""


class _Codec:
    """The Struct objects of one byte order (compiled once)."""

    def __init__(self, order: str):
        self.order = order
        self.u32 = struct.Struct(order + "I")
        self.hdr = struct.Struct(order + "iII")      # stamp sec, nanosec, frame_id length
        self.stamp = struct.Struct(order + "iI")
        self._d: dict[int, struct.Struct] = {}

    def d(self, n: int) -> struct.Struct:
        s = self._d.get(n)
        if s is None:
            s = self._d[n] = struct.Struct(f"{self.order}{n}d")
        return s


_LE, _BE = _Codec("<"), _Codec(">")


def _begin(data):
    """(codec, length) of an XCDR1 message (bytes or bytearray); refuses anything else."""
    if not isinstance(data, (bytes, bytearray)):
        raise CdrError(f"CDR data must be bytes, not {type(data).__name__}")
    n = len(data)
    if n < 4:
        raise CdrError(f"CDR message of {n} bytes: shorter than its encapsulation header")
    if data[0] != 0 or data[1] > 1:
        raise Unsupported(f"CDR encapsulation {data[0]:02x}{data[1]:02x}: not XCDR1 "
                          "(00 00 big or 00 01 little endian)")
    return (_LE if data[1] == 1 else _BE), n


def _a4(off: int) -> int:
    return off + (-off & 3)


def _a8(off: int) -> int:
    # alignment counts from the end of the 4-byte encapsulation header
    return off + ((4 - off) & 7)


def _string(data, off: int, n: int, c: _Codec):
    """(str, offset after it) of the string whose uint32 length is at ``off`` (4-aligned)."""
    off = _a4(off)
    if off + 4 > n:
        raise CdrError(f"CDR string length at byte {off} beyond the message ({n} bytes)")
    (length,) = c.u32.unpack_from(data, off)
    off += 4
    if length == 0:
        return "", off                  # no NUL at all: an empty string (as Fast CDR reads it)
    end = off + length
    if end > n:
        raise CdrError(f"CDR string of {length} bytes at byte {off} beyond the message "
                       f"({n} bytes)")
    if data[end - 1] != 0:
        raise CdrError(f"CDR string at byte {off} does not end with NUL")
    if data.find(b"\0", off, end - 1) >= 0:
        raise CdrError(f"CDR string at byte {off} holds a NUL inside")
    try:
        return data[off:end - 1].decode("utf-8"), end
    except UnicodeDecodeError as exc:
        raise CdrError(f"CDR string at byte {off} is not UTF-8: {exc.reason}") from None


def _count(data, off: int, n: int, c: _Codec, min_size: int, what: str):
    """(count, offset after it) of a sequence whose elements take at least ``min_size`` bytes
    each: a count the bytes left cannot hold is refused before anything is allocated."""
    off = _a4(off)
    if off + 4 > n:
        raise CdrError(f"CDR {what} count at byte {off} beyond the message ({n} bytes)")
    (k,) = c.u32.unpack_from(data, off)
    off += 4
    if k * min_size > n - off:
        raise CdrError(f"CDR {what} of {k} elements at byte {off}: the message has "
                       f"{n - off} bytes left")
    return k, off


def _doubles(data, off: int, n: int, c: _Codec, k: int, what: str):
    """(tuple of k doubles, offset after them), aligned to 8 (nothing read when k = 0)."""
    if k == 0:
        return (), off
    off = _a8(off)
    end = off + 8 * k
    if end > n:
        raise CdrError(f"CDR {what}: {k} doubles at byte {off} beyond the message ({n} bytes)")
    return c.d(k).unpack_from(data, off), end


def _header(data):
    """(codec, n, sec, nanosec, frame_id, offset after the header) of a std_msgs/Header."""
    c, n = _begin(data)
    if n < 16:
        raise CdrError(f"CDR message of {n} bytes: shorter than a std_msgs/Header")
    sec, nsec, _len = c.hdr.unpack_from(data, 4)
    frame, off = _string(data, 12, n, c)
    return c, n, sec, nsec, frame, off


# ---------------------------------------------------------------------------------- readers
class PoseStampedFields(NamedTuple):
    """geometry_msgs/PoseStamped."""

    sec: int
    nanosec: int
    frame_id: str
    position: tuple         # x, y, z
    orientation: tuple      # x, y, z, w


class WrenchStampedFields(NamedTuple):
    """geometry_msgs/WrenchStamped."""

    sec: int
    nanosec: int
    frame_id: str
    force: tuple            # x, y, z
    torque: tuple           # x, y, z


class OdometryFields(NamedTuple):
    """nav_msgs/Odometry."""

    sec: int
    nanosec: int
    frame_id: str
    child_frame_id: str
    pose: tuple             # position x, y, z, orientation x, y, z, w
    pose_covariance: tuple  # 36, row-major
    twist: tuple            # linear x, y, z, angular x, y, z
    twist_covariance: tuple


class TrajectoryPointFields(NamedTuple):
    """trajectory_msgs/MultiDOFJointTrajectoryPoint."""

    transforms: tuple       # of (translation x, y, z, rotation x, y, z, w)
    velocities: tuple       # of (linear x, y, z, angular x, y, z)
    accelerations: tuple
    time_from_start: tuple  # sec, nanosec


class TrajectoryFields(NamedTuple):
    """trajectory_msgs/MultiDOFJointTrajectory."""

    sec: int
    nanosec: int
    frame_id: str
    joint_names: tuple
    points: tuple           # of TrajectoryPointFields


class JointStateFields(NamedTuple):
    """sensor_msgs/JointState."""

    sec: int
    nanosec: int
    frame_id: str
    name: tuple
    position: tuple
    velocity: tuple
    effort: tuple


def _fixed(data, off, n, c, k, what):
    off = _a8(off)
    if off + 8 * k > n:
        raise CdrError(f"CDR {what} too short: {n} bytes, {k} doubles needed from byte {off}")
    return c.d(k).unpack_from(data, off)


def pose_stamped_fields(data) -> PoseStampedFields:
    c, n, sec, nsec, frame, off = _header(data)
    v = _fixed(data, off, n, c, 7, "PoseStamped")
    return PoseStampedFields(sec, nsec, frame, v[0:3], v[3:7])


def wrench_stamped_fields(data) -> WrenchStampedFields:
    c, n, sec, nsec, frame, off = _header(data)
    v = _fixed(data, off, n, c, 6, "WrenchStamped")
    return WrenchStampedFields(sec, nsec, frame, v[0:3], v[3:6])


def odometry(data) -> OdometryFields:
    c, n, sec, nsec, frame, off = _header(data)
    child, off = _string(data, off, n, c)
    # pose (7), its covariance (36), twist (6), its covariance (36): 85 doubles, no padding
    v = _fixed(data, off, n, c, 85, "Odometry")
    return OdometryFields(sec, nsec, frame, child, v[0:7], v[7:43], v[43:49], v[49:85])


def _structs(data, off, n, c, size: int, what: str):
    """A sequence of structs of ``size`` doubles (Transform 7, Twist 6)."""
    k, off = _count(data, off, n, c, 8 * size, what)
    if k == 0:
        return (), off
    off = _a8(off)
    end = off + 8 * size * k
    if end > n:
        raise CdrError(f"CDR {what}: {k} elements at byte {off} beyond the message ({n} bytes)")
    v = c.d(size * k).unpack_from(data, off)
    return tuple(v[i:i + size] for i in range(0, size * k, size)), end


def trajectory(data) -> TrajectoryFields:
    """trajectory_msgs/MultiDOFJointTrajectory (guidance/target, guidance/reference)."""
    c, n, sec, nsec, frame, off = _header(data)
    k, off = _count(data, off, n, c, 4, "joint_names")
    names = []
    for _ in range(k):
        s, off = _string(data, off, n, c)
        names.append(s)
    # a point takes at least its three counts and its Duration: 20 bytes
    k, off = _count(data, off, n, c, 20, "points")
    points = []
    for _ in range(k):
        tr, off = _structs(data, off, n, c, 7, "transforms")
        vel, off = _structs(data, off, n, c, 6, "velocities")
        acc, off = _structs(data, off, n, c, 6, "accelerations")
        off = _a4(off)
        if off + 8 > n:
            raise CdrError(f"CDR time_from_start at byte {off} beyond the message ({n} bytes)")
        points.append(TrajectoryPointFields(tr, vel, acc, c.stamp.unpack_from(data, off)))
        off += 8
    return TrajectoryFields(sec, nsec, frame, tuple(names), tuple(points))


def joint_state(data) -> JointStateFields:
    """sensor_msgs/JointState (thrusters/command)."""
    c, n, sec, nsec, frame, off = _header(data)
    k, off = _count(data, off, n, c, 4, "name")
    names = []
    for _ in range(k):
        s, off = _string(data, off, n, c)
        names.append(s)
    out = []
    for what in ("position", "velocity", "effort"):
        k, off = _count(data, off, n, c, 8, what)
        v, off = _doubles(data, off, n, c, k, what)
        out.append(v)
    return JointStateFields(sec, nsec, frame, tuple(names), *out)


def clock(data) -> tuple:
    """(sec, nanosec) of a rosgraph_msgs/Clock, and the header stamp of any message that
    begins with a std_msgs/Header (its leading builtin_interfaces/Time: PoseStamped,
    Odometry, ...; the recorder's log time reads it so, ``csad_metrics.logtime``)."""
    c, n = _begin(data)
    if n < 12:
        raise CdrError(f"CDR Clock of {n} bytes: 12 needed")
    return c.stamp.unpack_from(data, 4)


def pose_stamped(data):
    """(sec, nanosec, x, y, z, qx, qy, qz, qw) of a serialized geometry_msgs/PoseStamped."""
    f = pose_stamped_fields(data)
    return (f.sec, f.nanosec) + f.position + f.orientation


def wrench_stamped(data):
    """(sec, nanosec, fx, fy, fz, tx, ty, tz) of a serialized geometry_msgs/WrenchStamped."""
    f = wrench_stamped_fields(data)
    return (f.sec, f.nanosec) + f.force + f.torque


# ---------------------------------------------------------------------------------- writers
_CACHE_MAX = 512
_STRUCTS: dict = {}         # format -> Struct (bounded)
_TEXT: dict = {}            # str -> its UTF-8 bytes with the NUL (bounded)


def _text(text: str) -> bytes:
    b = _TEXT.get(text)
    if b is None:
        if not isinstance(text, str):
            raise ValueError(f"a string field needs a str, not {type(text).__name__}")
        b = text.encode("utf-8")
        if b"\0" in b:
            raise ValueError(f"string {text!r} holds a NUL")
        b += b"\0"
        if len(_TEXT) >= _CACHE_MAX:
            _TEXT.clear()
        _TEXT[text] = b
    return b


class _Writer:
    """Little-endian XCDR1: the fields' format and values are collected, then packed by one
    ``struct`` call (the compiled format is cached: a node publishes a few shapes)."""

    __slots__ = ("fmt", "args", "off")

    def __init__(self):
        self.fmt = ["<BBxx"]
        self.args = [0, 1]
        self.off = 4

    def _align(self, a: int):
        pad = (4 - self.off) & 7 if a == 8 else (-self.off & 3)
        if pad:
            self.fmt.append(f"{pad}x")
            self.off += pad

    def u32(self, v: int):
        self._align(4)
        self.fmt.append("I")
        self.args.append(v)
        self.off += 4

    def stamp(self, sec: int, nanosec: int):
        self._align(4)
        self.fmt.append("iI")
        self.args += (sec, nanosec)
        self.off += 8

    def string(self, text: str):
        b = _text(text)
        self.u32(len(b))
        self.fmt.append(f"{len(b)}s")
        self.args.append(b)
        self.off += len(b)

    def doubles(self, values):
        k = len(values)
        if k == 0:
            return                  # an empty sequence is not aligned
        self._align(8)
        self.fmt.append(f"{k}d")
        self.args += values
        self.off += 8 * k

    def bytes(self) -> bytes:
        fmt = "".join(self.fmt)
        s = _STRUCTS.get(fmt)
        if s is None:
            if len(_STRUCTS) >= _CACHE_MAX:
                _STRUCTS.clear()
            s = _STRUCTS[fmt] = struct.Struct(fmt)
        try:
            return s.pack(*self.args)
        except struct.error as exc:
            raise ValueError(f"cannot encode: {exc}") from None


def _fixed_len(seq, k: int, what: str):
    if len(seq) != k:
        raise ValueError(f"{what}: {k} values expected, got {len(seq)}")
    return seq


def encode_pose_stamped(sec: int, nanosec: int, frame_id: str, position, orientation) -> bytes:
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.doubles((*_fixed_len(position, 3, "position"), *_fixed_len(orientation, 4, "orientation")))
    return w.bytes()


def encode_wrench_stamped(sec: int, nanosec: int, frame_id: str, force, torque) -> bytes:
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.doubles((*_fixed_len(force, 3, "force"), *_fixed_len(torque, 3, "torque")))
    return w.bytes()


def encode_odometry(sec: int, nanosec: int, frame_id: str, child_frame_id: str, pose,
                    pose_covariance, twist, twist_covariance) -> bytes:
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.string(child_frame_id)
    w.doubles((*_fixed_len(pose, 7, "pose"), *_fixed_len(pose_covariance, 36, "pose covariance"),
               *_fixed_len(twist, 6, "twist"),
               *_fixed_len(twist_covariance, 36, "twist covariance")))
    return w.bytes()


def encode_trajectory(sec: int, nanosec: int, frame_id: str, joint_names, points) -> bytes:
    """trajectory_msgs/MultiDOFJointTrajectory; ``points``: (transforms, velocities,
    accelerations, (sec, nanosec)) each, a transform 7 values (translation, rotation), a
    velocity or an acceleration 6 (linear, angular)."""
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.u32(len(joint_names))
    for name in joint_names:
        w.string(name)
    w.u32(len(points))
    for tr, vel, acc, tfs in points:
        for seq, size, what in ((tr, 7, "transform"), (vel, 6, "velocity"),
                                (acc, 6, "acceleration")):
            w.u32(len(seq))
            w.doubles([x for e in seq for x in _fixed_len(e, size, what)])
        w.stamp(*tfs)
    return w.bytes()


def encode_float64_multiarray(dims, data_offset: int, data) -> bytes:
    """std_msgs/Float64MultiArray; ``dims``: (label, size, stride) each."""
    w = _Writer()
    w.u32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.u32(size)
        w.u32(stride)
    w.u32(data_offset)
    w.u32(len(data))
    w.doubles(data)
    return w.bytes()
