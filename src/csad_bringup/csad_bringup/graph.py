"""The node graph in one process (for tests and the in-process runner): the nodes of
:func:`csad_bringup.pipeline.describe` on one executor, in lockstep, with the same parameters
(the profile's, then the description's extras, then ``overrides``) and the same remaps as the
``ros2 run`` commands of ``scripts/run_4corner.sh``."""
from __future__ import annotations

import time

import rclpy
from rclpy.parameter import Parameter

from csad_common.paramfile import ros_parameters

from .pipeline import GRAPH_NODES, describe, node_class

#: The graph's own nodes (the allocator joins when the plant has six thrusters).
NODES = tuple(n for n in GRAPH_NODES if n != "allocator")


def _param(name, value):
    if isinstance(value, list) and value and all(isinstance(x, (int, float)) for x in value):
        value = [float(x) for x in value]
    return Parameter(name, value=value)


def remaps_for(feedback: str) -> dict:
    """Topic remappings per node for a feedback choice (from the description)."""
    from .pipeline import ESTIMATE_READERS, FEEDBACK_TOPIC
    topic = FEEDBACK_TOPIC[feedback]
    return {n: {"state/estimate": topic} for n in ESTIMATE_READERS} if topic else {}


def node_overrides(profile: str, node: str, extra: dict | None = None, *, sim: bool = True):
    """A node's parameters as the description gives them, as ``parameter_overrides``
    (``extra`` wins; ``sim`` sets ``use_sim_time``)."""
    pipe = describe(profile, overrides={node: dict(extra or {})}, nodes=(node,))
    if node in pipe.names:
        values = pipe.node(node).parameters()
    else:       # not in this profile's graph (an estimator under measured feedback)
        values = {**ros_parameters(pipe.profile_path, node), **(extra or {})}
    values["use_sim_time"] = sim
    return [_param(k, v) for k, v in values.items()]


def build_graph(profile: str = "lab2", *, namespace: str = "/csad", overrides=None,
                context=None, nodes=NODES):
    """Create the nodes of ``profile``; ``overrides`` maps node -> {param: value}."""
    pipe = describe(profile, namespace=namespace, overrides=overrides, nodes=nodes)
    out = {}
    for spec in pipe.graph_nodes():
        args = []
        for src, dst in spec.remaps:
            args += ["-r", f"{src}:={dst}"]
        kwargs = {"namespace": spec.namespace,
                  "parameter_overrides": [_param(k, v) for k, v in spec.parameters().items()],
                  "cli_args": ["--ros-args", *args] if args else None}
        if context is not None:
            kwargs["context"] = context
        out[spec.name] = node_class(spec)(**kwargs)
    return out


def run_lockstep(nodes: dict, executor, *, max_wall_s: float = 600.0, until=None) -> bool:
    """Drive the plant's lockstep loop with every node on ``executor`` until the metrics node
    finishes (or ``until()`` is true). Returns whether it finished."""
    plant = nodes["plant"]
    metrics = nodes.get("metrics")
    for n in nodes.values():
        executor.add_node(n)
    plant.wait_for_graph(executor)
    t_end = time.monotonic() + max_wall_s
    done = False
    while rclpy.ok() and time.monotonic() < t_end:
        plant.lockstep_step(executor)
        if metrics is not None and metrics.finished:
            done = True
            break
        if until is not None and until():
            done = True
            break
    return done
