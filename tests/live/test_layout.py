"""The shipped Foxglove layout (config/foxglove/csad_dp.json): valid JSON in the app's layout
format, every panel it names laid out, and every topic its panels name present in a default
run's bag (a short run of the graph with the recorder, lab2 with L1 and MRS), with the message
fields its plots name present in the topic's type."""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from csad_bringup.graph import build_graph, run_lockstep
from csad_common.spin import make_executor
from csad_metrics import live_core as core
from csad_metrics.live_core import LAYOUT, interface_class

ROOT = Path(__file__).resolve().parents[2]
PATH = ROOT / LAYOUT
SCRIPT_PREFIX = "/studio_script/"


def _layout():
    return json.loads(PATH.read_text())


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node["first"]) + _panel_ids(node["second"])


def _split_path(path):
    """'/csad/metrics.data[0]' -> ('/csad/metrics', ['data[0]'])."""
    dot = path.index(".")
    return path[:dot], path[dot + 1:].split(".")


def _named(doc):
    """{topic: [field paths]} named by the panels, and the user scripts' {output: source}."""
    named: dict[str, list] = {}
    for pid, cfg in doc["configById"].items():
        kind = pid.split("!")[0]
        if kind == "3D":
            for t in cfg["topics"]:
                named.setdefault(t, [])
        elif kind == "Plot":
            for s in cfg["paths"]:
                topic, fields = _split_path(s["value"])
                named.setdefault(topic, []).append(fields)
        elif kind == "DiagnosticSummary":
            named.setdefault(cfg["topicToRender"], [])
    scripts = {}
    for node in doc["userNodes"].values():
        src = node["sourceCode"]
        out = re.search(r'export const output = "([^"]+)"', src).group(1)
        inputs = re.findall(r'"([^"]+)"', re.search(r"export const inputs = \[([^\]]*)\]",
                                                   src).group(1))
        scripts[out] = src
        for t in inputs:
            named.setdefault(t, [])
    return named, scripts


def _field_type_ok(type_name, fields):
    """Walk ``fields`` (with [i] indexes) through the message type; True at a number."""
    cls = interface_class(type_name)
    for i, f in enumerate(fields):
        name = f.split("[")[0]
        types = cls.get_fields_and_field_types()
        if name not in types:
            return False
        t = types[name]
        if "[" in f:
            m = re.match(r"sequence<(.+?)(?:, \d+)?>$", t) or re.match(r"(.+?)\[\d*\]$", t)
            if not m:
                return False
            t = m.group(1)
        if "/" in t:
            pkg, n = t.split("/")
            cls = interface_class(f"{pkg}/msg/{n}")
        else:
            return i == len(fields) - 1 and t in ("double", "float", "int32", "uint32",
                                                   "int64", "uint64", "int8", "uint8",
                                                   "int16", "uint16", "boolean")
    return False


@pytest.mark.core
def test_layout_is_the_apps_format_and_lays_out_every_panel():
    doc = _layout()
    assert set(doc) >= {"configById", "layout", "globalVariables", "userNodes"}
    ids = _panel_ids(doc["layout"])
    assert sorted(ids) == sorted(doc["configById"]) and len(set(ids)) == len(ids)
    kinds = [i.split("!")[0] for i in ids]
    for want in ("3D", "Plot", "DiagnosticSummary", "Parameters", "CallService"):
        assert want in kinds, want
    assert kinds.count("Plot") >= 3
    services = {c["serviceName"] for i, c in doc["configById"].items()
                if i.startswith("CallService!")}
    assert services == {"/csad/guidance/start", "/csad/guidance/stop", "/csad/guidance/reset"}
    # the 3D panel draws in map_ned, with the bridge's scene (outline, path, target, reference)
    three = doc["configById"]["3D!csad_map"]
    assert three["followTf"] == "map_ned" and core.SCENE_TOPIC in three["topics"]


#: The app's panel types (the layout's "Type!id" ids) and the SDK's model of each one's settings
#: (foxglove.layouts, generated from the app's layout schema; its version is in the module's
#: header): a key the schema does not know is one the app ignores or refuses.
def _schema_keys(name):
    import dataclasses

    import foxglove.layouts as fl
    cls = getattr(fl, name)
    required = {f.name: "" for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    # the model's own field -> JSON key table (a private method; the test's only use of it)
    return set(cls(**required)._to_dict())


#: keys of the app's own in a panel's settings (the title set in the app), beside the schema's
APP_KEYS = {"foxglovePanelTitle"}


@pytest.mark.core
def test_every_setting_of_every_panel_is_one_the_apps_layout_schema_knows():
    doc = _layout()
    checked = set()

    def known(where, got: dict, model: str):
        extra = set(got) - _schema_keys(model) - APP_KEYS
        assert not extra, f"{where}: {sorted(extra)} not in the app's {model}"
        checked.add(model)
    for pid, cfg in doc["configById"].items():
        kind = pid.split("!")[0]
        if kind == "3D":
            known(pid, cfg, "ThreeDeeConfig")
            known(f"{pid} camera", cfg["cameraState"], "ThreeDeeCameraState")
            known(f"{pid} scene", cfg["scene"], "BaseRendererSceneSettings")
            known(f"{pid} transforms", cfg["transforms"], "BaseRendererTransforms")
            known(f"{pid} publish", cfg["publish"], "ThreeDeePublishSettings")
            for lid, layer in cfg["layers"].items():
                assert layer["layerId"] == "foxglove.Grid", lid
                known(f"{pid} layer {lid}", layer, "BaseRendererGridLayerSettings")
            for topic, settings in cfg["topics"].items():
                model = "BaseRendererSceneUpdateTopicSettings" if topic == core.SCENE_TOPIC \
                    else "BaseRendererPoseTopicSettings"
                known(f"{pid} {topic}", settings, model)
        elif kind == "Plot":
            known(pid, cfg, "PlotConfig")
            for s in cfg["paths"]:
                known(f"{pid} {s['value']}", s, "PlotSeries")
        elif kind == "DiagnosticSummary":
            known(pid, cfg, "DiagnosticsSummaryConfig")
        elif kind == "CallService":
            known(pid, cfg, "ServiceCallConfig")
        elif kind == "Parameters":                      # no settings but its title
            assert set(cfg) <= APP_KEYS, pid
        else:
            raise AssertionError(f"{pid}: a panel type this test does not know")
    for node in doc["userNodes"].values():
        known("user script", node, "UserScript")
    assert {"ThreeDeeConfig", "PlotConfig", "PlotSeries", "DiagnosticsSummaryConfig",
            "ServiceCallConfig", "UserScript"} <= checked
    # the check can fail
    with pytest.raises(AssertionError, match="not in the app's PlotSeries"):
        known("a typo", {"value": "/a.b", "timestampMetod": "receiveTime"}, "PlotSeries")


#: What the 3D panel's per-topic settings may say of a pose-like ROS topic ("type": how a pose
#: is drawn), and the ROS types those settings apply to (their own, not the app's, list: what
#: the app does with them is unproven here, no GUI).
POSE_DISPLAYS = {"arrow", "axis"}
POSE_TYPES = {"geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped",
              "nav_msgs/msg/Odometry"}


@pytest.mark.core
def test_the_shipped_layout_is_what_make_layout_writes(tmp_path):
    """csad_dp.json is generated: a hand edit that make_layout.py does not make is lost at the
    next generation, so the two must agree."""
    shutil.copy(PATH.with_name("make_layout.py"), tmp_path / "make_layout.py")
    subprocess.run([sys.executable, str(tmp_path / "make_layout.py")], check=True, timeout=60)
    assert json.loads((tmp_path / "csad_dp.json").read_text()) == _layout()


@pytest.mark.core
def test_3d_topic_settings_and_plot_paths_are_well_formed():
    doc = _layout()
    three = doc["configById"]["3D!csad_map"]
    assert isinstance(three["topics"], dict)
    for topic, settings in three["topics"].items():
        assert topic.startswith("/") and settings.get("visible") in (True, False), topic
        if "type" in settings:
            assert settings["type"] in POSE_DISPLAYS, (topic, settings["type"])
    for pid, cfg in doc["configById"].items():
        if pid.startswith("Plot!"):
            assert cfg["paths"], pid
            for s in cfg["paths"]:
                assert re.fullmatch(r"/[\w/]+(\.\w+(\[\d+\])?)+", s["value"]), s["value"]
                assert s["timestampMethod"] in ("receiveTime", "headerStamp"), s
                assert s.get("label"), s


@pytest.mark.ros
def test_every_topic_the_layout_names_is_in_a_default_runs_bag(ros, tmp_path):
    from csad_metrics.record import Recorder
    nodes = build_graph("lab2", overrides={"controller": {"law": "l1", "handling": "mrs"}})
    nodes["recorder"] = Recorder(tmp_path / "bag")
    ex = make_executor()
    assert run_lockstep(nodes, ex, max_wall_s=120, until=lambda: nodes["plant"].plant.t > 3.0)
    nodes["recorder"].close()
    for n in nodes.values():
        ex.remove_node(n)
        n.destroy_node()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    bag = {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
           for t in info["topics_with_message_count"]}
    assert "/csad/state/estimate" in bag and len(bag) >= 10

    # the field check can fail
    assert _field_type_ok("geometry_msgs/msg/WrenchStamped", ["wrench", "force", "x"])
    assert not _field_type_ok("geometry_msgs/msg/WrenchStamped", ["wrench", "force", "w"])
    assert not _field_type_ok("geometry_msgs/msg/WrenchStamped", ["wrench", "force"])
    assert _field_type_ok("std_msgs/msg/Float64MultiArray", ["data[3]"])
    named, scripts = _named(_layout())
    for want in ("/csad/state/estimate", "/csad/guidance/target", "/csad/control/tau",
                 "/csad/control/tau_desired", "/csad/control/tau_attained", "/csad/metrics",
                 "/diagnostics", "/csad/thrusters/command", "/csad/state/thrusters"):
        assert want in named, f"the layout shows nothing of {want}"
    # the thrusters from the six-in-one topics: a simulated run may not publish the
    # per-thruster thruster/<name>/command Wrench topics
    assert not [t for t in named if "/thruster/" in t]
    three = _layout()["configById"]["3D!csad_map"]["topics"]
    for topic, settings in three.items():
        if "type" in settings:                         # drawn as a pose: a pose-like type
            assert bag.get(topic) in POSE_TYPES, (topic, bag.get(topic))
    # a series on its header stamp names a type with a header (the same time live and in a
    # bag, whatever the /clock rate); one without a header is on the log time
    for pid, cfg in _layout()["configById"].items():
        for s in cfg.get("paths", []) if pid.startswith("Plot!") else []:
            topic, _fields = _split_path(s["value"])
            has_header = topic in bag and "header" in interface_class(
                bag[topic]).get_fields_and_field_types()
            assert (s["timestampMethod"] == "headerStamp") == has_header, s["value"]
    for topic, paths in named.items():
        if topic in core.BRIDGE_TOPICS:
            continue                                   # the bridge's own scene
        if topic in scripts:                           # a user script's output fields
            for fields in paths:
                assert re.search(rf"\b{fields[0]}: number", scripts[topic]), (topic, fields)
            continue
        assert topic in bag, f"{topic} is not in a default run's bag"
        for fields in paths:
            assert _field_type_ok(bag[topic], fields), f"{topic}.{'.'.join(fields)}"
