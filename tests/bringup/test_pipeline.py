"""The graph described once (csad_bringup.pipeline): the description, the `ros2 run` commands the
run script starts, the in-process graph, the twin's order of calls and the launch file agree."""
import importlib.util
import shlex
import subprocess
import sys
import types
from collections import defaultdict
from pathlib import Path

import pytest

from csad_bringup import pipeline as pl
from csad_model.config import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SIX = str(ROOT / "tests" / "thrusters" / "lab2_six.yaml")
LAUNCH = ROOT / "src" / "csad_bringup" / "launch" / "four_corner.launch.py"
TRUTH = {"pipeline": {"feedback": "truth"}}


def _p(spec):
    """The ``-p`` arguments of a command as {name: text}."""
    a = spec.ros_args()
    return dict(a[i + 1].split(":=", 1) for i in range(len(a) - 1) if a[i] == "-p")


def _r(spec):
    a = spec.ros_args()
    return [a[i + 1] for i in range(len(a) - 1) if a[i] == "-r"]


# ------------------------------------------------------------------ the description
@pytest.mark.core
def test_lab1_estimator_in_the_loop_no_allocator():
    """lab1 keeps the generalized force (docs/THRUSTERS.md): no allocator in its graph."""
    p = pl.describe("lab1")
    assert p.feedback == "estimator" and not p.six
    assert set(p.names) == {"plant", "estimator", "controller", "guidance", "metrics"}
    assert p.names[-1] == "plant" and p.node("plant").has(pl.CLOCK)   # the clock starts last
    assert p.node("plant").delay_s > 0
    assert set(p.wait_ready()) == {"estimator", "controller", "guidance", "metrics"}
    assert all(not n.remaps for n in p.nodes)
    assert p.stages == (pl.MEASURE, pl.ESTIMATE, pl.GUIDE, pl.CONTROL, pl.ACTUATE, pl.METRICS,
                        pl.ADVANCE)
    # simulated time everywhere but on the clock itself
    assert {n.name for n in p.nodes if not n.use_sim_time} == {"plant"}
    assert {n.name for n in p.nodes if n.host == "vessel"} == {"estimator", "controller"}


@pytest.mark.core
def test_measured_feedback_has_no_estimator_and_remaps_its_readers():
    p = pl.describe("thesis_sim")
    assert p.feedback == "measured"
    assert "estimator" not in p.names and pl.ESTIMATE not in p.stages
    for n in ("controller", "guidance", "metrics"):
        assert _r(p.node(n))[1:] == ["state/estimate:=sim/measurement"]
    assert "estimator" not in p.wait_ready()
    assert "node.lockstep_wait" not in _p(p.node("plant"))


@pytest.mark.core
def test_truth_feedback_waits_for_every_step():
    p = pl.describe("lab2", overrides=TRUTH)
    assert "estimator" not in p.names
    for n in ("controller", "guidance", "metrics"):
        assert "state/estimate:=state/truth" in _r(p.node(n))
    assert _p(p.node("plant"))["node.lockstep_wait"] == "every_step"


@pytest.mark.core
def test_six_thrusters_add_the_allocator_and_the_barrier_waits_for_it():
    """Issue 17: the allocator between the controller and the plant, started before the
    plant, on the vessel, and the plant's start barrier waits for it."""
    p = pl.describe(SIX)
    assert p.six and "allocator" in p.names
    assert p.names.index("allocator") < p.names.index("plant")
    assert p.node("allocator").host == "vessel"
    assert "allocator" in _p(p.node("plant"))["node.wait_ready"].split(",")
    assert _p(p.node("metrics"))["node.thrusters"] == "true"     # per-thruster metrics
    assert "node.thrusters" not in _p(pl.describe("lab1").node("metrics"))
    # the default profile runs CSAD's six thrusters, as the basin did
    assert pl.describe("lab2").six and "allocator" in pl.describe("lab2").names
    assert p.stages.index(pl.CONTROL) < p.stages.index(pl.ALLOCATE) < p.stages.index(pl.ACTUATE)
    # the thesis simulator keeps the generalized force: no allocator
    assert "allocator" not in pl.describe("thesis_sim").names
    assert "allocator" not in pl.describe("thesis_sim", nodes=("plant", "allocator")).names


@pytest.mark.core
def test_run_extras_reach_their_nodes():
    p = pl.describe("lab2", law="npnv", handling="mrs+cg", seed=4, run_dir="/tmp/r x",
                    live_port=0, mode="realtime")
    # with a run directory the recorder's process serves the live view (record --live)
    assert p.names[0] == "recorder" and "live" not in p.names
    assert p.node("recorder").args == ("-o", "/tmp/r x/bag", "--live", "--live-port", "0")
    c = _p(p.node("controller"))
    assert c["law"] == "npnv" and c["handling"] == "mrs+cg"
    m = _p(p.node("metrics"))
    assert m["run_dir"] == "/tmp/r x" and m["node.reference"] == "true"   # cg: the reference
    assert m["node.truth"] == "true"
    pp = _p(p.node("plant"))
    assert pp["seed"] == "4" and pp["node.mode"] == "realtime"
    assert all(not n.use_sim_time for n in p.nodes)                       # wall clock
    rec = p.node("recorder")
    assert rec.has(pl.ADDRESS) and not rec.has(pl.OPTIONAL)
    assert "recorder" not in p.wait_ready()
    # without a run directory (no recorder): the standalone bridge, optional
    solo = pl.describe("lab2", live_port=0)
    live = solo.node("live")
    assert live.has(pl.OPTIONAL) and live.has(pl.ADDRESS) and live.namespace is None
    assert "live" not in solo.wait_ready() and "recorder" not in solo.names


@pytest.mark.core
@pytest.mark.parametrize("kw, msg", [
    ({"profile": "nope"}, "unknown profile 'nope'"),
    ({"mode": "fast"}, "unknown mode 'fast'; expected one of lockstep, realtime"),
    ({"nodes": ("plant", "observer")}, "unknown node(s) observer"),
    ({"overrides": {"ctrl": {}}}, "overrides for unknown node(s) ctrl"),
    ({"overrides": {"pipeline": {"feedback": "gps"}}}, "feedback"),
    ({"live_port": 70000}, "live port 70000"),
])
def test_bad_descriptions_are_refused_with_the_reason(kw, msg):
    with pytest.raises(ConfigError, match=None) as exc:
        pl.describe(**kw)
    assert msg in str(exc.value)


@pytest.mark.core
def test_a_string_that_yaml_would_read_otherwise_is_quoted():
    assert pl.format_value("/tmp/run") == "/tmp/run"
    assert pl.format_value("estimator,controller") == "estimator,controller"
    assert pl.format_value("true") == "'true'" and pl.format_value("12") == "'12'"
    assert pl.format_value("a: b") == "'a: b'" and pl.format_value("it's: x") == "'it''s: x'"
    assert pl.format_value("") == "''"
    assert pl.format_value(True) == "true" and pl.format_value([1.0, 2]) == "[1.0, 2]"


# ------------------------------------------------------------------ the commands
def _nul_records(data: bytes):
    """The run script's reading of the NUL records (mapfile -d '' and its loop)."""
    fields = data.split(b"\0")
    assert fields[-1] == b""
    fields = [f.decode() for f in fields[:-1]]
    out, i = [], 0
    while i < len(fields):
        name, host, delay, flags = fields[i:i + 4]
        i += 4
        j = fields.index("", i)
        out.append((name, host, float(delay), flags, fields[i:j]))
        i = j + 1
    return out


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "csad_bringup.pipeline", *args],
                          capture_output=True, timeout=120)


@pytest.mark.core
def test_the_command_line_prints_the_descriptions_commands(tmp_path):
    """Both formats of ``python -m csad_bringup.pipeline commands`` are the description's
    commands, a hostile run directory included (it stays one argument, never code)."""
    hostile = str(tmp_path / "r'$(touch pwned)\"; x: y")
    args = ["--profile", SIX, "--run-dir", hostile, "--seed", "3", "--live-port", "0"]
    r = _cli("commands", "--format", "nul", "--shell-file", str(tmp_path / "c.sh"), *args)
    assert r.returncode == 0, r.stderr
    assert [shlex.split(ln) for ln in (tmp_path / "c.sh").read_text().splitlines()] == \
        pl.describe(SIX, seed=3, run_dir=hostile, live_port=0).commands()
    want = pl.describe(SIX, seed=3, run_dir=hostile, live_port=0)
    recs = _nul_records(r.stdout)
    assert [x[0] for x in recs] == list(want.names)
    for (name, host, delay, flags, argv), spec in zip(recs, want.nodes):
        assert argv == spec.ros2_run() and host == spec.host and delay == spec.delay_s
        assert flags == (",".join(spec.flags) or "-")
    r = _cli("commands", *args)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.decode().splitlines()
    assert [shlex.split(ln) for ln in lines] == want.commands()
    assert not list(tmp_path.glob("pwned*"))
    r = _cli("commands", "--profile", "nope")
    assert r.returncode == 2
    assert r.stderr.decode().startswith("pipeline: unknown profile 'nope'")


@pytest.mark.core
def test_the_run_script_holds_no_wiring():
    """Issue 16: no node, executable, remap or node parameter left in the bash script."""
    text = (ROOT / "scripts" / "run_4corner.sh").read_text()
    code = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
    for word in ("csad_plant", "csad_estimator", "csad_control", "csad_guidance",
                 "four_corner", "state/estimate", "sim/measurement", "state/truth",
                 "node.wait_ready", "node.lockstep_wait", "node.mode", "use_sim_time",
                 "--params-file", "__ns", "run_dir:="):
        assert word not in code, word


# ------------------------------------------------------------------ the twin's order of calls
@pytest.mark.core
@pytest.mark.parametrize("profile, overrides", [("lab2", {}), ("thesis_sim", {}),
                                                ("lab2", TRUTH), (SIX, {})])
def test_the_twin_calls_the_cores_in_the_descriptions_order(profile, overrides):
    from csad_bringup import twin
    trace = []
    twin.run(profile, max_time_s=0.5, log=False, trace=trace, overrides=overrides)
    per = defaultdict(list)
    for k, stage in trace:
        per[k].append(stage)
    want = pl.describe(profile, overrides=overrides).stages
    seqs = {tuple(s) for s in per.values()}
    assert want in seqs                      # samples answered: every stage, in order
    assert seqs <= {want, (pl.MEASURE, pl.ADVANCE)}   # or no measurement: held, integrated
    assert set(want) <= set(pl.STAGES)


# ------------------------------------------------------------------ the launch file
class _Rec:
    """A fake launch action: keeps what it was built with."""
    def __init__(self, *args, **kw):
        self.args, self.kw = args, kw


class _Config:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.launch_configurations[self.name]


def _fake_launch():
    """The few names of launch / launch_ros the launch file uses, with their documented
    keyword signatures (launch: LaunchDescription(list), actions.DeclareLaunchArgument(name,
    default_value=, description=), actions.OpaqueFunction(function=), actions.TimerAction(
    period=, actions=), substitutions.LaunchConfiguration(name).perform(context); launch_ros:
    actions.Node(package=, executable=, name=, namespace=, parameters=, remappings=,
    arguments=, output=)). It shows that the file builds the description's nodes; it cannot
    show that the real launch accepts them (it is not installed here)."""
    launch = types.ModuleType("launch")
    launch.actions = types.ModuleType("launch.actions")
    launch.substitutions = types.ModuleType("launch.substitutions")
    launch.LaunchDescription = lambda entities: list(entities)
    for n in ("DeclareLaunchArgument", "OpaqueFunction", "TimerAction"):
        setattr(launch.actions, n, type(n, (_Rec,), {}))
    launch.substitutions.LaunchConfiguration = _Config
    ros = types.ModuleType("launch_ros")
    ros.actions = types.ModuleType("launch_ros.actions")
    ros.actions.Node = type("Node", (_Rec,), {})
    return {"launch": launch, "launch.actions": launch.actions,
            "launch.substitutions": launch.substitutions, "launch_ros": ros,
            "launch_ros.actions": ros.actions}


@pytest.mark.core
def test_the_launch_file_builds_the_descriptions_nodes(monkeypatch, tmp_path):
    for k, v in _fake_launch().items():
        monkeypatch.setitem(sys.modules, k, v)
    spec = importlib.util.spec_from_file_location("four_corner_launch", LAUNCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    decl = {a.args[0]: a.kw["default_value"] for a in ld if type(a).__name__ ==
            "DeclareLaunchArgument"}
    assert {"profile", "mode", "controller", "handling", "seed", "run_dir"} <= set(decl)
    (opaque,) = [a for a in ld if type(a).__name__ == "OpaqueFunction"]
    ctx = types.SimpleNamespace(launch_configurations={**decl, "profile": SIX, "seed": "5",
                                                       "run_dir": str(tmp_path)})
    actions = opaque.kw["function"](ctx)
    want = pl.describe(SIX, seed=5, run_dir=str(tmp_path))
    got = []
    for a in actions:
        if type(a).__name__ == "TimerAction":
            assert a.kw["period"] == pl.CLOCK_DELAY_S
            (a,) = a.kw["actions"]
        got.append(a.kw)
    assert [g["name"] for g in got] == list(want.names)
    for g, n in zip(got, want.nodes):
        assert (g["package"], g["executable"]) == (n.package, n.executable)
        assert g.get("namespace") == n.namespace
        assert g["remappings"] == list(n.remaps) and g["arguments"] == list(n.args)
        files = [x for x in g["parameters"] if isinstance(x, str)]
        (values,) = [x for x in g["parameters"] if isinstance(x, dict)]
        assert files == ([str(n.params_file)] if n.params_file else [])
        assert values == {"use_sim_time": n.use_sim_time, **dict(n.params)}
    assert "allocator" in [g["name"] for g in got]


# ------------------------------------------------------------------ the in-process graph
@pytest.mark.ros
@pytest.mark.parametrize("profile", ["thesis_sim", SIX])
def test_the_in_process_graph_has_the_descriptions_nodes_parameters_and_remaps(ros, profile):
    from csad_bringup.graph import build_graph
    nodes = build_graph(profile)
    try:
        want = pl.describe(profile)
        assert set(nodes) == {n.name for n in want.graph_nodes()}
        for spec in want.graph_nodes():
            node = nodes[spec.name]
            for k, v in spec.parameters().items():
                if node.has_parameter(k):
                    got = node.get_parameter(k).value
                    exp = [float(x) for x in v] if isinstance(v, list) else v
                    assert list(got) == exp if isinstance(v, list) else got == exp, (spec.name, k)
            for k in ("use_sim_time",) + tuple(dict(spec.params)):
                assert node.has_parameter(k), (spec.name, k)
            for src, dst in spec.remaps:
                assert node.resolve_topic_name(src) == f"{spec.namespace}/{dst}"
            if not spec.remaps and spec.name in pl.ESTIMATE_READERS:
                assert node.resolve_topic_name("state/estimate") == "/csad/state/estimate"
    finally:
        for n in nodes.values():
            n.destroy_node()


@pytest.mark.ros
def test_a_quoted_string_reaches_a_node_as_the_string(ros):
    """format_value's quoting as rcl reads ``-p name:=VALUE``."""
    import rclpy
    args = ["--ros-args"]
    for k, v in (("s1", "true"), ("s2", "a: b"), ("s3", "/tmp/r'x"), ("s4", "12")):
        args += ["-p", f"{k}:={pl.format_value(v)}"]
    node = rclpy.create_node("quote_probe", cli_args=args,
                             automatically_declare_parameters_from_overrides=True)
    try:
        assert [node.get_parameter(k).value for k in ("s1", "s2", "s3", "s4")] == \
            ["true", "a: b", "/tmp/r'x", "12"]
    finally:
        node.destroy_node()
