"""ROS 2 parameter files (``node: ros__parameters: ...``) read without rclpy.

The layout of a parameter file is ROS's business, not the models': the pure configs of
``csad_model.config`` take flat dicts; this module turns a file into one (for the in-process
graph, the twin and the profiles).
"""
from __future__ import annotations

from pathlib import Path

import yaml

from csad_model.config import ConfigError, flatten


def ros_parameters(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter file (``/**`` included).

    Returns a flat dict with dotted keys. Keys for ``/**`` come first; the node's own override.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise ConfigError(f"parameter file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"parameter file {path} is not valid YAML: {exc}") from None
    out: dict = {}
    for key in ("/**", "**", f"/**/{node_name}", node_name, f"/{node_name}",
                f"/csad/{node_name}"):
        block = doc.get(key)
        if isinstance(block, dict) and isinstance(block.get("ros__parameters"), dict):
            out.update(flatten(block["ros__parameters"]))
    return out


def core_parameters(values: dict) -> dict:
    """``values`` without the node-level ``node.*`` settings: what a node's core
    configuration (``csad_model.config.build``) takes. A profile may set ``node.*`` for a node
    (e.g. ``allocator.node.per_thruster_topics``); the node declares and validates those
    itself when it starts."""
    return {k: v for k, v in values.items() if not (k == "node" or k.startswith("node."))}
