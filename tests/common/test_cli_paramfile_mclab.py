"""csad_common's pure helpers: the command line split (cli), ROS parameter files read without
rclpy (paramfile), the 2017 lab-log reader (mclab)."""
import math
import sys

import numpy as np
import pytest

from csad_common.cli import split_ros_args, user_args
from csad_common.mclab import LABVIEW_TO_UNIX_S, LogError, identical_runs, read_log
from csad_common.paramfile import ros_parameters
from csad_model.config import ConfigError

pytestmark = pytest.mark.core


def test_ros_arguments_are_everything_from_the_first_ros_args_on():
    argv = ["--profile", "lab2", "--ros-args", "-r", "__ns:=/csad", "--ros-args", "-p", "a:=1"]
    assert split_ros_args(argv) == (["--profile", "lab2"],
                                    ["--ros-args", "-r", "__ns:=/csad", "--ros-args", "-p",
                                     "a:=1"])
    assert split_ros_args(["--seed", "3"]) == (["--seed", "3"], [])
    assert split_ros_args([]) == ([], [])
    assert user_args(["x", "--ros-args"]) == ["x"]


def test_no_argv_means_the_programs_own(monkeypatch):
    monkeypatch.setattr(sys, "argv", ["prog", "--out", "d", "--ros-args", "-r", "a:=b"])
    assert split_ros_args() == (["--out", "d"], ["--ros-args", "-r", "a:=b"])


def test_parameter_file_wildcard_first_the_node_overrides(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("""
/**:
  ros__parameters:
    use_sim_time: true
    rate_hz: 50.0
/**/plant:
  ros__parameters:
    rate_hz: 100.0
    mocap: {noise_m: 0.0005, faults: {enabled: false}}
controller:
  ros__parameters:
    law: l1
""")
    assert ros_parameters(f, "plant") == {"use_sim_time": True, "rate_hz": 100.0,
                                          "mocap.noise_m": 0.0005,
                                          "mocap.faults.enabled": False}
    assert ros_parameters(f, "controller") == {"use_sim_time": True, "rate_hz": 50.0,
                                               "law": "l1"}
    assert ros_parameters(f, "guidance") == {"use_sim_time": True, "rate_hz": 50.0}


def test_parameter_file_errors_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        ros_parameters(tmp_path / "none.yaml", "plant")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        ros_parameters(bad, "plant")


def test_lab_log_units_epoch_and_heading_wrap(tmp_path):
    """mm -> m, degrees -> rad wrapped to [-pi, pi), LabVIEW seconds -> Unix, decimal commas."""
    f = tmp_path / "run.tsv"
    t0 = LABVIEW_TO_UNIX_S + 1_500_000_000.0
    rows = ["x_m\ty_m\tpsi_m\tAbsolute Time",
            f"1000,5\t-250\t190\t{t0:.2f}".replace(".", ","),
            "garbage\trow",
            f"2000\t0\t-45\t{t0 + 0.01:.2f}".replace(".", ",")]
    f.write_text("\n".join(rows) + "\n")
    log = read_log(f)
    assert log.name == "run"
    assert np.allclose(log.eta_ned[0], (1.0005, -0.25, math.radians(-170.0)))
    assert np.allclose(log.eta_ned[1], (2.0, 0.0, math.radians(-45.0)))
    assert np.allclose(log.t_unix_s, (1_500_000_000.0, 1_500_000_000.01))
    assert log.tau is None and log.tau_commanded is None


def test_lab_log_refusals_say_what_is_missing(tmp_path):
    f = tmp_path / "nopsi.tsv"
    f.write_text("x_m\ty_m\tAbsolute Time\n1\t2\t3\n")
    with pytest.raises(LogError, match="missing column.*psi_m"):
        read_log(f)
    g = tmp_path / "empty.tsv"
    g.write_text("x_m\ty_m\tpsi_m\tAbsolute Time\nx\ty\n")
    with pytest.raises(LogError, match="no readable data rows"):
        read_log(g)


def test_identical_runs_are_the_hold_lengths():
    eta = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0]], float)
    assert identical_runs(eta) == [3, 1, 2]
    assert sum(identical_runs(eta)) == len(eta)
