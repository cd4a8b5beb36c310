"""The bridge against the running graph, through a WebSocket client speaking the Foxglove
protocol as the app does (real rclpy, real DDS, the bridge started by ``ros2 run``)."""
import array
import signal
import threading

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import Trigger

from csad_bringup import twin
from csad_bringup.graph import build_graph, run_lockstep
from csad_common import msgdefs
from csad_common.spin import make_executor
from csad_metrics import live_core as core
from csad_metrics.live import READER_NODE

from livegraph import BridgeProcess, SteppingGraph
from fgclient import FoxgloveClient
from test_layout import _layout, _named

# the bridge is a `ros2 run` process on DDS beside an in-process graph: a system test
pytestmark = pytest.mark.system


#: the default profile: lab2, CSAD's six thrusters and the allocator
PROFILE = "lab2"


def _graph(seed=1):
    return build_graph(PROFILE, overrides={"controller": {"law": "l1", "handling": "mrs"},
                                           "guidance": {"size_m": 0.5},
                                           "plant": {"seed": seed}})


def _stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def _controller_laws(client, sid):
    out = []
    for _t, payload in client.data.get(sid, []):
        for s in deserialize_message(payload, DiagnosticArray).status:
            if s.name == "csad/controller":
                out.append({kv.key: kv.value for kv in s.values}.get("law"))
    return out


def test_app_sees_every_topic_decodes_the_estimate_switches_the_law_and_sees_refusals(ros):
    nodes = _graph()
    published = {}
    est = nodes["estimator"]
    orig = est.pub_est.publish

    def record(msg):
        # the estimator publishes pre-serialized CDR (csad_common.fastsub) or a message
        raw = msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg)
        published[_stamp_ns(deserialize_message(bytes(raw), Odometry).header)] = bytes(raw)
        orig(msg)
    est.pub_est.publish = record
    bridge = BridgeProcess()
    graph = SteppingGraph(nodes).start()
    # the test's own reader of the graph: no parameter services (the bridge does not ask it)
    probe = rclpy.create_node("probe", start_parameter_services=False)
    client = None
    try:
        client = FoxgloveClient(bridge.port)
        client.wait(lambda: client.server_info, 10, "serverInfo")
        assert {"time", "parameters", "services"} <= set(client.server_info["capabilities"])

        # every topic of the graph is advertised, raw CDR with the bags' ros2msg schema
        def all_advertised():
            graph_topics = dict(probe.get_topic_names_and_types())
            return "/csad/state/estimate" in graph_topics and "/csad/control/tau" in \
                graph_topics and all(t in client.channels for t in graph_topics) and \
                graph_topics
        graph_topics = client.wait(all_advertised, 30, "advertisements of every graph topic")
        assert len(graph_topics) >= 12
        for topic, types in graph_topics.items():
            ch = client.channels[topic]
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == \
                ("cdr", "ros2msg", types[0]), topic
            assert ch["schema"] == msgdefs.definition(types[0]), topic
        scene = client.channels[core.SCENE_TOPIC]
        assert scene["schemaName"] == "foxglove.SceneUpdate"
        # the shipped layout's topics are all served live, with the graph's types
        named, scripts = _named(_layout())
        for topic in named:
            if topic in scripts:
                continue                             # computed in the app
            assert topic in client.channels, f"the layout's {topic} is not served"
            if topic not in core.BRIDGE_TOPICS:
                assert client.channels[topic]["schemaName"] == graph_topics[topic][0], topic

        # a topic is subscribed in ROS only while the app watches its channel
        def bridge_readers(topic):
            return sum(1 for i in probe.get_subscriptions_info_by_topic(topic)
                       if i.node_name in ("live", READER_NODE))
        # no channel watched: no reader of the bridge in the graph, /clock included (but for
        # /parameter_events, silent while nobody changes a parameter)
        client.pump(0.5)                             # several sends of the bridge
        data = [t for t in graph_topics if t != "/parameter_events"]
        assert {t: bridge_readers(t) for t in data} == {t: 0 for t in data}
        # state/estimate: the messages decode to what the estimator published
        sid = client.subscribe("/csad/state/estimate")
        client.wait(lambda: len(client.data[sid]) >= 30, 30, "30 state/estimate messages")
        assert bridge_readers("/csad/state/estimate") == 1
        assert bridge_readers("/clock") == 1             # the app's time, while it watches
        matched = 0
        for _t, payload in client.data[sid]:
            m = deserialize_message(payload, Odometry)
            ns = _stamp_ns(m.header)
            assert ns in published, f"an estimate never published, stamp {ns}"
            assert payload == published[ns]
            mine = deserialize_message(published[ns], Odometry)
            assert (m.pose.pose.position.x, m.pose.pose.position.y, m.twist.twist.angular.z) \
                == (mine.pose.pose.position.x, mine.pose.pose.position.y,
                    mine.twist.twist.angular.z)
            matched += 1
        assert matched >= 30
        # /clock drives the app's time; messages carry the simulated time
        client.wait(lambda: len(client.times) >= 5, 10, "Time frames")
        assert client.times == sorted(client.times) and client.times[-1] > 0
        assert client.times[-1] <= nodes["plant"].plant.t * 1e9 + 1
        log_times = [t for t, _ in client.data[sid]]
        assert log_times == sorted(log_times) and log_times[-1] < 10**12   # sim, not wall

        client.send(op="unsubscribe", subscriptionIds=[sid])
        client.wait(lambda: bridge_readers("/csad/state/estimate") == 0, 10,
                    "the bridge to drop its state/estimate subscription")

        # parameters: read, switch the law, see it on /diagnostics
        assert client.get_parameters(["/csad/controller.law"]) == {"/csad/controller.law": "l1"}
        # every parameter of every node, in one read: a node's empty lists (declared with a
        # type and no value, which rclpy's get_parameters refuses to name) as empty arrays of
        # their type, every node answering (no status: no node timed out or was skipped)
        n_status = len(client.statuses)
        every = client.get_parameters([], raw=True)
        assert every["/csad/controller.law"]["value"] == "l1"
        for name, node in nodes.items():
            fq = node.get_fully_qualified_name()
            mine = {k[len(fq) + 1:]: v.get("value") for k, v in every.items()
                    if k.startswith(fq + ".")}
            declared = node.list_parameters([], 0).names
            assert set(mine) == set(declared), name
            for param in declared:                   # the values the node holds
                try:
                    want = node.get_parameter(param).value
                except ParameterUninitializedException:
                    want = []                        # an empty list
                want = list(want) if isinstance(want, (list, tuple, array.array)) else want
                assert mine[param] == want, (name, param)
        empty = {k: v for k, v in every.items() if v.get("value") == []}
        assert empty, "lab2 declares empty lists (fault scripts): none came back"
        for k, v in empty.items():
            node_name, param = core.split_name(k)
            node = next(n for n in nodes.values() if n.get_fully_qualified_name() == node_name)
            assert node.describe_parameter(param).type == ParameterType.PARAMETER_DOUBLE_ARRAY
            assert v["type"] == "float64_array", (k, v)
        assert every["/csad/controller.nominal.gamma2"]["type"] == "float64_array"
        client.pump(0.5)
        assert client.statuses[n_status:] == []
        every = {k: v.get("value") for k, v in every.items()}
        # a node that never answers (never spun) costs only its own values, named in a status
        mute = rclpy.create_node("mute")
        try:
            n_status = len(client.statuses)
            for _ in range(5):                       # until the bridge has discovered /mute
                again = client.get_parameters([], timeout_s=30.0)
                client.pump(0.5)
                if len(client.statuses) > n_status:
                    break
            assert [s["message"] for s in client.statuses[n_status:]] == [
                "/mute did not answer within 5 s"]
            assert again == every
        finally:
            mute.destroy_node()
        diag = client.subscribe("/diagnostics")
        client.wait(lambda: "l1" in _controller_laws(client, diag), 30, "law l1 on /diagnostics")
        assert client.set_parameters({"/csad/controller.law": "npnv"}) == \
            {"/csad/controller.law": "npnv"}
        client.wait(lambda: "npnv" in _controller_laws(client, diag), 30,
                    "law npnv on /diagnostics")
        assert nodes["controller"].core.config.law == "npnv"

        # a refused value: the node's reason comes back, the law stays
        n_status = len(client.statuses)
        assert client.set_parameters({"/csad/controller.law": "l2"}) == \
            {"/csad/controller.law": "npnv"}
        client.wait(lambda: len(client.statuses) > n_status, 10, "a status for the refusal")
        refusal = client.statuses[n_status]
        assert refusal["level"] == 2
        assert refusal["message"].startswith("/csad/controller.law refused: unknown law 'l2'")
        assert nodes["controller"].core.config.law == "npnv"
        # bad input from the app: unknown names and wrong types, one line each, counted
        n_status = len(client.statuses)
        client.set_parameters({"/csad/controller.no_such": 1.0,
                               "/csad/controller.law": 3.0})
        client.wait(lambda: len(client.statuses) >= n_status + 2, 10, "two statuses")
        msgs = [s["message"] for s in client.statuses[n_status:]]
        assert "unknown parameter /csad/controller.no_such" in msgs
        assert "/csad/controller.law: expected a string, got 3.0" in msgs

        # gains: a number (an integer written for a float) and a list; out of range refused
        got = client.set_parameters({"/csad/controller.nominal.delta_p": 1,
                                     "/csad/controller.nominal.gamma2": [0.3, 0.3, 0.2]})
        assert got == {"/csad/controller.nominal.delta_p": 1.0,
                       "/csad/controller.nominal.gamma2": [0.3, 0.3, 0.2]}
        nominal = nodes["controller"].params.config.nominal
        assert nominal.delta_p == 1.0 and list(nominal.gamma2) == [0.3, 0.3, 0.2]
        n_status = len(client.statuses)
        assert client.set_parameters({"/csad/controller.nominal.delta_p": 500.0}) == \
            {"/csad/controller.nominal.delta_p": 1.0}
        client.wait(lambda: len(client.statuses) > n_status, 10, "a status for the range")
        assert client.statuses[n_status]["message"].startswith(
            "/csad/controller.nominal.delta_p refused: ")

        # a change made elsewhere (not through the app) reaches an app that subscribed
        client.send(op="subscribeParameterUpdates", parameterNames=["/csad/controller.law"])
        client.pump(0.2)
        from rclpy.parameter import Parameter
        assert nodes["controller"].set_parameters([Parameter("law", value="nplv")])[0].successful
        client.wait(lambda: any(p.get("name") == "/csad/controller.law" and
                                p.get("value") == "nplv"
                                for upd in client.param_updates for p in upd), 10,
                    "a parameter update for /csad/controller.law")

        # services: guidance stop / start through the app
        client.wait(lambda: {f"/csad/guidance/{s}" for s in ("start", "stop", "reset")}
                    <= set(client.services), 20, "guidance services")
        for pid, cfg in _layout()["configById"].items():    # the layout's buttons
            if pid.startswith("CallService!"):
                assert client.services[cfg["serviceName"]]["type"] == "std_srvs/srv/Trigger"
        svc = client.services["/csad/guidance/stop"]
        assert svc["type"] == "std_srvs/srv/Trigger"
        enc, payload = client.call_service("/csad/guidance/stop",
                                           serialize_message(Trigger.Request()))
        res = deserialize_message(payload, Trigger.Response)
        assert enc == "cdr" and res.success and res.message == "stopped: the target holds"
        res = deserialize_message(client.call_service(
            "/csad/guidance/start", serialize_message(Trigger.Request()))[1], Trigger.Response)
        assert res.success and "started" in res.message

        # the bridge's own scene: outline, path, target
        scene_sid = client.subscribe(core.SCENE_TOPIC)
        client.wait(lambda: any(b"ship" in p and b"target" in p and b"path" in p
                                for _t, p in client.data[scene_sid]), 20, "a scene update")
        assert graph.error is None
    except BaseException:
        bridge.stop(signal.SIGINT)
        print("bridge:", bridge.proc.returncode, bridge.stderr()[-3000:])
        raise
    finally:
        if client is not None:
            client.close()
        code, err = bridge.stop(signal.SIGINT)
        graph.stop()
        probe.destroy_node()
    assert code == 0, err
    assert "[live] stopped:" in err


class Watcher(threading.Thread):
    """An app that watches everything: connects to each bridge it is given, subscribes to every
    channel, counts the messages per bridge, reconnects to the next bridge when one dies."""

    def __init__(self):
        super().__init__(daemon=True)
        self.ports = []
        self.received = {}          # port -> messages
        self.stop_flag = threading.Event()
        self.error = None

    def run(self):
        done = set()
        try:
            while not self.stop_flag.is_set():
                todo = [p for p in self.ports if p not in done]
                if not todo:
                    self.stop_flag.wait(0.05)
                    continue
                port = todo[0]
                done.add(port)
                self._watch(port)
        except Exception as exc:  # noqa: BLE001 - reported by the test
            self.error = exc

    def _watch(self, port):
        from websockets.exceptions import ConnectionClosed
        client = FoxgloveClient(port)
        subscribed = set()
        self.received[port] = 0
        try:
            while not self.stop_flag.is_set():
                for topic in list(client.channels):
                    if topic not in subscribed:
                        client.subscribe(topic)
                        subscribed.add(topic)
                client.pump(0.05)
                # counted as they come (the lists are cut to keep the memory small)
                for v in client.data.values():
                    self.received[port] += len(v)
                    del v[:]
        except (ConnectionClosed, OSError):
            return                                   # the bridge died: next one
        finally:
            try:
                client.close()
            except Exception:  # noqa: BLE001
                pass


def test_bridge_killed_and_restarted_during_a_run_costs_the_run_nothing(ros):
    """The same seed with a bridge watched by an app, SIGKILLed at 5 s and a new one from
    10 s: the run completes, without a lockstep timeout, with the leg switches and metrics of
    the offline twin (as tests/system's graph-equals-twin test, 1e-6 relative)."""
    nodes = _graph(seed=7)
    watcher = Watcher()
    watcher.start()
    bridges = [BridgeProcess(timeout_s=180.0)]
    watcher.ports.append(bridges[0].port)
    state = {"phase": 0, "received_before_kill": 0}

    def until():
        t = nodes["plant"].plant.t
        if state["phase"] == 0 and t > 5.0 and watcher.received.get(bridges[0].port, 0) > 100:
            state["received_before_kill"] = watcher.received[bridges[0].port]
            bridges[0].kill()                        # SIGKILL: no goodbye to DDS
            state["phase"] = 1
        elif state["phase"] == 1 and t > 10.0:
            # a few seconds of wall time (more on a loaded machine), no sim time: the graph
            # waits in this callback
            bridges.append(BridgeProcess(timeout_s=180.0))
            watcher.ports.append(bridges[1].port)
            state["phase"] = 2
        return False
    ex = make_executor()
    try:
        assert run_lockstep(nodes, ex, max_wall_s=600, until=until)
    finally:
        watcher.stop_flag.set()
        watcher.join(timeout=10)
        code, err = bridges[-1].stop(signal.SIGTERM)
        for b in bridges:
            b.kill()
    assert state["phase"] == 2 and watcher.error is None
    assert state["received_before_kill"] > 100
    assert watcher.received.get(bridges[1].port, 0) > 100, "the second bridge served nothing"
    assert code == 0, err
    live = nodes["metrics"].summary
    assert live["completed"] and nodes["plant"].counts["timeouts"] == 0
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    r = twin.run(PROFILE, law="l1", handling="mrs", seed=7,
                 overrides={"guidance": {"size_m": 0.5}})
    assert r.completed
    assert [round(t * 100) for t in live["leg_switch_s"]] == r.leg_switch_steps
    for k in ("iae", "iaew", "iadc", "energy"):
        assert live["metrics"]["total"][k] == pytest.approx(r.metrics["total"][k], rel=1e-6)
