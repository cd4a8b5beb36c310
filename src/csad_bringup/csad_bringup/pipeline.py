"""The 4-corner graph, described once.

Which nodes run (plant, estimator, controller, guidance, metrics; the allocator when the
profile's plant has ``thrusters.model: six``; the recorder and the optional live view for a run
with a directory), their package and executable, namespace, the profile's parameter file, the
extra parameters each gets, the remaps of the profile's feedback choice, ``use_sim_time``, the
start order and the start barrier (who the plant waits for), and the order in which the offline
twin calls the cores in one sample. Everything else derives from this module:

- ``scripts/run_4corner.sh`` asks for the ``ros2 run`` commands
  (``python -m csad_bringup.pipeline commands ...``, below) and only starts them;
- ``csad_bringup.graph.build_graph`` (the in-process graph) looks up the node classes, the
  parameters and the remaps here;
- ``csad_bringup.twin.run`` names its calls with :data:`STAGES` in the order of
  :attr:`Pipeline.stages` (a test holds the two together);
- ``launch/four_corner.launch.py`` builds its actions with :func:`launch_description`.

Command line::

  python -m csad_bringup.pipeline commands --profile P [--mode lockstep|realtime]
      [--controller L] [--handling H] [--seed N] [--run-dir D] [--live-port P]
      [--format shell|nul] [--shell-file FILE]
  python -m csad_bringup.pipeline show --profile P [--mode M]

``commands`` prints one node per record, in start order. ``--format shell`` (the default):
one line per node, ``ros2 run ...`` quoted for a POSIX shell (copy and paste). ``--format nul``
(for the run script): per node the fields ``name``, ``host`` (shore / vessel), ``delay_s``
(seconds to wait before starting it), ``flags`` (comma-separated, ``-`` for none; see
:data:`FLAGS`) and then the arguments of ``ros2 run``, each field ended by a NUL byte and the
record by an empty field (no argument is ever empty). File names travel as fields, never as
code. ``--shell-file FILE`` also writes the shell form to FILE (the run directory's record of
what ran). A bad profile, mode or value: one line on stderr, exit 2.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from csad_common.paramfile import core_parameters, ros_parameters
from csad_model.config import ConfigError, build

from .profiles import FEEDBACKS, PipelineConfig, profile_path

MODES = ("lockstep", "realtime")
HOSTS = ("shore", "vessel")
NAMESPACE = "/csad"

# -- flags a node can carry (what the run script does with it)
#: the graph's clock and start barrier: started last (after its delay), stopped first
CLOCK = "clock"
#: not part of the test: when it ends, the run goes on (the live view)
OPTIONAL = "optional"
#: prints its address on a line ``<name>: ws://...`` in its log; the script shows it
ADDRESS = "address"
#: its log carries the progress line (the guidance's leg, the plant's simulated time)
PROGRESS = "progress"
#: announces on /csad/ready that its inputs are connected (the plant's start barrier waits)
READY = "ready"
FLAGS = (CLOCK, OPTIONAL, ADDRESS, PROGRESS, READY)

#: Seconds between starting the other nodes and starting the clock (the plant): a head start
#: for their discovery, on top of the plant's start barrier.
CLOCK_DELAY_S = 1.0

# -- the twin's calls in one sample, in the order of the lockstep DDS run
MEASURE = "plant.measure"        # the plant emits the measurement at t_k (or nothing)
ESTIMATE = "estimator"           # the estimator answers it (feedback estimator)
GUIDE = "guidance"               # guidance answers the estimate with the target
CONTROL = "controller"           # the controller answers estimate + target with a force
ALLOCATE = "allocator"           # six thrusters: the force as per-thruster commands
ACTUATE = "plant.command"        # the plant takes the force (or the thruster commands)
METRICS = "metrics"              # the metrics add the interval
ADVANCE = "plant.advance"        # the plant integrates to t_{k+1}
STAGES = (MEASURE, ESTIMATE, GUIDE, CONTROL, ALLOCATE, ACTUATE, METRICS, ADVANCE)

#: Where the estimate the controller, guidance and metrics read comes from, per feedback.
FEEDBACK_TOPIC = {"estimator": None, "measured": "sim/measurement", "truth": "state/truth"}
#: The nodes that read the estimate (remapped when the feedback is not the estimator).
ESTIMATE_READERS = ("metrics", "guidance", "controller")

#: Every node the suite knows: package, executable, class (in-process graph), host.
_KNOWN = {
    "recorder": ("csad_metrics", "record", "", "shore"),
    "metrics": ("csad_metrics", "metrics", "csad_metrics.node:MetricsNode", "shore"),
    "guidance": ("csad_guidance", "four_corner", "csad_guidance.node:GuidanceNode", "shore"),
    "controller": ("csad_control", "controller", "csad_control.node:ControllerNode", "vessel"),
    "estimator": ("csad_estimator", "estimator", "csad_estimator.node:EstimatorNode",
                  "vessel"),
    "allocator": ("csad_thrusters", "allocator", "csad_thrusters.node:AllocatorNode", "vessel"),
    "live": ("csad_metrics", "live", "", "shore"),
    "plant": ("csad_plant", "plant", "csad_plant.node:PlantNode", "shore"),
}
#: The start order (the plant, the clock, last).
START_ORDER = tuple(_KNOWN)
#: The nodes of the in-process graph (the recorder and the live view are processes only).
GRAPH_NODES = ("plant", "estimator", "controller", "guidance", "metrics", "allocator")


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: how to start it and with what."""
    name: str                             # the node's name (/csad/<name>)
    package: str
    executable: str
    node_class: str                       # "module:Class" for the in-process graph, or ""
    host: str                             # shore or vessel (run_4corner.sh --hosts)
    namespace: str | None                 # None: the node's own (the live view)
    params_file: Path | None              # the profile (--params-file), or None
    params: tuple = ()                    # ((name, value), ...) after the file: they win
    remaps: tuple = ()                    # ((from, to), ...)
    use_sim_time: bool = True
    args: tuple = ()                      # the program's own arguments (before --ros-args)
    flags: tuple = ()
    delay_s: float = 0.0                  # wait this long after the previous node

    def has(self, flag: str) -> bool:
        return flag in self.flags

    def parameters(self) -> dict:
        """What the node ends up with: the profile file's values for it, then ``params``
        (``use_sim_time`` included)."""
        values = ros_parameters(self.params_file, self.name) if self.params_file else {}
        values.update(dict(self.params))
        values["use_sim_time"] = self.use_sim_time
        return values

    def ros_args(self) -> list[str]:
        """The arguments after ``--ros-args``: namespace, parameter file, parameters, remaps."""
        out = []
        if self.namespace is not None:
            out += ["-r", f"__ns:={self.namespace}"]
        if self.params_file is not None:
            out += ["--params-file", str(self.params_file)]
        out += ["-p", f"use_sim_time:={format_value(self.use_sim_time)}"]
        for k, v in self.params:
            out += ["-p", f"{k}:={format_value(v)}"]
        for src, dst in self.remaps:
            out += ["-r", f"{src}:={dst}"]
        return out

    def ros2_run(self) -> list[str]:
        """The arguments of ``ros2 run`` (package, executable, its own, then ``--ros-args``)."""
        return [self.package, self.executable, *self.args, "--ros-args", *self.ros_args()]


@dataclass(frozen=True)
class Pipeline:
    """The graph of one run: its nodes in start order and the twin's stages of a sample."""
    profile: str
    profile_path: Path
    mode: str
    feedback: str
    six: bool
    namespace: str
    nodes: tuple
    stages: tuple = field(default=())

    @property
    def names(self) -> tuple:
        return tuple(n.name for n in self.nodes)

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise ConfigError(f"no node '{name}' in this graph; it has {', '.join(self.names)}")

    def graph_nodes(self) -> tuple:
        """The nodes of the in-process graph (those with a class), in start order."""
        return tuple(n for n in self.nodes if n.node_class)

    def wait_ready(self) -> tuple:
        """The nodes the plant's start barrier waits for."""
        return tuple(n.name for n in self.nodes if n.has(READY))

    def commands(self) -> list[list[str]]:
        """``["ros2", "run", ...]`` per node, in start order."""
        return [["ros2", "run", *n.ros2_run()] for n in self.nodes]


def format_value(v) -> str:
    """A parameter value as ``-p name:=VALUE`` wants it (rcl reads VALUE as YAML).

    A string that YAML would read as something else (``true``, ``1``, ``a: b``, ``[x]``) is
    single-quoted, so it stays the string it is."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    s = str(v)
    import yaml
    try:
        plain = s != "" and yaml.safe_load(s) == s and "\n" not in s
    except yaml.YAMLError:
        plain = False
    return s if plain else "'" + s.replace("'", "''") + "'"


def _class(spec: NodeSpec):
    import importlib
    mod, _, cls = spec.node_class.partition(":")
    return getattr(importlib.import_module(mod), cls)


def node_class(spec: NodeSpec):
    """The rclpy node class of ``spec`` (for the in-process graph)."""
    if not spec.node_class:
        raise ConfigError(f"node '{spec.name}' runs only as a process ({spec.package} "
                          f"{spec.executable}), not in the in-process graph")
    return _class(spec)


def describe(profile: str = "lab2", *, mode: str = "lockstep", law: str | None = None,
             handling: str | None = None, seed: int | None = None,
             run_dir: str | Path | None = None, live_port: int | None = None,
             namespace: str = NAMESPACE, overrides: dict | None = None,
             nodes=None) -> Pipeline:
    """The graph of ``profile`` (a name in config/profiles or a .yaml file).

    ``mode`` lockstep (simulated time: every node but the plant on ``use_sim_time``) or
    realtime (wall clock everywhere). ``law`` / ``handling`` / ``seed`` go to the controller
    and the plant. ``run_dir`` adds the recorder (``run_dir/bag``) and the metrics'
    ``run_dir``; ``live_port`` the live view (served by the recorder, ``record --live``, when
    there is one; else the standalone ``live``). ``overrides`` maps a node to extra parameters
    (they win over everything else; ``pipeline`` may set ``feedback``). ``nodes`` restricts
    the graph's own nodes to these names (the allocator joins when the plant has six
    thrusters). Unknown profiles, modes, nodes or feedbacks are refused with the reason.
    """
    if mode not in MODES:
        raise ConfigError(f"unknown mode '{mode}'; expected one of {', '.join(MODES)}")
    path = profile_path(str(profile)).resolve()
    overrides = {k: dict(v) for k, v in (overrides or {}).items()}
    unknown = sorted(set(overrides) - set(_KNOWN) - {"pipeline"})
    if unknown:
        raise ConfigError(f"overrides for unknown node(s) {', '.join(unknown)}; expected "
                          f"{', '.join(_KNOWN)} or pipeline")
    pipe_values = {**ros_parameters(path, "pipeline"), **overrides.pop("pipeline", {})}
    try:
        feedback = build(PipelineConfig, pipe_values).feedback
    except ConfigError as exc:
        raise ConfigError(f"profile {path.name}, node pipeline: {exc}") from None
    assert feedback in FEEDBACKS
    plant_values = {**ros_parameters(path, "plant"), **overrides.get("plant", {})}
    six = plant_values.get("thrusters.model", "generalized") == "six"
    ctl_values = {**ros_parameters(path, "controller"), **overrides.get("controller", {})}
    if handling is not None:
        ctl_values["handling"] = handling
    cg = str(ctl_values.get("handling", "")).endswith("cg")

    wanted = set(GRAPH_NODES if nodes is None else nodes)
    bad = sorted(wanted - set(GRAPH_NODES))
    if bad:
        raise ConfigError(f"unknown node(s) {', '.join(bad)}; expected some of "
                          f"{', '.join(GRAPH_NODES)}")
    if feedback != "estimator":
        wanted.discard("estimator")       # the controller reads the measurement or the truth
    if six:
        wanted.add("allocator")           # CSAD's six thrusters: between controller and plant
    else:
        wanted.discard("allocator")
    if run_dir is not None:
        wanted.add("recorder")
    if live_port is not None:
        if not 0 <= int(live_port) <= 65535:
            raise ConfigError(f"live port {live_port}: expected 0..65535")
        if run_dir is None:
            wanted.add("live")            # no recorder: the standalone view

    sim = mode == "lockstep"
    topic = FEEDBACK_TOPIC[feedback]
    remap = (("state/estimate", topic),) if topic else ()
    ready = [n for n in START_ORDER if n in wanted and n in
             ("metrics", "guidance", "controller", "estimator", "allocator")]
    extra: dict[str, dict] = {
        "metrics": {**({"run_dir": str(run_dir)} if run_dir is not None else {}),
                    "node.truth": True, "node.reference": cg,
                    # six thrusters: join the allocator's per-thruster commands too
                    **({"node.thrusters": True} if six else {})},
        "controller": {k: v for k, v in (("law", law), ("handling", handling))
                       if v is not None},
        "plant": {"node.mode": mode,
                  **({"seed": int(seed)} if seed is not None else {}),
                  **({"node.lockstep_wait": "every_step"} if feedback == "truth" else {}),
                  "node.wait_ready": ",".join(ready)},
        # the plant here is the simulator: it reads thrusters/command only, so no per-thruster
        # Wrench topics (the lab's drivers'; the same numbers are on thrusters/command)
        "allocator": {"node.per_thruster_topics": False},
    }
    specs = []
    for name in START_ORDER:
        if name not in wanted:
            continue
        package, exe, cls, host = _KNOWN[name]
        params = {**extra.get(name, {}), **overrides.get(name, {})}
        flags = []
        if name in ready:
            flags.append(READY)
        if name in ("guidance", "plant"):
            flags.append(PROGRESS)
        args: tuple = ()
        ns: str | None = namespace
        pfile: Path | None = path
        if name == "recorder":
            args, pfile = ("-o", str(Path(run_dir) / "bag")), None
            if live_port is not None:     # the live view served from the recorder's process
                args += ("--live", "--live-port", str(int(live_port)))
                flags.append(ADDRESS)
        elif name == "live":
            args, pfile, ns = ("--port", str(int(live_port))), None, None
            flags += [OPTIONAL, ADDRESS]
        if name == "plant":
            flags.append(CLOCK)
        specs.append(NodeSpec(
            name=name, package=package, executable=exe, node_class=cls, host=host,
            namespace=ns, params_file=pfile, params=tuple(params.items()),
            remaps=remap if name in ESTIMATE_READERS else (),
            use_sim_time=sim and name != "plant", args=args, flags=tuple(flags),
            delay_s=CLOCK_DELAY_S if name == "plant" else 0.0))
    stages = tuple(s for s in STAGES
                   if (s != ESTIMATE or feedback == "estimator") and (s != ALLOCATE or six))
    return Pipeline(profile=path.stem, profile_path=path, mode=mode, feedback=feedback,
                    six=six, namespace=namespace, nodes=tuple(specs), stages=stages)


def check(profile: str) -> Pipeline:
    """Every node's configuration of ``profile`` built and validated (the allocator's too,
    with six thrusters); its description. Raises ConfigError with the reason."""
    from .profiles import load_profile
    load_profile(str(profile))
    pipe = describe(profile)
    if pipe.six:
        from csad_model.config import build as build_config
        from csad_thrusters.config import AllocatorConfig
        try:
            build_config(AllocatorConfig,
                         core_parameters(ros_parameters(pipe.profile_path, "allocator")))
        except ConfigError as exc:
            raise ConfigError(f"profile {pipe.profile_path.name}, node allocator: {exc}") \
                from None
    return pipe


# ---------------------------------------------------------------- launch
def launch_description(launch, launch_ros, *, defaults: dict | None = None):
    """A ``launch.LaunchDescription`` of the graph (``ros2 launch csad_bringup
    four_corner.launch.py profile:=lab2 controller:=l1 ...``), built from :func:`describe`
    when the launch arguments are known. ``launch`` / ``launch_ros`` are the modules (passed
    in: they exist only in a full Jazzy install)."""
    d = {"profile": "lab2", "mode": "lockstep", "controller": "", "handling": "",
         "seed": "", "run_dir": "", "live_port": ""}
    d.update(defaults or {})
    helps = {"profile": "profile name (config/profiles) or .yaml file",
             "mode": "lockstep (simulated time) or realtime",
             "controller": "law: npnv, nplv, l1, ii (empty: the profile's)",
             "handling": "none, mrs, cg, mrs+cg (empty: the profile's)",
             "seed": "the plant's seed (empty: the profile's)",
             "run_dir": "a run directory: adds the recorder (run_dir/bag) and the metrics' files",
             "live_port": "start the live view on this port (0 = any free one)"}
    LaunchConfiguration = launch.substitutions.LaunchConfiguration

    def nodes(context, *_a, **_k):
        v = {k: LaunchConfiguration(k).perform(context) for k in d}
        pipe = describe(v["profile"], mode=v["mode"], law=v["controller"] or None,
                        handling=v["handling"] or None,
                        seed=int(v["seed"]) if v["seed"] else None,
                        run_dir=v["run_dir"] or None,
                        live_port=int(v["live_port"]) if v["live_port"] else None)
        return launch_actions(pipe, launch, launch_ros)
    return launch.LaunchDescription(
        [launch.actions.DeclareLaunchArgument(k, default_value=str(v), description=helps[k])
         for k, v in d.items()] + [launch.actions.OpaqueFunction(function=nodes)])


def launch_actions(pipe: Pipeline, launch, launch_ros) -> list:
    """One ``launch_ros.actions.Node`` per node of ``pipe``; the clock after its delay."""
    out = []
    for n in pipe.nodes:
        params: list = [str(n.params_file)] if n.params_file is not None else []
        params.append({"use_sim_time": n.use_sim_time, **dict(n.params)})
        kw = {"package": n.package, "executable": n.executable, "name": n.name,
              "parameters": params, "remappings": list(n.remaps),
              "arguments": list(n.args), "output": "screen"}
        if n.namespace is not None:
            kw["namespace"] = n.namespace
        action = launch_ros.actions.Node(**kw)
        if n.delay_s > 0:
            action = launch.actions.TimerAction(period=n.delay_s, actions=[action])
        out.append(action)
    return out


# ---------------------------------------------------------------- command line
def _records_nul(pipe: Pipeline) -> bytes:
    out = bytearray()
    for n in pipe.nodes:
        argv = n.ros2_run()
        assert all(a != "" for a in argv), argv
        fields = [n.name, n.host, f"{n.delay_s:g}", ",".join(n.flags) or "-", *argv]
        for f in fields:
            b = f.encode()
            if b"\0" in b:
                raise ConfigError(f"a NUL byte in an argument of {n.name}: {f!r}")
            out += b + b"\0"
        out += b"\0"
    return bytes(out)


def main(argv=None) -> int:
    """``python -m csad_bringup.pipeline commands|show --profile P ...``"""
    import argparse
    import shlex
    from csad_common.cli import user_args
    ap = argparse.ArgumentParser(prog="pipeline", description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("commands", "show"))
    ap.add_argument("--profile", default="lab2")
    ap.add_argument("--mode", default="lockstep")
    ap.add_argument("--controller", default=None)
    ap.add_argument("--handling", default=None)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--run-dir", default=None)
    ap.add_argument("--live-port", type=int, default=None)
    ap.add_argument("--format", choices=("shell", "nul"), default="shell")
    ap.add_argument("--shell-file", default=None, help="also write the shell form here")
    args = ap.parse_args(user_args(sys.argv[1:] if argv is None else argv))
    try:
        pipe = describe(args.profile, mode=args.mode, law=args.controller,
                        handling=args.handling, seed=args.seed, run_dir=args.run_dir,
                        live_port=args.live_port)
        if args.what == "commands" and args.shell_file:
            Path(args.shell_file).write_text(
                "".join(shlex.join(c) + "\n" for c in pipe.commands()))
        if args.what == "commands" and args.format == "nul":
            sys.stdout.buffer.write(_records_nul(pipe))
            sys.stdout.flush()
            return 0
    except (ConfigError, OSError, ValueError) as exc:
        print(f"pipeline: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    if args.what == "commands":
        for cmd in pipe.commands():
            print(shlex.join(cmd))
        return 0
    print(f"profile {pipe.profile} ({pipe.profile_path}), {pipe.mode}, feedback "
          f"{pipe.feedback}, {'six thrusters' if pipe.six else 'generalized force'}")
    for n in pipe.nodes:
        print(f"  {n.name:<10} {n.package} {n.executable} on the {n.host}"
              f"{'  remaps ' + ', '.join(f'{a} -> {b}' for a, b in n.remaps) if n.remaps else ''}"
              f"{'  [' + ', '.join(n.flags) + ']' if n.flags else ''}")
    print("  twin, per sample: " + " -> ".join(pipe.stages))
    print("  start barrier waits for: " + ", ".join(pipe.wait_ready()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
