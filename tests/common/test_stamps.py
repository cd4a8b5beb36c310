"""The stamp policy (csad_common.stamps) without ROS."""
import math

import pytest

from csad_common.stamps import FUTURE, OLD, age_s, check_stamp, s_to_ns

pytestmark = pytest.mark.core

S = 1_000_000_000


def test_future_stamp_beyond_tolerance_is_refused():
    assert check_stamp(10 * S + 1, S - 0, max_future_ns=S // 2) == FUTURE
    assert check_stamp(S + S // 2, S, max_future_ns=S // 2) is None  # at the tolerance


def test_old_stamp_refused_only_with_an_age_limit():
    assert check_stamp(0, 5 * S, max_future_ns=S) is None
    assert check_stamp(0, 5 * S, max_future_ns=S, max_age_ns=S) == OLD
    assert check_stamp(4 * S + 1, 5 * S, max_future_ns=S, max_age_ns=S) is None


def test_unknown_clock_gives_no_verdict():
    assert check_stamp(10**18, 0, max_future_ns=0, max_age_ns=0) is None


def test_negative_age_is_stale_not_fresh():
    assert age_s(S, 11 * S) == math.inf
    assert age_s(S, S + 100, max_future_ns=1000) == 0.0
    assert math.isclose(age_s(3 * S, S), 2.0)


def test_seconds_round_to_nearest_ns():
    assert s_to_ns(0.1) == 100_000_000
    assert s_to_ns(1e-10) == 0
