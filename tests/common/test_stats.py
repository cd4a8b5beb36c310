"""csad_common.stats: the rolling timing statistics the plant reports in real-time mode."""
import math

import pytest

from csad_common.stats import RollingStats

pytestmark = pytest.mark.core


def test_percentiles_nearest_rank_and_window():
    s = RollingStats(n=100)
    for x in range(1, 201):           # only the last 100 (101..200) stay
        s.add(x * 1e-3)
    assert s.count == 200
    assert s.percentile(50) == 0.150
    assert s.percentile(99) == 0.199
    assert s.percentile(100) == 0.200
    out = s.summary_ms("lat")
    assert math.isclose(out["lat_p50_ms"], 150.0) and math.isclose(out["lat_max_ms"], 200.0)
    assert math.isclose(out["lat_std_ms"], 1e3 * math.sqrt(sum((x * 1e-3 - 0.1505) ** 2 for x in
                                                              range(101, 201)) / 99))


def test_non_finite_values_are_not_counted_and_empty_reports_nothing():
    s = RollingStats()
    s.add(float("nan"))
    s.add(float("inf"))
    assert s.count == 0 and s.summary_ms("x") == {} and math.isnan(s.percentile(50))
