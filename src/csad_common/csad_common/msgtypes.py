"""Message type names to message classes, for installed ROS interface packages only.

Names come from outside the code (the graph, a bag): ``message_class('geometry_msgs/msg/Pose')``
imports a module only when the name is ``<pkg>/msg/<Name>`` (or the short ``<pkg>/<Name>``
form of ROS 1 style schemas) and the ament index lists ``msg/<Name>`` among the interfaces of
the installed package ``<pkg>``. Anything else (``os/system``, ``pkg/srv/X``, a package that is
not an interface package, a message the package does not have) raises ``MessageTypeError``, a
``ValueError`` with a one-line reason; nothing is imported for a refused name.
"""
from __future__ import annotations

import functools
import importlib
import re

# ROS 2 naming rules: packages lower case with digits and underscores, messages CamelCase
_PKG = re.compile(r"[a-z][a-z0-9_]*\Z")
_MSG = re.compile(r"[A-Z][A-Za-z0-9]*\Z")


class MessageTypeError(ValueError):
    """A type name that is not a message of an installed interface package (one-line reason)."""


def _shown(text: str) -> str:
    return text if len(text) <= 80 else text[:77] + "..."


def split_type(type_name: str) -> tuple[str, str]:
    """``(pkg, Name)`` of ``pkg/msg/Name`` or ``pkg/Name``; MessageTypeError for anything else."""
    if not isinstance(type_name, str):
        raise MessageTypeError(f"message type name must be a string, not {type(type_name).__name__}")
    shown = _shown(type_name)
    if len(type_name) > 200:
        raise MessageTypeError(f"not a message type name: {shown!r} (longer than 200 characters)")
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        pkg, name = parts[0], parts[2]
    elif len(parts) == 2:
        pkg, name = parts
    else:
        raise MessageTypeError(f"not a message type name: {shown!r} (expected <pkg>/msg/<Name>)")
    if not _PKG.match(pkg) or not _MSG.match(name):
        raise MessageTypeError(f"not a message type name: {shown!r} (expected <pkg>/msg/<Name>, "
                               "pkg lower case, Name CamelCase)")
    return pkg, name


def canonical(type_name: str) -> str:
    """``pkg/msg/Name`` for ``pkg/msg/Name`` or ``pkg/Name`` (syntax only, no look-up)."""
    pkg, name = split_type(type_name)
    return f"{pkg}/msg/{name}"


@functools.lru_cache(maxsize=None)
def _interfaces(pkg: str) -> frozenset:
    """The ``msg/<Name>`` entries the ament index lists for ``pkg`` (empty if none)."""
    from ament_index_python import get_resource
    try:
        content, _prefix = get_resource("rosidl_interfaces", pkg)
    except LookupError:
        return frozenset()
    names = set()
    for line in content.splitlines():
        line = line.strip()
        if line.startswith("msg/") and "." in line:
            names.add(line[4:].rsplit(".", 1)[0])
    return frozenset(names)


def message_class(type_name: str):
    """The message class of ``pkg/msg/Name`` (or ``pkg/Name``) of an installed interface package.

    Raises MessageTypeError (a ValueError, one line) for any other name.
    """
    pkg, name = split_type(type_name)
    return _load(pkg, name)


@functools.lru_cache(maxsize=None)
def _load(pkg: str, name: str):
    full = _shown(f"{pkg}/msg/{name}")
    msgs = _interfaces(pkg)
    if not msgs:
        raise MessageTypeError(f"{full}: {pkg!r} is not an installed ROS interface package")
    if name not in msgs:
        raise MessageTypeError(f"{full}: package {pkg!r} has no such message")
    try:
        module = importlib.import_module(f"{pkg}.msg")
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise MessageTypeError(f"{full}: cannot load the Python message class "
                               f"({type(exc).__name__}: {exc})") from None
    if not (isinstance(cls, type) and hasattr(cls, "get_fields_and_field_types")):
        raise MessageTypeError(f"{full}: {pkg}.msg.{name} is not a ROS message class")
    return cls


def is_message_type(type_name: str) -> bool:
    """True if ``message_class`` would load ``type_name``."""
    try:
        message_class(type_name)
    except MessageTypeError:
        return False
    return True
