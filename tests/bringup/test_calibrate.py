"""``ros2 run csad_bringup calibrate`` on both kinds of plant: the default lab2 has six
thrusters (it takes per-thruster commands: the motion goes through the profile's allocator),
lab1 the generalized force."""
import pytest

from csad_bringup import calibrate

pytestmark = pytest.mark.core


@pytest.mark.parametrize("profile", ["lab2", "lab1"])
def test_calibrate_compares_the_emulated_stream_with_the_logs(profile, capsys):
    assert calibrate.main(["--profile", profile, "--minutes", "0.2", "--ros-args", "-r",
                           "__ns:=/x"]) == 0
    out = capsys.readouterr().out
    assert f"emulated ({profile})" in out and "freezes per minute" in out
    # 0.2 min at 100 Hz: 1200 samples emulated
    row = next(line for line in out.splitlines() if line.startswith("samples"))
    assert row.split()[-1] == "1200"
