"""csad_common.cdr and csad_common.fastsub against rclpy's own (de)serializer.

The reference is rclpy (``serialize_message`` / ``deserialize_message``) and, for what rclpy does
not write (big endian, chosen padding bytes), an independent CDR writer here that walks any
message by its field types (``_Writer``; it is itself checked against rclpy first). Numbers are
compared bit for bit (NaN payloads, signed zeros).
"""
import math
import random
import struct

import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import (PoseStamped, Transform, Twist, WrenchStamped)
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from csad_common import cdr, fastsub
from csad_common.cdr import CdrError, Unsupported
from csad_common.msgs import odom_msg, odom_to_state, target_from_msg, target_msg, wrench_msg

pytestmark = pytest.mark.core

PRIM = {"double": "d", "float": "f", "int32": "i", "uint32": "I", "int8": "b", "uint8": "B",
        "int16": "h", "uint16": "H", "int64": "q", "uint64": "Q", "boolean": "?"}


class _Writer:
    """A plain CDR writer of any message, by its field types: ``order`` '<' or '>', padding
    bytes ``pad``, alignment capped at ``max_align`` (8 for XCDR1, 4 for XCDR2)."""

    def __init__(self, order="<", pad=0, max_align=8, encap=None):
        self.order, self.pad, self.max_align = order, pad, max_align
        if encap is None:
            encap = b"\x00\x01\x00\x00" if order == "<" else b"\x00\x00\x00\x00"
        self.buf = bytearray(encap)

    def align(self, a):
        a = min(a, self.max_align)
        while (len(self.buf) - 4) % a:
            self.buf.append(self.pad)

    def prim(self, fmt, v):
        self.align(struct.calcsize(fmt))
        self.buf += struct.pack(self.order + fmt, v)

    def field(self, typ, v):
        if typ in PRIM:
            self.prim(PRIM[typ], v)
        elif typ == "string":
            b = v.encode("utf-8")
            self.prim("I", len(b) + 1)
            self.buf += b + b"\0"
        elif typ.startswith("sequence<"):
            self.prim("I", len(v))
            for e in v:
                self.field(typ[9:-1], e)
        elif typ.endswith("]"):
            inner = typ[:typ.index("[")]
            for e in v:
                self.field(inner, e)
        else:
            self.message(v)

    def message(self, m):
        for name, typ in m.get_fields_and_field_types().items():
            self.field(typ, getattr(m, name))
        return self


def write(m, **kw) -> bytes:
    return bytes(_Writer(**kw).message(m).buf)


# ------------------------------------------------------------------ random messages
SPECIAL = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -1.7976931348623157e308, 1.0,
           struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\x7f")[0]]   # a NaN with payload
ALPHABET = "abcxyz_/019 é水"


def rnd_float(r):
    k = r.random()
    if k < 0.15:
        return r.choice(SPECIAL)
    if k < 0.5:
        return r.uniform(-100.0, 100.0)
    return struct.unpack("<d", r.randbytes(8))[0]


def rnd_str(r, n_max=20):
    return "".join(r.choice(ALPHABET) for _ in range(r.randint(0, n_max)))


def rnd_stamp(r):
    return Time(sec=r.randint(-2**31, 2**31 - 1), nanosec=r.randint(0, 2**32 - 1))


def rnd_header(r, m):
    m.header.stamp = rnd_stamp(r)
    m.header.frame_id = rnd_str(r)


def rnd_pose(r):
    m = PoseStamped()
    rnd_header(r, m)
    p, o = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = (rnd_float(r) for _ in range(3))
    o.x, o.y, o.z, o.w = (rnd_float(r) for _ in range(4))
    return m


def rnd_wrench(r):
    m = WrenchStamped()
    rnd_header(r, m)
    f, t = m.wrench.force, m.wrench.torque
    f.x, f.y, f.z = (rnd_float(r) for _ in range(3))
    t.x, t.y, t.z = (rnd_float(r) for _ in range(3))
    return m


def rnd_twist(r):
    t = Twist()
    t.linear.x, t.linear.y, t.linear.z = (rnd_float(r) for _ in range(3))
    t.angular.x, t.angular.y, t.angular.z = (rnd_float(r) for _ in range(3))
    return t


def rnd_odom(r):
    m = Odometry()
    rnd_header(r, m)
    m.child_frame_id = rnd_str(r)
    p = m.pose.pose
    p.position.x, p.position.y, p.position.z = (rnd_float(r) for _ in range(3))
    o = p.orientation
    o.x, o.y, o.z, o.w = (rnd_float(r) for _ in range(4))
    m.pose.covariance = [rnd_float(r) for _ in range(36)]
    m.twist.twist = rnd_twist(r)
    m.twist.covariance = [rnd_float(r) for _ in range(36)]
    return m


def rnd_transform(r):
    t = Transform()
    t.translation.x, t.translation.y, t.translation.z = (rnd_float(r) for _ in range(3))
    q = t.rotation
    q.x, q.y, q.z, q.w = (rnd_float(r) for _ in range(4))
    return t


def rnd_trajectory(r):
    m = MultiDOFJointTrajectory()
    rnd_header(r, m)
    m.joint_names = [rnd_str(r, 8) for _ in range(r.randint(0, 3))]
    pts = []
    for _ in range(r.choice([0, 1, 1, 1, 2, 3])):
        p = MultiDOFJointTrajectoryPoint()
        p.transforms = [rnd_transform(r) for _ in range(r.randint(0, 2))]
        p.velocities = [rnd_twist(r) for _ in range(r.randint(0, 2))]
        p.accelerations = [rnd_twist(r) for _ in range(r.randint(0, 2))]
        p.time_from_start = Duration(sec=r.randint(-2**31, 2**31 - 1),
                                     nanosec=r.randint(0, 2**32 - 1))
        pts.append(p)
    m.points = pts
    return m


def rnd_joints(r):
    m = JointState()
    rnd_header(r, m)
    m.name = [rnd_str(r, 6) for _ in range(r.randint(0, 7))]
    m.position = [rnd_float(r) for _ in range(r.randint(0, 7))]
    m.velocity = [rnd_float(r) for _ in range(r.randint(0, 7))]
    m.effort = [rnd_float(r) for _ in range(r.randint(0, 7))]
    return m


def rnd_clock(r):
    return Clock(clock=rnd_stamp(r))


# ------------------------------------------------------------------ the expected tuples
def v3(v):
    return (v.x, v.y, v.z)


def q4(q):
    return (q.x, q.y, q.z, q.w)


def tw(t):
    return v3(t.linear) + v3(t.angular)


def hdr(m):
    return (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id)


EXPECTED = {
    "pose": lambda m: hdr(m) + (v3(m.pose.position), q4(m.pose.orientation)),
    "wrench": lambda m: hdr(m) + (v3(m.wrench.force), v3(m.wrench.torque)),
    "odom": lambda m: hdr(m) + (m.child_frame_id, v3(m.pose.pose.position)
                                + q4(m.pose.pose.orientation), tuple(m.pose.covariance),
                                tw(m.twist.twist), tuple(m.twist.covariance)),
    "trajectory": lambda m: hdr(m) + (tuple(m.joint_names), tuple(
        (tuple(v3(t.translation) + q4(t.rotation) for t in p.transforms),
         tuple(tw(v) for v in p.velocities), tuple(tw(a) for a in p.accelerations),
         (p.time_from_start.sec, p.time_from_start.nanosec)) for p in m.points)),
    "joints": lambda m: hdr(m) + (tuple(m.name), tuple(m.position), tuple(m.velocity),
                                  tuple(m.effort)),
    "clock": lambda m: (m.clock.sec, m.clock.nanosec),
}
TYPES = {  # name: (random message, fast reader, fastsub decoder, message type)
    "pose": (rnd_pose, cdr.pose_stamped_fields, fastsub.pose_stamped, PoseStamped),
    "wrench": (rnd_wrench, cdr.wrench_stamped_fields, fastsub.wrench_stamped, WrenchStamped),
    "odom": (rnd_odom, cdr.odometry, fastsub.odometry, Odometry),
    "trajectory": (rnd_trajectory, cdr.trajectory, fastsub.trajectory, MultiDOFJointTrajectory),
    "joints": (rnd_joints, cdr.joint_state, fastsub.joint_state, JointState),
    "clock": (rnd_clock, cdr.clock, None, Clock),
}


def bits(x):
    """Floats as their 8 bytes (NaN payloads and -0.0 compared too), recursively."""
    if isinstance(x, (tuple, list)):
        return tuple(bits(e) for e in x)
    if isinstance(x, float) or type(x).__name__ == "float64":
        assert type(x) is float, f"{type(x)}: a decoder must give Python floats"
        return struct.pack("<d", x)
    return x


def bits_ref(x):
    """The same for rclpy's values (numpy and array.array elements allowed)."""
    if isinstance(x, (tuple, list)):
        return tuple(bits_ref(e) for e in x)
    if isinstance(x, float) or type(x).__name__ == "float64":
        return struct.pack("<d", float(x))
    return x


def same(got, m, kind):
    return bits(tuple(got)) == bits_ref(EXPECTED[kind](m))


def dont_care(ref: bytes, n: int, i: int, msg_type) -> bool:
    """Byte ``i`` of rclpy's serialization (first ``n`` bytes) does not matter: set to 0xA5
    (and to 0x5A) the bytes deserialize to the same message."""
    want = serialize_eq_key(deserialize_message(ref[:n], msg_type))
    for v in (0xA5, 0x5A):
        b = bytearray(ref[:n])
        b[i] = v
        try:
            if serialize_eq_key(deserialize_message(bytes(b), msg_type)) != want:
                return False
        except Exception:  # noqa: BLE001
            return False
    return True


def serialize_eq_key(m):
    """A message as bit-exact comparable nested tuples (floats by their bytes)."""
    if hasattr(m, "get_fields_and_field_types"):
        return tuple(serialize_eq_key(getattr(m, f)) for f in m.get_fields_and_field_types())
    if isinstance(m, str):
        return m
    try:
        return tuple(serialize_eq_key(e) for e in m)
    except TypeError:
        return bits_ref(m)


def assert_rclpy_equal(mine: bytes, msg, msg_type=None):
    """``mine`` is rclpy's serialization of ``msg`` in every byte that matters: rclpy's buffer
    is at least as long, and where they differ rclpy's byte is padding (changing it changes
    nothing), mine is 0."""
    msg_type = msg_type or type(msg)
    ref = serialize_message(msg)
    n = len(mine)
    assert len(ref) >= n
    assert serialize_eq_key(deserialize_message(mine, msg_type)) == serialize_eq_key(msg)
    for i in range(n):
        if mine[i] != ref[i]:
            assert mine[i] == 0 and dont_care(ref, n, i, msg_type), (i, mine.hex(), ref.hex())


# ------------------------------------------------------------------ the writer is right
@pytest.mark.parametrize("kind", sorted(TYPES))
def test_the_reference_writer_is_rclpys_serialization(kind):
    r = random.Random(1)
    for _ in range(30):
        m = TYPES[kind][0](r)
        assert_rclpy_equal(write(m), m)
        # padding of any value, or big endian, reads back the same with rclpy
        assert serialize_eq_key(deserialize_message(write(m, pad=0xEE), type(m))) \
            == serialize_eq_key(m)


# ------------------------------------------------------------------ readers
@pytest.mark.parametrize("kind", sorted(TYPES))
def test_readers_equal_rclpy_bit_for_bit_on_random_messages_both_byte_orders(kind):
    rnd, read, decode, msg_type = TYPES[kind]
    r = random.Random(sum(map(ord, kind)))
    for _ in range(300):
        m = rnd(r)
        ref = serialize_message(m)                  # rclpy's bytes (slack and all)
        back = deserialize_message(ref, msg_type)
        assert same(read(ref), back, kind)
        for order in "<>":
            data = write(m, order=order, pad=r.randrange(256))
            assert same(read(data), m, kind)
        if decode is not None:
            assert same(decode(ref), back, kind)
            assert same(decode(m), m, kind)         # a message object gives the same tuple


@pytest.mark.parametrize("kind", sorted(TYPES))
def test_every_truncation_is_refused_and_trailing_bytes_ignored(kind):
    rnd, read, _decode, msg_type = TYPES[kind]
    r = random.Random(7)
    for _ in range(8):
        m = rnd(r)
        for order in "<>":
            data = write(m, order=order, pad=0x33)
            n = len(data)
            for k in range(n):
                with pytest.raises(CdrError):
                    read(data[:k])
            if order == "<":
                with pytest.raises(Exception):   # rclpy agrees that it is the whole message
                    deserialize_message(data[:n - 1], msg_type)
            assert same(read(data + r.randbytes(r.randint(1, 9))), m, kind)


def _compare_on(data, kind):
    """``data`` is refused by the fast reader (CdrError), or read as rclpy reads it."""
    _rnd, read, _decode, msg_type = TYPES[kind]
    try:
        got = read(data)
    except CdrError:
        return "refused"
    ref = deserialize_message(data, msg_type)       # must succeed: mine did
    assert same(got, ref, kind), data.hex()
    return "read"


@pytest.mark.parametrize("kind", sorted(TYPES))
def test_corrupted_messages_are_refused_or_read_as_rclpy_reads_them(kind):
    rnd = TYPES[kind][0]
    r = random.Random(11)
    seen = {"refused": 0, "read": 0}
    for _ in range(1500):
        m = rnd(r)
        data = bytearray(write(m, order=r.choice("<>"), pad=r.choice([0, 0x41])))
        how = r.random()
        if how < 0.4:                               # a few bytes changed
            for _ in range(r.randint(1, 3)):
                data[r.randrange(4, len(data)) if len(data) > 4 else 0] = r.randrange(256)
        elif how < 0.7:                             # a word of the message made huge
            i = r.randrange(4, max(5, len(data) - 4)) & ~3
            data[i:i + 4] = struct.pack("<I", r.choice([0xFFFFFFFF, 0x7FFFFFFF, 0x10000000,
                                                        r.randrange(2**32)]))
        else:                                       # a cut and garbage after it
            data = data[:r.randrange(len(data))] + r.randbytes(r.randint(0, 40))
        if len(data) >= 4 and data[:2] not in (b"\x00\x00", b"\x00\x01"):
            with pytest.raises(Unsupported):
                TYPES[kind][1](bytes(data))
            continue
        seen[_compare_on(bytes(data), kind)] += 1
    assert seen["refused"] > 20 and seen["read"] > 50, seen


@pytest.mark.parametrize("kind", sorted(TYPES))
def test_random_garbage_is_refused_or_read_as_rclpy_reads_it(kind):
    r = random.Random(13)
    for _ in range(2000):
        data = r.choice([b"\x00\x01\x00\x00", b"\x00\x00\x00\x00"]) \
            + r.randbytes(r.randint(0, 120))
        _compare_on(data, kind)


def test_hostile_counts_are_refused_before_anything_is_allocated():
    head = b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 1) + b"\0\0\0\0"
    for count in (0xFFFFFFFF, 0x20000000, 50):
        body = head + struct.pack("<I", count) + bytes(40)
        for read in (cdr.joint_state, cdr.trajectory):
            with pytest.raises(CdrError, match="elements"):
                read(body)
    # a double sequence declaring more than the message holds
    body = head + struct.pack("<II", 0, 0x1FFFFFFF) + bytes(64)
    with pytest.raises(CdrError):
        cdr.joint_state(body)


@pytest.mark.parametrize("frame", [b"abc", b"a\0c", b"a\xffc"])
def test_malformed_strings_are_refused(frame):
    """No NUL at the end, a NUL inside, not UTF-8 (rclpy would read 'abc', 'a', 'a\ufffdc')."""
    body = b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, len(frame)) + frame + bytes(64)
    with pytest.raises(CdrError):
        cdr.pose_stamped_fields(body)
    with pytest.raises(CdrError):
        fastsub.pose_stamped(body)


def test_other_encapsulations_fall_back_to_rclpy_and_junk_is_refused():
    m = rnd_joints(random.Random(3))
    x2 = write(m, max_align=4, encap=b"\x00\x07\x00\x00")      # XCDR2 little endian
    with pytest.raises(Unsupported):
        cdr.joint_state(x2)
    ref = deserialize_message(x2, JointState)
    assert same(fastsub.joint_state(x2), ref, "joints")
    assert serialize_eq_key(ref) == serialize_eq_key(m)
    with pytest.raises(CdrError):
        fastsub.joint_state(b"\x00\x07\x00\x00" + bytes(3))     # neither can read it
    for junk in (b"", b"\x00", "text", 3, None):
        with pytest.raises(CdrError):
            cdr.odometry(junk)
        with pytest.raises(CdrError):
            fastsub.odometry(junk)
    with pytest.raises(CdrError):
        fastsub.odometry(PoseStamped())                         # the wrong message type
    assert same(fastsub.odometry(memoryview(serialize_message(Odometry()))), Odometry(), "odom")


def test_old_replay_shapes_are_kept():
    m = rnd_pose(random.Random(5))
    b = serialize_message(m)
    f = cdr.pose_stamped_fields(b)
    assert cdr.pose_stamped(b) == (f.sec, f.nanosec) + f.position + f.orientation
    w = serialize_message(wrench_msg((1.0, 2.0, 3.0), Time(sec=4, nanosec=5)))
    assert cdr.wrench_stamped(w) == (4, 5, 1.0, 2.0, 0.0, 0.0, 0.0, 3.0)


# ------------------------------------------------------------------ node-level readings
def test_odom_and_target_readings_equal_the_message_functions():
    r = random.Random(17)
    for _ in range(300):
        eta = (r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-4, 4))
        nu = tuple(r.uniform(-1, 1) for _ in range(3))
        st = rnd_stamp(r)
        om = odom_msg(eta, nu, st, (r.uniform(0, 2e4),) * 3)
        assert bits_ref(fastsub.odom_state(fastsub.odometry(serialize_message(om)))) \
            == bits_ref(odom_to_state(om))
        label = r.choice(["", "leg:3", "leg:2:done", "leg:x", "reference", "leg:"])
        tm = target_msg(eta, nu, nu[::-1], st, label)
        assert bits_ref(fastsub.target_state(fastsub.trajectory(serialize_message(tm)))) \
            == bits_ref(target_from_msg(tm))
    empty = fastsub.trajectory(serialize_message(MultiDOFJointTrajectory()))
    with pytest.raises(IndexError):
        fastsub.target_state(empty)


# ------------------------------------------------------------------ writers
@pytest.mark.parametrize("kind", ["pose", "wrench", "odom", "trajectory"])
def test_encoders_write_rclpys_bytes(kind):
    rnd, read, _d, msg_type = TYPES[kind]
    r = random.Random(19)
    for _ in range(200):
        m = rnd(r)
        f = read(serialize_message(m))
        if kind == "pose":
            mine = cdr.encode_pose_stamped(*f)
        elif kind == "wrench":
            mine = cdr.encode_wrench_stamped(*f)
        elif kind == "odom":
            mine = cdr.encode_odometry(*f)
        else:
            mine = cdr.encode_trajectory(*f)
        assert mine == write(m)                     # exactly, zero padding
    for _ in range(20):
        m = rnd(r)
        f = read(serialize_message(m))
        enc = {"pose": cdr.encode_pose_stamped, "wrench": cdr.encode_wrench_stamped,
               "odom": cdr.encode_odometry, "trajectory": cdr.encode_trajectory}[kind]
        assert_rclpy_equal(enc(*f), m)


def test_multiarray_encoder_writes_rclpys_bytes():
    r = random.Random(23)
    for _ in range(100):
        m = Float64MultiArray()
        dims = [(rnd_str(r), r.randrange(2**32), r.randrange(2**32))
                for _ in range(r.randint(0, 3))]
        m.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
        m.layout.data_offset = r.randrange(2**32)
        m.data = [rnd_float(r) for _ in range(r.randint(0, 20))]
        mine = cdr.encode_float64_multiarray(dims, m.layout.data_offset, list(m.data))
        assert mine == write(m)
    assert_rclpy_equal(mine, m)


def test_builders_write_the_message_functions_bytes():
    r = random.Random(29)
    for _ in range(200):
        eta = (r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-4, 4))
        nu = tuple(rnd_float(r) for _ in range(3))
        st = rnd_stamp(r)
        pv, tv = tuple(r.uniform(0, 2e4) for _ in range(3)), tuple(rnd_float(r) for _ in range(3))
        om = odom_msg(eta, nu, st, pv, tv)
        got = fastsub.odom_cdr(eta, nu, st.sec, st.nanosec, pv, tv)
        assert bytes(got) == write(om)
        assert serialize_eq_key(got.to_msg()) == serialize_eq_key(om)
        wm = wrench_msg(nu, st)
        got = fastsub.wrench_cdr(nu, st.sec, st.nanosec)
        assert bytes(got) == write(wm)
        # the bytes read like the message
        assert got.header.stamp == st and bits_ref(got.wrench.force.x) == bits_ref(nu[0])
        label = r.choice(["", "leg:3", "leg:2:done", "reference"])
        tm = target_msg(eta, nu, tv, st, label)
        got = fastsub.target_cdr(eta, nu, tv, st.sec, st.nanosec, label)
        assert bytes(got) == write(tm)
        assert got.joint_names == [label or "csad"]
    assert_rclpy_equal(bytes(fastsub.odom_cdr(eta, nu, 1, 2, pv, tv)),
                       odom_msg(eta, nu, Time(sec=1, nanosec=2), pv, tv))
    labels = ["e", "iae", "iaew"]
    mm = fastsub.multiarray_cdr(labels, [1.0, 2, 3.5])
    ref = Float64MultiArray()
    ref.layout.dim = [MultiArrayDimension(label="e,iae,iaew", size=3, stride=3)]
    ref.data = [1.0, 2.0, 3.5]
    assert bytes(mm) == write(ref)
    assert isinstance(got, bytes)


def test_encoders_refuse_what_cannot_be_encoded():
    with pytest.raises(ValueError):
        cdr.encode_wrench_stamped(2**31, 0, "a", (0.0,) * 3, (0.0,) * 3)   # sec beyond int32
    with pytest.raises(ValueError):
        cdr.encode_wrench_stamped(0, -1, "a", (0.0,) * 3, (0.0,) * 3)
    with pytest.raises(ValueError):
        cdr.encode_wrench_stamped(0, 0, "a\0b", (0.0,) * 3, (0.0,) * 3)
    with pytest.raises(ValueError):
        cdr.encode_wrench_stamped(0, 0, "a", (0.0,) * 2, (0.0,) * 3)
    with pytest.raises(ValueError):
        cdr.encode_odometry(0, 0, "a", "b", (0.0,) * 7, (0.0,) * 35, (0.0,) * 6, (0.0,) * 36)
    with pytest.raises(ValueError):
        cdr.encode_wrench_stamped(0, 0, "a", ("x", 0.0, 0.0), (0.0,) * 3)
    with pytest.raises((ValueError, TypeError)):
        fastsub.wrench_cdr(("x", 0.0, 0.0), 0, 0)


# ------------------------------------------------------------------ the leading stamp
@pytest.mark.parametrize("kind", sorted(k for k in TYPES if k != "clock"))
def test_clock_reads_the_header_stamp_of_any_stamped_message(kind):
    """A std_msgs/Header begins with its builtin_interfaces/Time, as a Clock does: cdr.clock is
    the one reader of a stamped message's header stamp (the recorder's log time uses it,
    csad_metrics.logtime.cdr_stamp_ns), in either byte order, whatever the rest holds."""
    r = random.Random(7)
    for _ in range(30):
        m = TYPES[kind][0](r)
        want = (m.header.stamp.sec, m.header.stamp.nanosec)
        assert cdr.clock(serialize_message(m)) == want
        assert cdr.clock(write(m, order=">")) == want
        assert cdr.clock(write(m, pad=0xEE)) == want
    with pytest.raises(CdrError, match="12 needed"):
        cdr.clock(serialize_message(m)[:11])
