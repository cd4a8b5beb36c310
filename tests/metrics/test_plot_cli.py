"""The plot's ship outline is R(psi) applied to the hull points (csad_model.frames), and the
commands take their own arguments before ``--ros-args`` (csad_common.cli)."""
import math

import pytest

pytestmark = pytest.mark.core


def test_ship_outline_bow_points_along_the_heading():
    from csad_metrics.plot import SHIP_L, SHIP_B, ship_outline
    x, y, psi, scale = 1.0, -2.0, 0.6, 0.5
    east, north = ship_outline(x, y, psi, scale)
    half = 0.5 * SHIP_L * scale
    # the bow (first point) half a length ahead along the heading: north = x + L/2 cos psi
    assert north[0] == pytest.approx(x + half * math.cos(psi), abs=1e-12)
    assert east[0] == pytest.approx(y + half * math.sin(psi), abs=1e-12)
    # the stern corners half a beam either side of the stern, across the heading
    sx, sy = x - half * math.cos(psi), y - half * math.sin(psi)
    b = 0.5 * SHIP_B * scale
    assert (north[2], east[2]) == pytest.approx((sx - b * math.sin(psi), sy + b * math.cos(psi)),
                                                abs=1e-12)
    assert (north[3], east[3]) == pytest.approx((sx + b * math.sin(psi), sy - b * math.cos(psi)),
                                                abs=1e-12)


@pytest.mark.parametrize("module", ["evaluate", "reindex", "plot"])
def test_commands_ignore_the_ros_arguments(module, tmp_path, capsys):
    import importlib
    mod = importlib.import_module(f"csad_metrics.{module}")
    missing = str(tmp_path / "nope")
    assert mod.main([missing, "--ros-args", "-r", "__ns:=/x", "-p", "a:=1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{module}: ") and "nope" in err and "ros-args" not in err
