"""Per-thruster plots from a bag: the values read back are the values written."""
import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _write(bag, topic, msgs):
    from rclpy.serialization import serialize_message
    from csad_common.bag import BagWriter, qos_dict
    with BagWriter(bag) as w:
        w.add_topic(topic, "sensor_msgs/msg/JointState", [qos_dict()])
        for k, m in enumerate(msgs):
            w.write(topic, k * 10_000_000, serialize_message(m))


def test_state_thrusters_read_back_and_plotted(tmp_path):
    from csad_common.msgs import ns_to_stamp
    from csad_thrusters.msgs import state_msg
    from csad_thrusters.plot import plot, read_thrusters
    msgs = [state_msg([0.01 * k * (i + 1) for i in range(6)], [20.0 + k] * 6,
                      [0.1 * i + 0.001 * k for i in range(6)], ns_to_stamp(k * 10_000_000))
            for k in range(200)]
    run = tmp_path / "run"
    _write(run / "bag", "/csad/state/thrusters", msgs)
    d = read_thrusters(run)
    assert d["topic"] == "state/thrusters"
    assert d["t_s"] == pytest.approx(np.arange(200) * 0.01)
    assert d["thrust_n"][57] == pytest.approx([0.1 * i + 0.057 for i in range(6)])
    assert d["alpha_rad"][57] == pytest.approx([0.57 * (i + 1) for i in range(6)])
    assert d["n_rps"][57] == pytest.approx([77.0] * 6)
    f = plot(run)
    assert f == run / "thrusters.png" and f.stat().st_size > 10000


def test_commands_when_there_is_no_state_and_a_clear_error_without_either(tmp_path):
    from csad_common.bag import BagError
    from csad_common.msgs import ns_to_stamp
    from csad_thrusters.msgs import command_msg
    from csad_thrusters.plot import read_thrusters
    msgs = [command_msg([math.pi / 4] * 6, [0.5] * 6, ns_to_stamp(k)) for k in range(10)]
    _write(tmp_path / "b", "/x/thrusters/command", msgs)
    d = read_thrusters(tmp_path / "b")
    assert d["topic"] == "thrusters/command" and d["n_rps"] is None
    assert d["thrust_n"].shape == (10, 6)
    _write(tmp_path / "c", "/x/other", msgs)
    with pytest.raises(BagError, match="no state/thrusters or thrusters/command"):
        read_thrusters(tmp_path / "c")


def _write_many(bag, topics):
    from rclpy.serialization import serialize_message
    from csad_common.bag import BagWriter, qos_dict
    with BagWriter(bag) as w:
        for topic in topics:
            w.add_topic(topic, "sensor_msgs/msg/JointState", [qos_dict()])
        for topic, msgs in topics.items():
            for k, m in enumerate(msgs):
                w.write(topic, k * 10_000_000, serialize_message(m))


def test_a_run_with_state_and_commands_is_plotted_in_the_run_directory(tmp_path):
    """Both topics read in one pass (each its own values); the figure goes to the run dir, for a
    bag path beside the bag; main() with --ros-args as ros2 run passes them."""
    from csad_common.msgs import ns_to_stamp
    from csad_thrusters.msgs import command_msg, state_msg
    from csad_thrusters.plot import main, read_all
    n = 50
    state = [state_msg([0.0] * 6, [10.0] * 6, [0.2] * 6, ns_to_stamp(k * 10_000_000))
             for k in range(n)]
    cmd = [command_msg([0.0] * 6, [0.0] + [0.3] * 5, ns_to_stamp(k * 10_000_000))
           for k in range(n)]
    run = tmp_path / "run"
    _write_many(run / "bag", {"/csad/state/thrusters": state, "/csad/thrusters/command": cmd})
    d = read_all(run)
    assert set(d) == {"state/thrusters", "thrusters/command"}
    assert d["state/thrusters"]["thrust_n"][10] == pytest.approx([0.2] * 6)
    assert d["thrusters/command"]["thrust_n"][10] == pytest.approx([0.0] + [0.3] * 5)
    assert main([str(run), "--ros-args", "-r", "__ns:=/x"]) == 0
    assert (run / "thrusters.png").stat().st_size > 10000
    assert main([str(run / "bag")]) == 0 and (run / "thrusters.png").is_file()


def test_if_present_accepts_a_run_without_thrusters(tmp_path, capsys):
    from csad_common.msgs import ns_to_stamp
    from csad_thrusters.msgs import command_msg
    from csad_thrusters.plot import main
    _write(tmp_path / "run" / "bag", "/csad/other",
           [command_msg([0.0] * 6, [0.0] * 6, ns_to_stamp(k)) for k in range(3)])
    assert main([str(tmp_path / "run"), "--if-present"]) == 0
    assert "nothing drawn" in capsys.readouterr().out
    assert not (tmp_path / "run" / "thrusters.png").exists()
    assert main([str(tmp_path / "run")]) == 1
