"""The live view served from the recorder's process (issue 14: ``ros2 run csad_metrics record
--live``) against the running graph, through a WebSocket client speaking the Foxglove protocol
as the app does: every recorded topic advertised with its schema, the estimate decoding to the
published values, with no reader of the view in the graph, the ``law`` parameter set and seen
on /diagnostics, a refusal's reason; the recording closes cleanly."""
import signal

import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message

from csad_common import msgdefs
from csad_common.bag import BagReader
from csad_common.ready import RECORDER_SKIP
from csad_metrics import live_core as core

from fgclient import FoxgloveClient
from livegraph import RECORDER_ADDRESS, BridgeProcess, SteppingGraph
from test_live_bridge import _controller_laws, _graph, _stamp_ns

# the recorder is a `ros2 run` process on DDS beside an in-process graph: a system test
pytestmark = pytest.mark.system


def test_the_recorder_serves_the_app_with_no_reader_of_its_own(ros, tmp_path):
    nodes = _graph()
    published = {}
    est = nodes["estimator"]
    orig = est.pub_est.publish

    def keep(msg):
        raw = msg if isinstance(msg, (bytes, bytearray)) else serialize_message(msg)
        published[_stamp_ns(deserialize_message(bytes(raw), Odometry).header)] = bytes(raw)
        orig(msg)
    est.pub_est.publish = keep
    bag = tmp_path / "bag"
    rec = BridgeProcess(cmd=["ros2", "run", "csad_metrics", "record", "-o", str(bag), "--live",
                             "--live-port", "0", "--ros-args", "-r", "__ns:=/csad",
                             "-p", "use_sim_time:=true"], address=RECORDER_ADDRESS)
    graph = SteppingGraph(nodes).start()
    probe = rclpy.create_node("probe", start_parameter_services=False)
    client = None
    try:
        client = FoxgloveClient(rec.port)
        client.wait(lambda: client.server_info, 10, "serverInfo")
        assert {"time", "parameters", "services"} <= set(client.server_info["capabilities"])

        def recorded_advertised():
            topics = {t: ty for t, ty in probe.get_topic_names_and_types()
                      if t not in RECORDER_SKIP}
            return "/csad/state/estimate" in topics and "/csad/control/tau" in topics and \
                all(t in client.channels for t in topics) and topics
        topics = client.wait(recorded_advertised, 30, "advertisements of every recorded topic")
        assert len(topics) >= 12
        for topic, types in topics.items():
            ch = client.channels[topic]
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == \
                ("cdr", "ros2msg", types[0]), topic
            assert ch["schema"] == msgdefs.definition(types[0]), topic
        assert client.channels[core.SCENE_TOPIC]["schemaName"] == "foxglove.SceneUpdate"

        sid = client.subscribe("/csad/state/estimate")
        client.wait(lambda: len(client.data[sid]) >= 30, 30, "30 state/estimate messages")
        # the view adds no reader: the recorder's own are the only ones of its process (on
        # /clock two: its recording subscription and rclpy's time source under use_sim_time)
        for t, n in (("/csad/state/estimate", 1), ("/clock", 2)):
            names = [i.node_name for i in probe.get_subscriptions_info_by_topic(t)]
            assert "live" not in names and names.count("recorder") == n, (t, names)
        for _t, payload in client.data[sid]:
            ns = _stamp_ns(deserialize_message(payload, Odometry).header)
            assert payload == published[ns], f"an estimate never published, stamp {ns}"
        client.wait(lambda: len(client.times) >= 3, 10, "Time frames")
        assert client.times == sorted(client.times) and client.times[-1] > 0

        # parameters: the law switched through the app, seen on /diagnostics; a refusal
        assert client.get_parameters(["/csad/controller.law"]) == {"/csad/controller.law": "l1"}
        diag = client.subscribe("/diagnostics")
        client.wait(lambda: "l1" in _controller_laws(client, diag), 30, "law l1 on /diagnostics")
        assert client.set_parameters({"/csad/controller.law": "npnv"}) == \
            {"/csad/controller.law": "npnv"}
        client.wait(lambda: "npnv" in _controller_laws(client, diag), 30,
                    "law npnv on /diagnostics")
        n_status = len(client.statuses)
        assert client.set_parameters({"/csad/controller.law": "l2"}) == \
            {"/csad/controller.law": "npnv"}
        client.wait(lambda: len(client.statuses) > n_status, 10, "a status for the refusal")
        assert client.statuses[n_status]["message"].startswith(
            "/csad/controller.law refused: unknown law 'l2'")
        assert nodes["controller"].core.config.law == "npnv"
        assert graph.error is None
    except BaseException:
        rec.stop(signal.SIGINT)
        print("recorder:", rec.proc.returncode, rec.stderr()[-3000:])
        raise
    finally:
        if client is not None:
            client.close()
        graph.stop()
        code, err = rec.stop(signal.SIGINT)
        probe.destroy_node()
    assert code == 0, err
    assert "live view stopped:" in err and "0 internal errors, 0 tap errors" in err, err
    names = {m.topic for m in BagReader(bag).messages()}
    assert "/csad/state/estimate" in names and "/clock" in names
