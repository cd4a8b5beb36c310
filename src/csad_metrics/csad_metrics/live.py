"""``ros2 run csad_metrics live [--host H] [--port P]``: the graph live in the Foxglove app.

A Foxglove WebSocket server (foxglove-sdk) in front of the ROS graph:

- every topic it discovers (any type, as the recorder does) is advertised as a ``cdr`` channel
  with its ``ros2msg`` schema (csad_common.msgdefs, the bags' definitions), so the app decodes
  it as it decodes our bags; a topic is subscribed in ROS only while a client subscribes to its
  channel (best effort, so a slow or killed bridge never holds a publisher back; latched topics
  reliable and transient-local, so their last value arrives): with no app watching, the bridge
  has no reader of the graph's data at all, not even of ``/clock`` (only of
  ``/parameter_events``, silent while nobody changes a parameter);
- what it costs (``live_core.LiveConfig``): its readers are never dispatched per message; at
  ``--send-hz`` (20 Hz of wall time) it takes what each reader holds: the newest message of a
  stream (history depth 1: a lockstep graph at hundreds of Hz wakes the bridge 20 times a
  second, DDS drops the rest), every message of an event topic (/diagnostics, latched topics);
  it runs reniced (``--nice``, 10) so the graph's nodes get the CPU first;
- ``/clock`` drives the Time capability (simulation) while a client watches a channel;
  messages are stamped with the newest ``/clock`` (0 before the first, as ROS time under
  use_sim_time; wall time in a graph without ``/clock``);
- the Parameters capability is the nodes' ROS parameters through the standard parameter
  services (``/csad/controller.law``: node, dot, parameter), asked by the ROS side of the
  bridge, every node at once (``Gateway``; the SDK's thread only waits, at most
  ``request_timeout_s``); an empty list is an empty array of its declared type; a refusal
  comes back with the node's reason as an error status in the app, the parameter keeps its
  value; a node that does not answer in time is named in a status, the others' values sent;
- the Services capability offers the graph's std_srvs/Trigger services (guidance's
  ``~/start``, ``~/stop``, ``~/reset``);
- its own channel ``/csad/live/scene`` (foxglove.SceneUpdate) draws the ship's outline at the
  estimate, its path, the target and the governed reference in ``map_ned``.

The same bridge runs in the recorder's process (``ros2 run csad_metrics record ... --live``,
what ``scripts/run_4corner.sh --live`` starts): its message source is then the recorder's own
deliveries through a tap (``live_core.Tap``, the same rules as its readers: the newest message
of a stream, every message of an event topic, /clock first), so an app watching adds no reader
to the graph; only the recorded topics are served (not /rosout, /parameter_events). One
implementation, two sources (:class:`ReaderSource`, ``live_core.Tap``); the standalone
``live`` stays for a graph without our recorder (or a bag replay).

Binds 127.0.0.1 unless ``--host`` says otherwise (with a warning: it exposes the graph).
Prints ``live: ws://HOST:PORT (open in Foxglove: ...)`` on start; SIGINT/SIGTERM end it cleanly.
``CSAD_LIVE_DEBUG=1`` shows the SDK's log (clients connecting, dropped messages).
"""
from __future__ import annotations

import argparse
import collections
import logging
import os
import signal
import sys
import threading
import time

import foxglove
import rclpy
from foxglove import MessageSchema, Parameter as FgParameter, ParameterType as FgType, Schema, \
    Service, ServiceSchema, StatusLevel
from foxglove.channels import SceneUpdateChannel
from foxglove.websocket import Capability
from rcl_interfaces.msg import Parameter as RosParameter, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, GetParameterTypes, \
    ListParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future

from csad_common.cli import split_ros_args
from csad_common.spin import make_executor, set_parent_death_signal, watch_parent
from csad_model.config import ConfigError

from . import live_core as core
from .live_core import LAYOUT, interface_class  # noqa: F401 - the bridge's public names
from .plot import SHIP_B, SHIP_L

#: The node holding the bridge's graph readers: never added to an executor (its readers are
#: read at the send rate, not dispatched per message).
READER_NODE = "live_readers"


def reader_qos(depth: int, latched: bool) -> QoSProfile:
    """Best effort, keep the last ``depth`` (a slow or killed bridge never holds a publisher
    back); a latched topic reliable and transient-local, so its last value arrives."""
    if latched:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _fg_parameter(name, type_code, value):
    """A foxglove Parameter from a ROS value (numbers keep their float type)."""
    v = core.from_ros(type_code, value)
    if v is None:
        return FgParameter(name)
    if type_code == core.DOUBLE:
        return FgParameter(name, value=v, type=FgType.Float64)
    if type_code == core.DOUBLE_ARRAY:
        return FgParameter(name, value=v, type=FgType.Float64Array)
    if type_code == core.BYTE_ARRAY:
        return FgParameter(name, value=v, type=FgType.ByteArray)
    return FgParameter(name, value=v)


def _ros_fields(pv: ParameterValue):
    return pv.type, getattr(pv, core.VALUE_FIELD[pv.type]) if pv.type in core.VALUE_FIELD \
        else None


class Gateway:
    """The app's parameter and service requests, answered through the nodes' standard services
    by the bridge's own node, on the ROS side (its executor's thread).

    The SDK calls back from its own threads and wants the answer as the callback's return
    value: the callback submits a job and waits for it (a threading wait with a deadline, never
    a ROS spin or service wait, and no SDK call from its thread: statuses are published from
    the ROS side). The ROS side runs the job with asynchronous requests and never blocks: every
    node at once, three rounds per node (the names; their types and descriptors; the values of
    those that have one). A parameter declared with a type and no value (an empty list: ROS 2
    keeps one so) is answered by no GetParameters request that names it (rclpy answers nothing
    at all then), so it is not asked for: it is an empty array of its declared type.
    """

    def __init__(self, node: Node, own_names, timeout_s: float, report, guard=None):
        self.node = node
        self.guard = guard or (lambda fn: fn)   # the bridge's containment of a bug
        self.timeout_s = timeout_s
        self.report = report                    # called on the ROS side only
        self.own = set(own_names)
        self.clients = {}
        self.queue: collections.deque = collections.deque()   # from the SDK's threads
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._spent_timers = []

    # ------------------------------------------------------------ the SDK's threads
    def _submit(self, kind: str, args):
        job = core.Job(kind, args)
        self.queue.append(job)
        self._wake()
        parts, errors = job.wait(self.timeout_s)
        if errors:
            self.post(lambda: self.report(errors))
        return parts, errors

    def post(self, fn):
        """Run ``fn()`` on the ROS side (from any thread)."""
        self.queue.append(fn)
        self._wake()

    def _wake(self):
        """The ROS side drains the queue at once: a task on the node's executor (create_task
        is thread-safe and wakes a waiting spin; the wheels' EventsExecutor has no guard
        conditions). A node in no executor yet answers nothing: the jobs time out."""
        ex = self.node.executor
        if ex is not None:
            ex.create_task(self.guard(self._drain))

    def get(self, names):
        """foxglove Parameters of ``names`` (every parameter of every node when empty) and the
        one-line errors of the names it could not read (reported)."""
        parts, errors = self._submit("get", list(names))
        return [_fg_parameter(core.join_name(node, n), t, v)
                for node in sorted(parts) for n, t, v in parts[node]], errors

    def set(self, params):
        """Set the app's parameters on their nodes; returns the values they hold afterwards
        and the errors (refusals with the node's reason, unknown names, wrong types)."""
        items = [(p.name, p.get_value()) for p in params]
        parts, errors = self._submit("set", items)
        return [_fg_parameter(core.join_name(node, n), t, v)
                for node in sorted(parts) for n, t, v in parts[node]], errors

    def call(self, srv_cls, name, payload: bytes) -> bytes:
        req = deserialize_message(payload, srv_cls.Request) if payload else srv_cls.Request()
        parts, errors = self._submit("call", (srv_cls, name, req))
        if name not in parts or errors:
            raise core.LiveError(errors[0] if errors else f"{name} did not answer")
        return parts[name]

    # ------------------------------------------------------------ the ROS side
    def _drain(self):
        for t in self._spent_timers:
            self.node.destroy_timer(t)
        self._spent_timers.clear()
        while self.queue:
            item = self.queue.popleft()
            if callable(item):
                item()
                continue
            try:
                getattr(self, "_start_" + item.kind)(item)
            except core.LiveError as exc:
                item.finish("request", [], [str(exc)])
            item.all_started()

    def nodes(self):
        """The graph's nodes that offer the parameter services (but the bridge's own)."""
        out = []
        for name, ns in self.node.get_node_names_and_namespaces():
            fq = ns.rstrip("/") + "/" + name
            if fq in self.own or name.startswith("_"):
                continue
            try:
                services = self.node.get_service_names_and_types_by_node(name, ns)
            except Exception:  # noqa: BLE001 - a node gone since the list: not asked
                continue
            if any(s == f"{fq}/list_parameters" for s, _types in services):
                out.append(fq)
        return sorted(set(out))

    def _start_get(self, job):
        if job.args:
            for node, params in core.group_by_node(job.args).items():
                self._part(job, node, self._read(node, params))
        else:
            for node in self.nodes():
                self._part(job, node, self._read(node, None))

    def _start_set(self, job):
        by_node: dict[str, list] = {}
        bad = []
        for name, value in job.args:
            try:
                node, param = core.split_name(name)
            except core.LiveError as exc:
                bad.append(str(exc))
                continue
            by_node.setdefault(node, []).append((param, value))
        if bad:
            job.finish("request", [], bad)
        for node, items in by_node.items():
            self._part(job, node, self._set(node, items))

    def _start_call(self, job):
        srv_cls, name, req = job.args

        def call():
            res, = yield [self._request(srv_cls, name, req)]
            if res is None:
                raise core.LiveError(f"no service {name}")
            return serialize_message(res), []
        self._part(job, name, call())

    def _part(self, job, key, gen):
        """Run ``gen`` (a step of ``job``) to its end; its (value, errors) is ``key``'s part."""
        job.start(key)

        def done(value, errors):
            job.finish(key, value, errors)

        def step(responses):
            if job.abandoned:
                # the app was told this part did not answer: send it nothing more (a set
                # sent after that would change a node behind the app's back)
                gen.close()
                return
            try:
                futures = gen.send(responses)
            except StopIteration as stop:
                done(*stop.value)
                return
            except core.LiveError as exc:
                done([], [str(exc)])
                return
            except Exception as exc:  # noqa: BLE001 - a bug must not end the bridge: reported
                self.node.get_logger().error(f"{key}: {type(exc).__name__}: {exc}")
                done([], [f"{key}: internal error: {exc}"])
                return
            left = [len(futures)]

            def arrived(_future):
                left[0] -= 1
                if left[0] == 0:
                    step([f.result() if f.exception() is None else None for f in futures])
            for f in futures:
                f.add_done_callback(arrived)
        step(None)

    def _client(self, srv, name):
        key = (srv, name)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv, name)
        return self.clients[key]

    def _request(self, srv, name, request) -> Future:
        """A future of the response of service ``name`` to ``request``: sent as soon as the
        service is there (None when it is not within the deadline); no waiting here."""
        cli = self._client(srv, name)
        out = Future()

        def send():
            cli.call_async(request).add_done_callback(self.guard(
                lambda f: out.set_result(f.result() if f.exception() is None else None)))
        if cli.service_is_ready():
            send()
            return out
        end = time.monotonic() + self.timeout_s

        def poll():
            ready = cli.service_is_ready()
            if ready or time.monotonic() > end:
                timer.cancel()
                self._spent_timers.append(timer)
                send() if ready else out.set_result(None)
        timer = self.node.create_timer(0.02, self.guard(poll), clock=self.steady)
        return out

    def _names(self, node):
        res, = yield [self._request(ListParameters, f"{node}/list_parameters",
                                    ListParameters.Request(depth=0))]
        if res is None:
            raise core.LiveError(f"no service {node}/list_parameters")
        return list(res.result.names)

    def _read(self, node, names, declared=None):
        """([(name, type, value)], errors) of ``names`` on ``node`` (every parameter when None;
        an undeclared name is not set, with an error)."""
        if declared is None:
            declared = set((yield from self._names(node)))
        if names is None:
            names = sorted(declared)
        known = [n for n in names if n in declared]
        errors = [f"unknown parameter {core.join_name(node, n)}" for n in names
                  if n not in declared]
        rows = {n: (core.NOT_SET, None) for n in names}
        if known:
            types, descs = yield [
                self._request(GetParameterTypes, f"{node}/get_parameter_types",
                              GetParameterTypes.Request(names=known)),
                self._request(DescribeParameters, f"{node}/describe_parameters",
                              DescribeParameters.Request(names=known))]
            if types is None or len(types.types) != len(known) or descs is None or \
                    len(descs.descriptors) != len(known):
                raise core.LiveError(f"{node} did not describe its parameters")
            # NOT_SET here: declared with a type and no value (the node's empty lists)
            unset = {n: d.type for n, t, d in zip(known, types.types, descs.descriptors)
                     if t == core.NOT_SET}
            valued = [n for n in known if n not in unset]
            if valued:
                res, = yield [self._request(GetParameters, f"{node}/get_parameters",
                                            GetParameters.Request(names=valued))]
                if res is None or len(res.values) != len(valued):
                    raise core.LiveError(f"{node}/get_parameters answered no values")
                rows.update((n, _ros_fields(v)) for n, v in zip(valued, res.values))
            rows.update((n, core.unset_value(t)) for n, t in unset.items())
        return [(n, *rows[n]) for n in names], errors

    def _set(self, node, items):
        """Set ``items`` [(name, app value)] on ``node``: ([(name, type, value)] afterwards,
        errors)."""
        declared = set((yield from self._names(node)))
        errors = [f"unknown parameter {core.join_name(node, n)}" for n, _ in items
                  if n not in declared]
        known = [(n, v) for n, v in items if n in declared]
        if not known:
            return [(n, core.NOT_SET, None) for n, _ in items], errors
        descs, = yield [self._request(DescribeParameters, f"{node}/describe_parameters",
                                      DescribeParameters.Request(names=[n for n, _ in known]))]
        if descs is None or len(descs.descriptors) != len(known):
            raise core.LiveError(f"{node} did not describe its parameters")
        send = []
        for (name, value), d in zip(known, descs.descriptors):
            full = core.join_name(node, name)
            try:
                pv = ParameterValue(type=d.type)
                setattr(pv, core.VALUE_FIELD.get(d.type, "string_value"),
                        core.to_ros(full, value, d.type))
                send.append(RosParameter(name=name, value=pv))
            except core.LiveError as exc:
                errors.append(str(exc))
        if send:
            res, = yield [self._request(SetParameters, f"{node}/set_parameters",
                                        SetParameters.Request(parameters=send))]
            if res is None:
                raise core.LiveError(f"no service {node}/set_parameters")
            for p, r in zip(send, res.results):
                if not r.successful:
                    errors.append(f"{core.join_name(node, p.name)} refused: {r.reason}")
        rows, _unknown = yield from self._read(node, [n for n, _ in items], declared)
        return rows, errors


class _Listener:
    """The SDK's server listener: parameters to the gateway, the rest ignored."""

    def __init__(self, bridge):
        self.bridge = bridge

    def on_subscribe(self, client, channel):
        self.bridge.poke()

    def on_unsubscribe(self, client, channel):
        self.bridge.poke()

    def on_client_advertise(self, client, channel):
        return None

    def on_client_unadvertise(self, client, client_channel_id):
        return None

    def on_message_data(self, client, client_channel_id, data):
        return None

    # the SDK's thread waits here for the ROS side (Gateway); it calls no SDK method itself
    def on_get_parameters(self, client, param_names, request_id=None):
        return self.bridge.gateway.get(param_names)[0]

    def on_set_parameters(self, client, parameters, request_id=None):
        return self.bridge.gateway.set(parameters)[0]

    def on_parameters_subscribe(self, param_names):
        with self.bridge.lock:
            self.bridge.param_subs.update(param_names)

    def on_parameters_unsubscribe(self, param_names):
        with self.bridge.lock:
            self.bridge.param_subs.difference_update(param_names)

    def on_connection_graph_subscribe(self):
        return None

    def on_connection_graph_unsubscribe(self):
        return None


class ReaderSource:
    """The bridge's messages from readers of its own (standalone ``live``: any graph, a bag
    replay): a ROS subscription per watched topic on a node in no executor (never dispatched
    per message; :meth:`take` takes what each holds at the send rate)."""

    def __init__(self, bridge):
        self.bridge = bridge
        self.subs = {}              # topic -> ROS subscription (on the reader node)
        self.readers = Node(READER_NODE, start_parameter_services=False)

    def own_names(self):
        return [self.readers.get_fully_qualified_name()]

    def serves(self, topic: str) -> bool:
        return True

    def follow(self, want) -> set:
        """Readers for exactly the ``want`` topics; returns the topics it reads."""
        b = self.bridge
        for topic in set(want) - set(self.subs):
            _ch, _spec, cls = b.channels[topic]
            infos = b.get_publishers_info_by_topic(topic)
            latched = core.is_latched(
                "transient_local" if i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                else "volatile" for i in infos)
            qos = reader_qos(core.reader_depth(topic, latched, b.config), latched)
            # no callback runs: the reader node is in no executor, take() takes its messages
            self.subs[topic] = self.readers.create_subscription(
                cls, topic, lambda _data: None, qos, raw=True)
        for topic in set(self.subs) - set(want):
            self.readers.destroy_subscription(self.subs.pop(topic))
        return set(self.subs)

    def take(self):
        """(topic, message) of what each reader holds, in core.send_order."""
        for topic in core.send_order(self.subs):
            sub = self.subs[topic]
            with sub.handle:
                while True:
                    taken = sub.handle.take_message(sub.msg_type, True)
                    if taken is None:
                        break
                    yield topic, taken[0]

    def close(self):
        self.follow(())
        self.readers.destroy_node()


class LiveBridge(Node):
    """The Foxglove server in front of the graph. Its messages come from ``source``: its own
    readers (None: :class:`ReaderSource`, the standalone ``live``) or the recorder's
    deliveries (a :class:`csad_metrics.live_core.Tap`: ``record --live``, no reader added to
    the graph; only the recorded topics are served). ``contain_errors``: an exception in one
    of its callbacks is counted (``counts['internal']``) and logged instead of raised (in the
    recorder's process, where it must never end the recording)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, ns: str = "/csad",
                 config: core.LiveConfig | None = None, source=None,
                 contain_errors: bool = False, **kwargs):
        super().__init__("live", **kwargs)
        self.config = config = config or core.LiveConfig()
        self.ns = ns.rstrip("/")
        self.lock = threading.Lock()
        self.counts = {"messages": 0, "errors": 0, "channels": 0, "unservable": 0,
                       "internal": 0}
        self.errors: list[str] = []
        self.contain_errors = contain_errors
        self.cpu_s = 0.0            # CPU time of its callbacks (on the executor's thread)
        self.param_subs: set[str] = set()
        self.channels = {}          # topic -> (foxglove Channel, ChannelSpec)
        self.source = ReaderSource(self) if source is None else source
        self.followed: set[str] = set()     # the topics the source keeps for the app
        self.unservable = {}        # topic -> reason
        self.fg_services = {}          # name -> type
        self.clock_ns = None
        self._sent_ns = None
        self.latest = {}            # scene input key -> raw message
        self.scene_topics = {f"{self.ns}/{v}": k for k, v in core.SCENE_INPUTS.items()}
        self.trail = core.Trail()
        self.outline = core.outline_body(SHIP_L, SHIP_B)
        own = [self.get_fully_qualified_name()]
        if hasattr(self.source, "own_names"):
            own += self.source.own_names()
        self.gateway = Gateway(self, own, config.request_timeout_s, self.report,
                               guard=self._guard)
        self.ctx = foxglove.Context()
        self.server = foxglove.start_server(
            name="csad-dp", host=host, port=port, context=self.ctx,
            capabilities=[Capability.Time, Capability.Parameters, Capability.Services],
            server_listener=_Listener(self), supported_encodings=[core.ENCODING])
        self.scene = SceneUpdateChannel(core.SCENE_TOPIC, context=self.ctx)
        from nav_msgs.msg import Odometry
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        self._scene_types = {"estimate": Odometry, "target": MultiDOFJointTrajectory,
                             "reference": MultiDOFJointTrajectory}
        # always: no traffic while nobody changes a parameter, and a reader made when the app
        # subscribes would miss the changes made while DDS matches it
        self.create_subscription(interface_class("rcl_interfaces/msg/ParameterEvent"),
                                 "/parameter_events", self._guard(self._on_parameter_event),
                                 100)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discover()
        self.create_timer(config.discovery_period_s, self._guard(self._discover), clock=steady)
        self.create_timer(1.0 / config.send_hz, self._guard(self._send), clock=steady)
        self.create_timer(1.0 / config.scene_hz, self._guard(self._publish_scene),
                          clock=steady)

    def _guard(self, fn):
        """``fn`` as a callback, its CPU time (of the thread that runs it) added to
        ``cpu_s``; with ``contain_errors`` an exception is counted and logged (the first
        ones, then every 100th), never raised into the executor."""
        contain = self.contain_errors

        def guarded(*args):
            c0 = time.thread_time()
            try:
                return fn(*args)
            except Exception as exc:  # noqa: BLE001 - a bug of the view must not end the host
                if not contain:
                    raise
                self.counts["internal"] += 1
                n = self.counts["internal"]
                if n <= 5 or n % 100 == 0:
                    self.get_logger().error(f"live view: {getattr(fn, '__name__', fn)}: "
                                            f"{type(exc).__name__}: {exc} ({n} so far)")
            finally:
                self.cpu_s += time.thread_time() - c0
        return guarded

    # ---------------------------------------------------------------- graph -> channels
    @property
    def port(self) -> int:
        return self.server.port

    def poke(self):
        """A client (un)subscribed a channel: the readers follow at the next send (at most
        1 / send_hz later); nothing to do from the SDK's thread."""

    def report(self, errors):
        """Bad input from the app: counted, logged in one line, shown in the app."""
        for e in errors:
            self.counts["errors"] += 1
            self.errors.append(e)
            self.get_logger().warning(e)
            self.server.publish_status(e, StatusLevel.Error)

    def _discover(self):
        seen = set()
        for topic, types in self.get_topic_names_and_types():
            seen.add(topic)
            if topic in self.channels or topic in self.unservable or \
                    not self.source.serves(topic):
                continue
            try:
                spec = core.channel_spec(topic, types[0])
                cls = interface_class(types[0])
            except Exception as exc:  # noqa: BLE001 - a type without a definition, reported
                self.unservable[topic] = str(exc)
                self.counts["unservable"] += 1
                self.get_logger().warning(f"cannot serve {topic} ({types[0]}): {exc}")
                continue
            ch = foxglove.Channel(topic, message_encoding=spec.encoding, context=self.ctx,
                                  schema=Schema(name=spec.type_name,
                                                encoding=spec.schema_encoding,
                                                data=spec.schema.encode()))
            self.channels[topic] = (ch, spec, cls)
            self.counts["channels"] += 1
        gone = [t for t in self.channels if t not in seen]
        for topic in gone:
            self.channels.pop(topic)[0].close()
        if gone:
            self._reconcile()
        self._discover_services()

    def _discover_services(self):
        found = {name: types[0] for name, types in self.get_service_names_and_types()
                 if types and types[0] in core.SERVICE_TYPES}
        gone = [n for n in self.fg_services if n not in found]
        if gone:
            self.server.remove_services([n for n in gone if self.fg_services[n] is not None])
            for n in gone:
                self.fg_services.pop(n)
        new = []
        for name, type_name in found.items():
            if name in self.fg_services:
                continue
            try:
                req, res = core.service_definition(type_name)
                srv_cls = interface_class(type_name)
            except Exception as exc:  # noqa: BLE001 - reported once, not offered
                self.fg_services[name] = None
                self.get_logger().warning(f"cannot offer {name} ({type_name}): {exc}")
                continue
            schema = ServiceSchema(
                name=type_name,
                request=MessageSchema(encoding=core.ENCODING, schema=Schema(
                    name=type_name + "_Request", encoding=core.SCHEMA_ENCODING,
                    data=req.encode())),
                response=MessageSchema(encoding=core.ENCODING, schema=Schema(
                    name=type_name + "_Response", encoding=core.SCHEMA_ENCODING,
                    data=res.encode())))
            new.append(Service(name, schema=schema, handler=self._service_handler(
                srv_cls, name)))
            self.fg_services[name] = type_name
        if new:
            self.server.add_services(new)

    def _service_handler(self, srv_cls, name):
        def handle(request):                   # on the SDK's thread: the error is reported
            return self.gateway.call(srv_cls, name, request.payload)
        return handle

    def _wanted(self):
        """The topics an app watches (their channels, or the scene's inputs)."""
        want = set()
        for topic, (ch, _spec, _cls) in self.channels.items():
            if ch.has_sinks():
                want.add(topic)
        if self.scene.has_sinks():
            want.update(t for t in self.scene_topics if t in self.channels)
        return want

    def _reconcile(self):
        """The source follows exactly the watched topics (none while no app watches)."""
        want = self._wanted()
        if want:                                       # an app watches: /clock is its time
            want.update(t for t in ("/clock",) if t in self.channels)
        followed = self.source.follow(want)
        for topic in self.followed - followed:
            if topic in self.scene_topics:
                self.latest.pop(self.scene_topics[topic], None)
        self.followed = followed

    def _send(self):
        """At ``send_hz``: the source follows the watched topics, then what it holds goes to
        the app (/clock first, its newest time to the Time capability)."""
        self._reconcile()
        for topic, data in self.source.take():
            self._on_msg(topic, data)
        self._broadcast_time()

    def _broadcast_time(self):
        """The app's time: the newest /clock, once per send (a lockstep run ticks /clock at
        hundreds of Hz: every tick would flood a client's control queue)."""
        if self.clock_ns is None or self.clock_ns == self._sent_ns:
            return
        self.server.broadcast_time(self.clock_ns)
        self._sent_ns = self.clock_ns

    def _now_ns(self):
        """Simulated time where the graph has a /clock (0 until the first one arrives, as ROS
        time under use_sim_time), else wall time."""
        if self.clock_ns is not None:
            return self.clock_ns
        return 0 if "/clock" in self.channels else time.time_ns()

    def _on_msg(self, topic, data: bytes):
        if topic == "/clock":
            try:
                self.clock_ns = core.clock_ns(data)
            except ValueError:
                pass
        key = self.scene_topics.get(topic)
        if key is not None:
            self.latest[key] = data
        entry = self.channels.get(topic)
        if entry is not None:
            entry[0].log(data, log_time=self._now_ns())
            self.counts["messages"] += 1

    # ---------------------------------------------------------------- parameters
    def _on_parameter_event(self, event):
        with self.lock:
            subs = set(self.param_subs)
        if not subs:
            return
        out = []
        for p in list(event.new_parameters) + list(event.changed_parameters):
            name = core.join_name(event.node, p.name)
            if name in subs:
                t, v = _ros_fields(p.value)
                out.append(_fg_parameter(name, t, v))
        if out:
            self.server.publish_parameter_values(out)

    # ---------------------------------------------------------------- the scene
    def _pose_of(self, key):
        data = self.latest.get(key)
        if data is None:
            return None
        msg = deserialize_message(data, self._scene_types[key])
        if key == "estimate":
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            return p.x, p.y, core.yaw_of(q.x, q.y, q.z, q.w)
        if not msg.points or not msg.points[0].transforms:
            return None
        tr = msg.points[0].transforms[0]
        q = tr.rotation
        return tr.translation.x, tr.translation.y, core.yaw_of(q.x, q.y, q.z, q.w)

    def _publish_scene(self):
        if not self.scene.has_sinks():
            return
        vessel = self._pose_of("estimate")
        if vessel is not None:
            self.trail.add(vessel[0], vessel[1])
        self.scene.log(core.scene_update(self._now_ns(), "map_ned", vessel=vessel,
                                         path=self.trail.points,
                                         target=self._pose_of("target"),
                                         reference=self._pose_of("reference"),
                                         outline=self.outline),
                       log_time=self._now_ns())

    def close(self):
        self.server.stop()
        if hasattr(self.source, "close"):
            self.source.close()
        else:
            self.source.follow(())


def address_line(host: str, port: int, url: str | None, who: str = "live") -> str:
    """The line a run script shows: ``<who>: ws://HOST:PORT (open in Foxglove: ...)``."""
    where = url or "Open connection > Foxglove WebSocket"
    return f"{who}: ws://{host}:{port} (open in Foxglove: {where}; layout {LAYOUT})"


def main(argv=None):
    argv = sys.argv if argv is None else argv
    user, ros_args = split_ros_args(argv[1:])
    ap = argparse.ArgumentParser(prog="live", description="Serve the ROS graph to the "
                                 "Foxglove app (WebSocket, foxglove-sdk).")
    ap.add_argument("--host", default="127.0.0.1",
                    help="address to bind (default 127.0.0.1; another one exposes the graph)")
    ap.add_argument("--port", type=int, default=8765, help="port (0: any free port)")
    ap.add_argument("--ns", default="/csad", help="the graph's namespace (for the scene)")
    defaults = core.LiveConfig()
    ap.add_argument("--send-hz", type=float, default=defaults.send_hz,
                    help="rate the watched topics are read and sent to the app (Hz of wall "
                    f"time; default {defaults.send_hz:g}: a stream sends its newest message)")
    ap.add_argument("--nice", type=int, default=defaults.nice,
                    help=f"niceness added to the bridge (default {defaults.nice}; 0: none)")
    args = ap.parse_args(user)
    try:
        config = core.live_config({"send_hz": args.send_hz, "nice": args.nice})
    except ConfigError as exc:
        ap.error(str(exc))
    if config.nice:
        os.nice(config.nice)                   # the graph's nodes first on a busy machine
    warning = core.exposure_warning(args.host)
    if warning:
        print(warning, file=sys.stderr)
    if os.environ.get("CSAD_LIVE_DEBUG"):      # the SDK's own log (connections, drops)
        logging.basicConfig(level=logging.DEBUG)
        foxglove.set_log_level(logging.DEBUG)
    rclpy.init(args=[argv[0]] + ros_args)
    stop = {"flag": False}

    def on_signal(signum, _frame):
        stop["flag"] = True
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    # the bridge ends with the run that started it (scripts/run_4corner.sh --live)
    set_parent_death_signal()
    watch_parent()
    node = None
    ex = None
    code = 0
    try:
        node = LiveBridge(host=args.host, port=args.port, ns=args.ns, config=config)
        print(address_line(args.host, node.port, node.server.app_url()), flush=True)
        ex = make_executor()
        ex.add_node(node)
        while not stop["flag"] and rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    except Exception as exc:  # noqa: BLE001 - a bridge that cannot start says why
        print(f"[live] fatal: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            if ex is not None:
                ex.remove_node(node)
            node.close()
            node.destroy_node()
            print(f"[live] stopped: {node.counts['messages']} messages served, "
                  f"{node.counts['errors']} errors", file=sys.stderr)
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
