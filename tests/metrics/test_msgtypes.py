"""csad_common.msgtypes: only <pkg>/msg/<Name> of installed interface packages become classes."""
import sys

import pytest

from csad_common.msgtypes import (MessageTypeError, canonical, is_message_type, message_class,
                                  split_type)

pytestmark = pytest.mark.core


def test_installed_messages_load_in_both_forms():
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    assert message_class("geometry_msgs/msg/PoseStamped") is PoseStamped
    assert message_class("geometry_msgs/PoseStamped") is PoseStamped
    assert message_class("rosgraph_msgs/msg/Clock") is Clock
    assert canonical("std_msgs/String") == "std_msgs/msg/String"
    assert is_message_type("diagnostic_msgs/msg/DiagnosticArray")


@pytest.mark.parametrize("name", [
    "os/system",                          # a module, not an interface package
    "os/msg/Path",
    "subprocess/msg/Popen",
    "csad_common/msg/Bag",                # an installed package that has no interfaces
    "geometry_msgs/msg/NoSuchMsg",        # an interface package without that message
    "std_srvs/srv/Empty",                 # a service, not a message
    "std_srvs/msg/Empty",                 # the package has no msg Empty
    "geometry_msgs/msg/Pose/x",
    "geometry_msgs",
    "",
    "../geometry_msgs/msg/Pose",
    "geometry_msgs/msg/__init__",
    "geometry_msgs/msg/_pose",
    "geometry_msgs/msg/Pose;import os",
    "Geometry_msgs/msg/Pose",
    "geometry_msgs/msg/" + "A" * 500,
    "geometry_msgs/msg/" + "A" * 150,
])
def test_anything_else_is_refused_in_one_line_and_nothing_is_imported(name):
    before = set(sys.modules)
    with pytest.raises(MessageTypeError) as exc:
        message_class(name)
    msg = str(exc.value)
    assert isinstance(exc.value, ValueError)
    assert msg and "\n" not in msg and len(msg) < 200
    assert exc.value.__cause__ is None
    assert not is_message_type(name)
    new = set(sys.modules) - before
    assert not any(m.endswith(".msg") or m == "subprocess" for m in new), new


def test_non_string_is_refused():
    with pytest.raises(MessageTypeError):
        split_type(None)
