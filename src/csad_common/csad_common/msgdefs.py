"""Message definitions from the installed interface packages, for bag schemas (no per-type code).

``definition('geometry_msgs/msg/PoseStamped')`` returns the ``ros2msg`` schema text rosbag2
writes: the type's .msg file, then each referenced type behind a separator line and
``MSG: pkg/Type``. The type hash (RIHS01) comes from the package's type description JSON.
"""
from __future__ import annotations

import functools
import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

SEPARATOR = "=" * 80


def _share(pkg: str) -> Path:
    return Path(get_package_share_directory(pkg))


def _split(type_name: str):
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"not a message type name: '{type_name}' (expected pkg/msg/Type)")


@functools.lru_cache(maxsize=None)
def _description(type_name: str) -> dict:
    pkg, kind, name = _split(type_name)
    path = _share(pkg) / kind / f"{name}.json"
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    pkg, kind, name = _split(type_name)
    path = _share(pkg) / kind / f"{name}.msg"
    if not path.is_file():
        raise FileNotFoundError(f"no message definition for {type_name} at {path}")
    return path.read_text()


@functools.lru_cache(maxsize=None)
def definition(type_name: str) -> str:
    """The full ros2msg definition of ``type_name`` with its dependencies."""
    text = msg_text(type_name).rstrip("\n")
    desc = _description(type_name).get("type_description_msg", {})
    refs = [r["type_name"] for r in desc.get("referenced_type_descriptions", [])]
    parts = [text]
    for ref in refs:
        pkg, _kind, name = _split(ref)
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{msg_text(ref).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """RIHS01 hash of the type ('' if the package ships no description)."""
    for h in _description(type_name).get("type_hashes", []):
        if h.get("type_name") == type_name:
            return h.get("hash_string", "")
    return ""
