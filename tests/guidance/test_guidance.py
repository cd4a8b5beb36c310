"""Guidance: the 4-corner sequence of Section 2.4, switching tolerance, hold, reference model."""
import math

import pytest

from csad_guidance.core import Guidance, GuidanceConfig
from csad_model.config import ConfigError, build

pytestmark = pytest.mark.core


def test_four_corner_sequence_and_tolerance():
    g = Guidance(GuidanceConfig())
    expected = [(2, 0, 0), (2, 2, 0), (2, 2, 45), (0, 2, 45), (0, 0, 0)]
    legs = []
    t = 0.0
    for k, (x, y, d) in enumerate(expected):
        out = g.step(t, (0.0, 0.0, 0.0) if k == 0 else prev)
        assert out.eta == pytest.approx((x, y, math.radians(d)))
        # just outside the tolerance: no switch
        out = g.step(t + 1, (x + 0.0031, y, math.radians(d)))
        assert out.leg == k and not out.switched
        out = g.step(t + 2, (x + 0.0029, y - 0.0029, math.radians(d + 0.19)))
        legs.append(out.leg)
        prev = (x, y, math.radians(d))
        t += 3
    assert g.done and legs[-1] == 4


def test_hold_time_at_a_corner():
    g = Guidance(GuidanceConfig(hold_s=5.0))
    g.step(0.0, (2.0, 0.0, 0.0))
    assert g.step(4.0, (2.0, 0.0, 0.0)).leg == 0
    assert g.step(5.0, (2.0, 0.0, 0.0)).switched


def test_shifted_origin_and_size():
    g = Guidance(build(GuidanceConfig, {"size_m": 1.0, "origin": (3.0, 0.5, 10.0)}))
    assert g.points[1] == pytest.approx((4.0, 0.5, math.radians(10)))
    assert g.points[3] == pytest.approx((4.0, 1.5, math.radians(55)))


def test_waypoints_from_configuration():
    g = Guidance(build(GuidanceConfig, {"pattern": "waypoints",
                                        "waypoints": (0, 0, 0, 1, 1, 90, 0, 0, 0)}))
    assert g.n_legs == 2
    with pytest.raises(ConfigError, match="waypoints"):
        build(GuidanceConfig, {"pattern": "waypoints", "waypoints": (0, 0)})


def test_reference_model_is_smooth_and_reaches_the_corner():
    g = Guidance(GuidanceConfig(reference="model"))
    prev = None
    for k in range(20000):
        out = g.step(k * 0.01, (0.0, 0.0, 0.0))
        if prev is not None:
            assert abs(out.eta[0] - prev.eta[0]) < 0.01 * 0.5
        prev = out
    assert out.eta[0] == pytest.approx(2.0, abs=1e-3)
    assert abs(out.deta[0]) < 1e-3
