"""The bridge's pure part: channel table, parameter names and values, message decoding."""
import math

import pytest

from csad_common import msgdefs
from csad_metrics import live_core as core
from csad_model.config import ConfigError

pytestmark = pytest.mark.core


def test_channel_spec_is_raw_cdr_with_the_bags_definition():
    spec = core.channel_spec("/csad/state/estimate", "nav_msgs/msg/Odometry")
    assert (spec.encoding, spec.schema_encoding) == ("cdr", "ros2msg")
    assert spec.schema == msgdefs.definition("nav_msgs/msg/Odometry")
    assert "MSG: geometry_msgs/PoseWithCovariance" in spec.schema


def test_unknown_type_has_no_channel():
    with pytest.raises(Exception):
        core.channel_spec("/x", "no_such_pkg/msg/Nothing")


def test_parameter_names_split_at_the_first_dot_after_the_node():
    assert core.split_name("/csad/controller.law") == ("/csad/controller", "law")
    assert core.split_name("/csad/controller.mrs.sat_m") == ("/csad/controller", "mrs.sat_m")
    assert core.split_name("/plant.mocap.faults.freeze_rate") == ("/plant",
                                                                  "mocap.faults.freeze_rate")
    for bad in ("law", "/csad/controller", "/csad/controller.", "/csad/.law", "", None):
        with pytest.raises(core.LiveError, match="expected /<node>.<parameter>"):
            core.split_name(bad)
    assert core.group_by_node(["/a.x", "/b/c.y", "/a.z"]) == {"/a": ["x", "z"], "/b/c": ["y"]}


def test_values_are_converted_to_the_parameters_ros_type_or_refused():
    assert core.to_ros("p", 5, core.DOUBLE) == 5.0 and isinstance(
        core.to_ros("p", 5, core.DOUBLE), float)
    assert core.to_ros("p", 3.0, core.INTEGER) == 3
    assert core.to_ros("p", [1, 2.5], core.DOUBLE_ARRAY) == [1.0, 2.5]
    assert core.to_ros("p", "npnv", core.STRING) == "npnv"
    assert core.to_ros("p", True, core.BOOL) is True
    with pytest.raises(core.LiveError, match=r"^p: expected a number, got 'x'$"):
        core.to_ros("p", "x", core.DOUBLE)
    with pytest.raises(core.LiveError, match="expected an integer"):
        core.to_ros("p", 2.5, core.INTEGER)
    with pytest.raises(core.LiveError, match="expected a bool"):
        core.to_ros("p", 1, core.BOOL)
    with pytest.raises(core.LiveError, match="expected a number"):
        core.to_ros("p", True, core.DOUBLE)
    with pytest.raises(core.LiveError, match="expected a list of numbers"):
        core.to_ros("p", [1, "a"], core.DOUBLE_ARRAY)
    with pytest.raises(core.LiveError, match="^unknown parameter /a.b$"):
        core.to_ros("/a.b", 1.0, core.NOT_SET)
    assert core.from_ros(core.NOT_SET, None) is None
    assert core.from_ros(core.DOUBLE_ARRAY, (1.0, 2.0)) == [1.0, 2.0]
    assert core.from_ros(core.BYTE_ARRAY, [b"\x01", b"\x02"]) == b"\x01\x02"


@pytest.mark.ros
def test_type_codes_are_rcl_interfaces():
    from rcl_interfaces.msg import ParameterType as P, ParameterValue
    assert (core.NOT_SET, core.BOOL, core.INTEGER, core.DOUBLE, core.STRING, core.BYTE_ARRAY,
            core.BOOL_ARRAY, core.INTEGER_ARRAY, core.DOUBLE_ARRAY, core.STRING_ARRAY) == (
        P.PARAMETER_NOT_SET, P.PARAMETER_BOOL, P.PARAMETER_INTEGER, P.PARAMETER_DOUBLE,
        P.PARAMETER_STRING, P.PARAMETER_BYTE_ARRAY, P.PARAMETER_BOOL_ARRAY,
        P.PARAMETER_INTEGER_ARRAY, P.PARAMETER_DOUBLE_ARRAY, P.PARAMETER_STRING_ARRAY)
    fields = set(ParameterValue.get_fields_and_field_types())
    assert set(core.VALUE_FIELD.values()) <= fields


@pytest.mark.ros
def test_clock_decoding_matches_rclpy_serialization():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    m = Clock()
    m.clock.sec, m.clock.nanosec = 123, 456_789_000
    assert core.clock_ns(serialize_message(m)) == 123_456_789_000
    with pytest.raises(ValueError):
        core.clock_ns(b"\x00\x01")


def test_service_definition_splits_request_and_response():
    req, res = core.service_definition("std_srvs/srv/Trigger")
    assert "bool success" in res and "string message" in res and "success" not in req
    with pytest.raises(core.LiveError):
        core.service_definition("std_msgs/msg/String")


def test_trail_keeps_points_a_step_apart_and_a_bounded_number():
    tr = core.Trail(step_m=0.1, max_points=5)
    assert tr.add(0.0, 0.0) and not tr.add(0.05, 0.0) and tr.add(0.1, 0.0)
    for i in range(10):
        tr.add(1.0 + i, 0.0)
    assert len(tr.points) == 5 and tr.points[-1] == (10.0, 0.0)


def test_yaw_of_a_rotation_about_z():
    for psi in (-3.0, -0.5, 0.0, 1.0, 3.1):
        assert core.yaw_of(0.0, 0.0, math.sin(psi / 2), math.cos(psi / 2)) == \
            pytest.approx(psi, abs=1e-12)


def test_scene_update_encodes_and_deletes_what_has_no_pose():
    outline = core.outline_body(2.578, 0.44)
    assert outline[0] == outline[-1] and max(p[0] for p in outline) == pytest.approx(1.289)
    full = core.scene_update(10**9, "map_ned", vessel=(1.0, 2.0, 0.5), path=[(0, 0), (1, 2)],
                             target=(0.0, 0.0, 0.0), reference=(0.5, 0.5, 0.1),
                             outline=outline).encode()
    bare = core.scene_update(10**9, "map_ned", outline=outline).encode()
    assert b"map_ned" in full and b"ship" in full and b"path" in full
    assert b"map_ned" not in bare and b"ship" in bare           # a deletion by id
    assert len(full) > len(bare)


def test_only_a_loopback_bind_goes_without_a_warning():
    for host in ("127.0.0.1", "localhost", "::1"):
        assert core.exposure_warning(host) is None
    w = core.exposure_warning("0.0.0.0")
    assert w.startswith("live: warning: --host 0.0.0.0 exposes the whole ROS graph")


def test_streams_keep_only_the_newest_events_and_latched_topics_keep_every_message():
    cfg = core.LiveConfig()
    assert core.reader_depth("/csad/state/estimate", False, cfg) == 1
    assert core.reader_depth("/clock", False, cfg) == 1
    assert core.reader_depth("/diagnostics", False, cfg) == cfg.event_depth
    assert core.reader_depth("/csad/plant/info", True, cfg) == cfg.event_depth
    assert core.reader_depth("/rosout", False, core.live_config({"event_depth": 3})) == 3


def test_clock_is_read_first_at_a_send():
    order = core.send_order(["/csad/state/estimate", "/diagnostics", "/clock", "/a"])
    assert order[0] == "/clock" and sorted(order) == sorted(set(order)) and len(order) == 4
    assert core.send_order(["/b", "/a"]) == ["/a", "/b"]


def test_the_cost_settings_are_checked_with_a_reason():
    cfg = core.live_config({"send_hz": 10.0, "nice": 0})
    assert (cfg.send_hz, cfg.nice) == (10.0, 0)
    for bad, word in (({"send_hz": 0.0}, "send_hz"), ({"send_hz": 1000.0}, "send_hz"),
                      ({"nice": 20}, "nice"), ({"event_depth": 0}, "event_depth"),
                      ({"no_such": 1}, "no_such")):
        with pytest.raises(ConfigError, match=word):
            core.live_config(bad)


def test_a_parameter_declared_with_a_type_and_no_value_is_an_empty_array_of_that_type():
    assert core.unset_value(core.DOUBLE_ARRAY) == (core.DOUBLE_ARRAY, [])
    assert core.unset_value(core.STRING_ARRAY) == (core.STRING_ARRAY, [])
    assert core.unset_value(core.BYTE_ARRAY) == (core.BYTE_ARRAY, b"")
    assert core.unset_value(core.DOUBLE) == (core.NOT_SET, None)     # a scalar: not set
    assert core.unset_value(core.NOT_SET) == (core.NOT_SET, None)
    # the lists are new ones each time (a caller may fill one)
    assert core.unset_value(core.DOUBLE_ARRAY)[1] is not core.unset_value(core.DOUBLE_ARRAY)[1]
    assert core.from_ros(*core.unset_value(core.DOUBLE_ARRAY)) == []


def test_a_job_answers_when_every_part_is_in_or_at_its_deadline_with_what_arrived():
    job = core.Job("get", [])
    job.start("/a")
    job.start("/b")
    job.finish("/a", [("x", core.DOUBLE, 1.0)])
    assert not job.done.is_set()                       # /b pending
    job.finish("/b", [], ["/b: bad"])
    assert not job.done.is_set()                       # more parts may still be started
    job.all_started()
    assert job.done.is_set()
    parts, errors = job.wait(0.0)
    assert parts == {"/a": [("x", core.DOUBLE, 1.0)], "/b": []} and errors == ["/b: bad"]

    # a part that never answers: the others are answered, the late one named, then dropped
    job = core.Job("get", [])
    job.start("/a")
    job.start("/slow")
    job.all_started()
    job.finish("/a", [("x", core.INTEGER, 3)])
    parts, errors = job.wait(0.05)
    assert parts == {"/a": [("x", core.INTEGER, 3)]}
    assert errors == ["/slow did not answer within 0.05 s"]
    job.finish("/slow", [("y", core.INTEGER, 1)])      # too late: ignored
    assert job.parts["/slow"] is None

    # nothing started at all within the deadline (the ROS side never ran it)
    job = core.Job("get", [])
    assert job.wait(0.01) == ({}, ["the bridge did not start the request within 0.01 s"])
    # a job with no parts (no node to ask) answers at once
    job = core.Job("get", [])
    job.all_started()
    assert job.wait(0.0) == ({}, [])


def test_request_timeout_is_checked():
    assert core.LiveConfig().request_timeout_s == 5.0
    with pytest.raises(ConfigError, match="request_timeout_s"):
        core.live_config({"request_timeout_s": 0.0})
