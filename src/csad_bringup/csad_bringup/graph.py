"""The node graph in one process (for tests and the in-process runner): every node of a profile
on one executor, in lockstep, with the profile's parameters as overrides."""
from __future__ import annotations

import time

import rclpy
from rclpy.parameter import Parameter

from csad_common.paramfile import ros_parameters

from .profiles import profile_path

NODES = ("plant", "estimator", "controller", "guidance", "metrics")


def _param(name, value):
    if isinstance(value, list) and value and all(isinstance(x, (int, float)) for x in value):
        value = [float(x) for x in value]
    return Parameter(name, value=value)


def remaps_for(feedback: str) -> dict:
    """Topic remappings per node for the profile's feedback choice."""
    if feedback == "measured":
        return {"controller": {"state/estimate": "sim/measurement"},
                "guidance": {"state/estimate": "sim/measurement"},
                "metrics": {"state/estimate": "sim/measurement"}}
    if feedback == "truth":
        return {n: {"state/estimate": "state/truth"} for n in ("controller", "guidance",
                                                                "metrics")}
    return {}


def node_overrides(profile: str, node: str, extra: dict | None = None, *, sim: bool = True):
    values = ros_parameters(profile_path(profile), node)
    if extra:
        values.update(extra)
    params = [_param(k, v) for k, v in values.items()]
    params.append(Parameter("use_sim_time", value=sim))
    return params


def build_graph(profile: str = "lab2", *, namespace: str = "/csad", overrides=None,
                context=None, nodes=NODES):
    """Create the nodes of ``profile``; ``overrides`` maps node -> {param: value}."""
    from csad_control.node import ControllerNode
    from csad_estimator.node import EstimatorNode
    from csad_guidance.node import GuidanceNode
    from csad_metrics.node import MetricsNode
    from csad_plant.node import PlantNode
    from csad_thrusters.node import AllocatorNode
    classes = {"plant": PlantNode, "estimator": EstimatorNode, "controller": ControllerNode,
               "guidance": GuidanceNode, "metrics": MetricsNode, "allocator": AllocatorNode}
    overrides = overrides or {}
    feedback = ros_parameters(profile_path(profile), "pipeline").get("feedback", "estimator")
    plant_values = {**ros_parameters(profile_path(profile), "plant"),
                    **overrides.get("plant", {})}
    if plant_values.get("thrusters.model") == "six" and "allocator" not in nodes:
        # CSAD's six thrusters: the allocator between the controller and the plant
        nodes = (*nodes, "allocator")
    remaps = remaps_for(feedback)
    out = {}
    for name in nodes:
        extra = dict(overrides.get(name, {}))
        if name == "plant" and feedback == "truth":
            extra.setdefault("node.lockstep_wait", "every_step")
        params = node_overrides(profile, name, extra, sim=name != "plant")
        args = []
        for src, dst in remaps.get(name, {}).items():
            args += ["-r", f"{src}:={dst}"]
        kwargs = {"namespace": namespace, "parameter_overrides": params,
                  "cli_args": ["--ros-args", *args] if args else None}
        if context is not None:
            kwargs["context"] = context
        out[name] = classes[name](**kwargs)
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
