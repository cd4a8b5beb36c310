"""The pure part of the Foxglove bridge (``csad_metrics.live``), no rclpy: the channel table
(topic and type -> a ``cdr`` channel with its ``ros2msg`` schema), parameter names and values
between the Foxglove parameter panel and ROS parameters, and decoding of the few messages the
bridge reads itself (``/clock`` for the Time capability, the poses it draws in its scene).

Parameter names in the app are ``<node>.<parameter>``: the node's fully qualified name, a dot,
then the ROS parameter name (which may hold dots itself), e.g. ``/csad/controller.law`` or
``/csad/controller.mrs.sat_m``.
"""
from __future__ import annotations

import collections
import importlib
import math
import threading
from dataclasses import dataclass
from pathlib import Path

from csad_common import cdr, msgdefs
from csad_model.config import build, param
from csad_model.timebase import join_ns, split_ns

#: The shipped layout for the Foxglove app (relative to the project's root).
LAYOUT = "config/foxglove/csad_dp.json"
#: Message encoding and schema encoding of every graph channel (as rosbag2 writes them).
ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
#: Service types the bridge offers to the app (guidance's ~/start, ~/stop, ~/reset).
SERVICE_TYPES = ("std_srvs/srv/Trigger",)
#: Channels the bridge makes itself (not ROS topics, so not in a bag): the ship's outline, its
#: path, the target and the governed reference as a foxglove.SceneUpdate.
SCENE_TOPIC = "/csad/live/scene"
BRIDGE_TOPICS = (SCENE_TOPIC,)
#: ROS topics the scene is drawn from (relative to the graph's namespace).
SCENE_INPUTS = {"estimate": "state/estimate", "target": "guidance/target",
                "reference": "guidance/reference"}

# rcl_interfaces/msg/ParameterType (held equal to the message's constants by a test)
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, \
    DOUBLE_ARRAY, STRING_ARRAY = range(10)
#: ParameterValue field per type
VALUE_FIELD = {BOOL: "bool_value", INTEGER: "integer_value", DOUBLE: "double_value",
               STRING: "string_value", BYTE_ARRAY: "byte_array_value",
               BOOL_ARRAY: "bool_array_value", INTEGER_ARRAY: "integer_array_value",
               DOUBLE_ARRAY: "double_array_value", STRING_ARRAY: "string_array_value"}
TYPE_WORDS = {BOOL: "a bool", INTEGER: "an integer", DOUBLE: "a number", STRING: "a string",
              BYTE_ARRAY: "bytes", BOOL_ARRAY: "a list of bools",
              INTEGER_ARRAY: "a list of integers", DOUBLE_ARRAY: "a list of numbers",
              STRING_ARRAY: "a list of strings"}


LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def exposure_warning(host: str, option: str = "--host") -> str | None:
    """The warning for a bind address other than the loopback one (None for loopback);
    ``option`` names the command line's option (``--live-host`` for the recorder)."""
    if host in LOCAL_HOSTS:
        return None
    return (f"live: warning: {option} {host} exposes the whole ROS graph (every topic, "
            "parameter changes, guidance start/stop) to anyone who can reach this address")


class LiveError(ValueError):
    """Bad input from the app (an unknown name, a value of the wrong type): one line."""


# ------------------------------------------------------------------------- what it costs
#: Topics whose every message matters to the app (several publishers, events, not a stream):
#: all of their messages since the last send are sent, not only the newest.
EVENT_TOPICS = ("/diagnostics", "/rosout", "/parameter_events")


@dataclass(frozen=True)
class LiveConfig:
    """How much of the graph the bridge reads, and how often (its cost to the graph)."""

    send_hz: float = param(20.0, "how often the watched topics are read and sent to the app "
                           "(Hz of wall time): a stream topic sends its newest message, so a "
                           "lockstep graph publishing at hundreds of Hz costs the bridge only "
                           "this rate", lo=0.5, hi=200.0)
    event_depth: int = param(10, "messages kept between two sends of an event topic "
                             "(/diagnostics, /rosout, /parameter_events, latched topics), all "
                             "of which are sent", lo=1, hi=1000)
    scene_hz: float = param(10.0, "rate of the bridge's own scene (ship, path, target; Hz of "
                            "wall time)", lo=0.5, hi=100.0)
    discovery_period_s: float = param(0.5, "how often the graph's topics and services are "
                                      "looked up (s of wall time)", lo=0.05, hi=30.0)
    nice: int = param(10, "niceness added to the bridge's process (os.nice): on a loaded "
                      "machine the graph's nodes get the CPU first", lo=0, hi=19)
    request_timeout_s: float = param(5.0, "how long an app's parameter read or set, or service "
                                     "call, waits for the nodes (s of wall time); a node that "
                                     "has not answered by then is reported and the others' "
                                     "values are sent", lo=0.1, hi=60.0)


def live_config(values: dict | None = None) -> LiveConfig:
    """A checked LiveConfig (ConfigError with the reason for a value out of range)."""
    return build(LiveConfig, values)


def reader_depth(topic: str, latched: bool, config: LiveConfig) -> int:
    """History depth of the bridge's reader of ``topic``: 1 for a stream (only the newest is
    sent, at ``send_hz``; DDS drops the older ones without waking the bridge), ``event_depth``
    for an event or latched topic (every message is sent)."""
    return config.event_depth if latched or topic in EVENT_TOPICS else 1


def send_order(topics) -> list:
    """The order the topics are read at a send: /clock first, so every message of the send is
    stamped with the newest simulated time and log times never go back."""
    return sorted(topics, key=lambda t: (t != "/clock", t))


class Tap:
    """The live view's message source inside the recorder (``record --live``): the recorder's
    own deliveries (every recorded topic, raw, reliable), so the view adds no reader to the
    graph. The rules of the bridge's readers (:func:`reader_depth`, :func:`send_order`):

    - the recorder offers a message only for a topic in :attr:`into` (its one dict membership
      test per message: with no app watching, :attr:`into` holds only the latched topics,
      which publish rarely); the tap keeps the newest message of a watched stream, every
      message (up to ``event_depth``) of an event topic;
    - a latched topic's last ``event_depth`` messages are kept even while nobody watches (a
      transient-local reader made when the app subscribes would get them from DDS), and a
      watch starts with them;
    - :meth:`take` hands over what it holds, /clock first, at the bridge's send rate.

    No rclpy, no locks: the recorder and the bridge run on one executor's thread.
    """

    def __init__(self, config: LiveConfig | None = None):
        self.config = config or LiveConfig()
        self.into: dict[str, tuple] = {}      # topic -> the deques a message goes into
        self.known: dict[str, bool] = {}      # recorded topic -> latched
        self.watched: dict[str, collections.deque] = {}
        self.history: dict[str, collections.deque] = {}   # latched topic -> its last messages

    def add_topic(self, topic: str, latched: bool):
        """A topic the recorder records (it can be served); ``latched``: transient local."""
        self.known[topic] = bool(latched)
        if latched:
            self.history[topic] = collections.deque(maxlen=self.config.event_depth)
            self._route()

    def serves(self, topic: str) -> bool:
        return topic in self.known

    def offer(self, topic: str, data: bytes):
        """A message the recorder has written (only called for a topic in :attr:`into`)."""
        for q in self.into[topic]:
            q.append(data)

    def follow(self, want) -> set:
        """Keep the messages of exactly the ``want`` topics that it can serve (the others are
        dropped with what they held); returns the topics it follows."""
        want = {t for t in want if t in self.known}
        for topic in set(self.watched) - want:
            del self.watched[topic]
        for topic in want - set(self.watched):
            depth = reader_depth(topic, self.known[topic], self.config)
            self.watched[topic] = collections.deque(self.history.get(topic, ()), maxlen=depth)
        self._route()
        return set(self.watched)

    def _route(self):
        route = {}
        for topic in set(self.watched) | set(self.history):
            route[topic] = tuple(q for q in (self.watched.get(topic), self.history.get(topic))
                                 if q is not None)
        # in place: the recorder holds this very dict
        self.into.clear()
        self.into.update(route)

    def take(self):
        """(topic, message) of everything held, in :func:`send_order`; it holds none after."""
        for topic in send_order(self.watched):
            q = self.watched[topic]
            while q:
                yield topic, q.popleft()


# ------------------------------------------------------------------------- channels
@dataclass(frozen=True)
class ChannelSpec:
    topic: str
    type_name: str
    schema: str
    encoding: str = ENCODING
    schema_encoding: str = SCHEMA_ENCODING


def interface_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` or ``pkg/srv/Type`` (imported by name; no rclpy)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The channel of a graph topic: raw CDR with the recorder's ros2msg definition."""
    return ChannelSpec(topic, type_name, msgdefs.definition(type_name))


def is_latched(durabilities) -> bool:
    """A topic is latched when any publisher offers transient-local durability."""
    return any(d == "transient_local" for d in durabilities)


# ------------------------------------------------------------------------- services
def service_definition(type_name: str) -> tuple[str, str]:
    """(request, response) ros2msg text of a service type, from its .srv file."""
    pkg, kind, name = type_name.split("/")
    if kind != "srv":
        raise LiveError(f"not a service type: '{type_name}' (expected pkg/srv/Type)")
    from ament_index_python.packages import get_package_share_directory
    path = Path(get_package_share_directory(pkg)) / "srv" / f"{name}.srv"
    text = path.read_text()
    lines = text.splitlines()
    if "---" not in [ln.strip() for ln in lines]:
        raise LiveError(f"{path}: no '---' between request and response")
    cut = [ln.strip() for ln in lines].index("---")
    return ("\n".join(lines[:cut]).strip() + "\n", "\n".join(lines[cut + 1:]).strip() + "\n")


# ------------------------------------------------------------------------- parameters
def split_name(name: str) -> tuple[str, str]:
    """``/csad/controller.mrs.sat_m`` -> (``/csad/controller``, ``mrs.sat_m``)."""
    if not isinstance(name, str) or not name.startswith("/"):
        raise LiveError(f"bad parameter name {name!r}: expected /<node>.<parameter>, "
                        "e.g. /csad/controller.law")
    slash = name.rfind("/")
    dot = name.find(".", slash)
    if dot < 0 or dot == len(name) - 1 or dot == slash + 1:
        raise LiveError(f"bad parameter name {name!r}: expected /<node>.<parameter>, "
                        "e.g. /csad/controller.law")
    return name[:dot], name[dot + 1:]


def join_name(node: str, param: str) -> str:
    return f"{node}.{param}"


def from_ros(type_code: int, value):
    """A ROS parameter value (its type and the value of its field) as a plain Python value
    (None when not set); arrays become lists, byte arrays bytes."""
    if type_code == NOT_SET:
        return None
    if type_code not in VALUE_FIELD:
        raise LiveError(f"unknown ROS parameter type {type_code}")
    if type_code == BYTE_ARRAY:
        return bytes(b if isinstance(b, int) else ord(b) for b in value)
    if type_code in (BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY):
        conv = {BOOL_ARRAY: bool, INTEGER_ARRAY: int, DOUBLE_ARRAY: float,
                STRING_ARRAY: str}[type_code]
        return [conv(v) for v in value]
    return {BOOL: bool, INTEGER: int, DOUBLE: float, STRING: str}[type_code](value)


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def to_ros(name: str, value, type_code: int):
    """The app's value for a parameter of ROS type ``type_code`` -> the value of the
    ParameterValue field; a value of another type is refused (LiveError) instead of being
    sent. Integers are taken for numbers, whole numbers for integers."""
    want = TYPE_WORDS.get(type_code)
    if type_code == NOT_SET or want is None:
        raise LiveError(f"unknown parameter {name}")

    def bad():
        return LiveError(f"{name}: expected {want}, got {value!r}")
    if type_code == BOOL:
        if not isinstance(value, bool):
            raise bad()
        return value
    if type_code == INTEGER:
        if _number(value) and float(value).is_integer():
            return int(value)
        raise bad()
    if type_code == DOUBLE:
        if _number(value):
            return float(value)
        raise bad()
    if type_code == STRING:
        if not isinstance(value, str):
            raise bad()
        return value
    if type_code == BYTE_ARRAY:
        if isinstance(value, (bytes, bytearray)):
            return [bytes([b]) for b in value]
        raise bad()
    if not isinstance(value, (list, tuple)):
        raise bad()
    if type_code == BOOL_ARRAY and all(isinstance(v, bool) for v in value):
        return list(value)
    if type_code == INTEGER_ARRAY and all(_number(v) and float(v).is_integer() for v in value):
        return [int(v) for v in value]
    if type_code == DOUBLE_ARRAY and all(_number(v) for v in value):
        return [float(v) for v in value]
    if type_code == STRING_ARRAY and all(isinstance(v, str) for v in value):
        return list(value)
    raise bad()


#: The value shown for a parameter declared with an array type and no value (ROS 2 has no
#: type for an empty list, so a node declares the type without a value): an empty array.
EMPTY = {BYTE_ARRAY: b"", BOOL_ARRAY: [], INTEGER_ARRAY: [], DOUBLE_ARRAY: [], STRING_ARRAY: []}


def unset_value(declared_type: int) -> tuple:
    """(type, value) of a parameter declared with ``declared_type`` and no value: an empty
    array of that type, or (NOT_SET, None) for a scalar type (not set)."""
    if declared_type in EMPTY:
        return declared_type, type(EMPTY[declared_type])()
    return NOT_SET, None


def group_by_node(names) -> dict[str, list[str]]:
    """{node: [parameter, ...]} in the order given; bad names raise LiveError."""
    out: dict[str, list[str]] = {}
    for n in names:
        node, param = split_name(n)
        out.setdefault(node, []).append(param)
    return out


# ------------------------------------------------------------------------- app requests
class Job:
    """One request of the app (a parameter read or set, a service call), done on the ROS side:
    the SDK's thread that asked waits for it (a threading wait, never a ROS spin or service
    wait), with a deadline. ``parts`` holds each node's answer as it arrives (None: pending),
    so a node that does not answer in time costs only its own values."""

    def __init__(self, kind: str, args):
        self.kind, self.args = kind, args
        self.lock = threading.Lock()
        self.done = threading.Event()
        self.parts: dict = {}            # node (or service) -> its result, None while pending
        self.errors: list[str] = []
        self.abandoned = False           # the deadline passed: late answers are dropped
        self.starting = True             # parts may still be added (the ROS side starts them)

    def start(self, key):
        with self.lock:
            self.parts[key] = None

    def finish(self, key, value, errors=()):
        with self.lock:
            if self.abandoned:
                return
            self.parts[key] = value
            self.errors.extend(errors)
            if not self.starting and all(v is not None for v in self.parts.values()):
                self.done.set()

    def all_started(self):
        """Every part of the job is started: done when they all are."""
        with self.lock:
            self.starting = False
            if all(v is not None for v in self.parts.values()):
                self.done.set()

    def wait(self, timeout_s: float):
        """(parts, errors) once done, or at the deadline with the parts that arrived and one
        error per part that did not."""
        finished = self.done.wait(timeout_s)
        with self.lock:
            self.abandoned = True
            parts, errors = dict(self.parts), list(self.errors)
        if not finished:
            late = (" (a change already sent may still take effect: read it back)"
                    if self.kind == "set" else "")
            errors += [f"{k} did not answer within {timeout_s:g} s{late}"
                       for k, v in parts.items() if v is None]
            if self.starting:
                errors.append(f"the bridge did not start the request within {timeout_s:g} s")
        return {k: v for k, v in parts.items() if v is not None}, errors


# ------------------------------------------------------------------------- messages
def clock_ns(data: bytes) -> int:
    """The time of a serialized rosgraph_msgs/Clock (builtin_interfaces/Time), in ns."""
    return join_ns(*cdr.clock(data))         # csad_common.cdr (CdrError is a ValueError)


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading of a quaternion (rotation about z), in rad."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class Trail:
    """The path drawn behind the vessel: a point each time it moved ``step_m`` from the last,
    at most ``max_points`` (the oldest are dropped)."""

    def __init__(self, step_m: float = 0.02, max_points: int = 20000):
        self.step_m, self.max_points = step_m, max_points
        self.points: list[tuple[float, float]] = []

    def add(self, x: float, y: float) -> bool:
        if self.points:
            px, py = self.points[-1]
            if math.hypot(x - px, y - py) < self.step_m:
                return False
        self.points.append((x, y))
        if len(self.points) > self.max_points:
            del self.points[: len(self.points) - self.max_points]
        return True

    def clear(self):
        self.points.clear()


def outline_body(length_m: float, beam_m: float) -> list[tuple[float, float]]:
    """The ship's outline in the body frame (x forward, y starboard), closed, bow pointed (the
    outline of the path figure, csad_metrics.plot)."""
    L, B = length_m, beam_m
    return [(0.5 * L, 0.0), (0.3 * L, 0.5 * B), (-0.5 * L, 0.5 * B), (-0.5 * L, -0.5 * B),
            (0.3 * L, -0.5 * B), (0.5 * L, 0.0)]


# ------------------------------------------------------------------------- the scene
SHIP_COLOR = (0.1, 0.45, 0.9, 1.0)
PATH_COLOR = (0.1, 0.45, 0.9, 0.6)
TARGET_COLOR = (0.1, 0.75, 0.2, 1.0)
REFERENCE_COLOR = (0.95, 0.55, 0.1, 1.0)


def scene_update(stamp_ns: int, frame_id: str, vessel=None, path=(), target=None,
                 reference=None, outline=()):
    """A foxglove.SceneUpdate: the ship's outline at ``vessel`` (x, y, psi), its path
    (a list of (x, y)), the outline at the target and at the governed reference, all in
    ``frame_id`` (map_ned). Entities without a pose are deleted."""
    from foxglove.messages import (Color, LinePrimitive, Point3, Pose, Quaternion,
                                   SceneEntity, SceneEntityDeletion, SceneUpdate, Timestamp,
                                   Vector3)
    ts = Timestamp(*split_ns(stamp_ns))

    def color(c):
        return Color(r=c[0], g=c[1], b=c[2], a=c[3])

    def pose(x=0.0, y=0.0, psi=0.0):
        return Pose(position=Vector3(x=x, y=y, z=0.0),
                    orientation=Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * psi),
                                           w=math.cos(0.5 * psi)))

    def hull(eid, p, c, thickness):
        # the outline's points are in the body frame; the primitive's pose is the vessel's
        line = LinePrimitive(pose=pose(*p), thickness=thickness, scale_invariant=True,
                             points=[Point3(x=a, y=b, z=0.0) for a, b in outline],
                             color=color(c))
        return SceneEntity(timestamp=ts, frame_id=frame_id, id=eid, lines=[line])
    entities, deletions = [], []
    for eid, p, c, th in (("ship", vessel, SHIP_COLOR, 3.0), ("target", target, TARGET_COLOR, 2.0),
                          ("reference", reference, REFERENCE_COLOR, 2.0)):
        if p is None:
            deletions.append(SceneEntityDeletion(timestamp=ts, id=eid))
        else:
            entities.append(hull(eid, p, c, th))
    if len(path) >= 2:
        entities.append(SceneEntity(timestamp=ts, frame_id=frame_id, id="path", lines=[
            LinePrimitive(pose=pose(), thickness=1.5, scale_invariant=True,
                          points=[Point3(x=a, y=b, z=0.0) for a, b in path],
                          color=color(PATH_COLOR))]))
    return SceneUpdate(deletions=deletions, entities=entities)
