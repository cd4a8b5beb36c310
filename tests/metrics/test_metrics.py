"""Metrics: eqs. (2.87)-(2.91) on signals whose integrals are known; the join by stamp."""
import math

import pytest

from csad_metrics.core import Metrics, scaled_error
from csad_metrics.join import MetricsJoin

pytestmark = pytest.mark.core


def test_scaled_error_eq_2_87_2_88():
    assert scaled_error((2.0, 0.0, 0.0), (0.0, 0.0, 0.0)) == pytest.approx(0.5)
    assert scaled_error((0.0, 0.0, math.pi / 4), (0.0, 0.0, 0.0)) == pytest.approx(0.5)
    # z1 is in the body frame: rotating the ship does not change the position part's norm
    e1 = scaled_error((1.0, 1.0, 0.7), (0.0, 0.0, 0.7))
    assert e1 == pytest.approx(math.sqrt(2) / 4)


def test_integrals_of_known_signals():
    m = Metrics()
    dt = 0.01
    for k in range(1001):                       # 10 s
        t = k * dt
        # constant error e = 0.25, power |nu^T tau| = 2 W, |tau| ramps 0 -> 3
        m.update(t, (1.0, 0.0, 0.0), (0.1, 0.0, 2.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.3 * t), 0)
    tot = m.total
    assert tot.iae == pytest.approx(2.5, rel=1e-9)
    assert tot.energy == pytest.approx(0.1 * 1.0 * 10 + sum(
        2.0 * 0.3 * (k * dt) * dt for k in range(1, 1001)), rel=1e-9)
    assert tot.iaew == pytest.approx(tot.iae * tot.energy)
    tau_end = math.hypot(1.0, 3.0)
    assert tot.iadc == pytest.approx(tau_end - 1.0, rel=1e-9)


def test_per_leg_and_total():
    m = Metrics()
    for k in range(200):
        m.update(k * 0.01, (1.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0 if k < 100 else 1)
    assert m.legs[0].time_s + m.legs[1].time_s == pytest.approx(m.total.time_s)
    assert m.legs[0].iae + m.legs[1].iae == pytest.approx(m.total.iae)


def test_join_waits_for_every_part_and_processes_in_stamp_order():
    j = MetricsJoin(expect_truth=True)
    assert j.add_tau(20, (1.0, 0.0, 0.0)) == []
    assert j.add_estimate(10, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) == []
    j.add_target(10, (1.0, 0.0, 0.0), 0, False)
    j.add_tau(10, (1.0, 0.0, 0.0))
    assert j.add_truth(10, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) == [10]
    j.add_estimate(20, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    j.add_truth(20, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert j.add_target(20, (1.0, 0.0, 0.0), 1, True) == [20]
    assert j.done and j.leg_switch_ns == [20]
