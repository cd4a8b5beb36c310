"""csad_model.timebase: integer nanoseconds at the boundaries, one conversion to seconds."""
import random

import pytest

from csad_model.timebase import NS_PER_S, join_ns, ns_to_s, s_to_ns, split_ns

pytestmark = pytest.mark.core


def test_ns_to_s_is_what_a_time_message_gives():
    """builtin_interfaces/Time carries (sec, nanosec); a node reads sec + nanosec * 1e-9."""
    rng = random.Random(1)
    for _ in range(2000):
        sec, nsec = rng.randrange(0, 10**6), rng.randrange(0, NS_PER_S)
        assert ns_to_s(sec * NS_PER_S + nsec) == sec + nsec * 1e-9


def test_split_and_join_are_inverse_with_nanosec_in_range():
    for t_ns in (0, 1, NS_PER_S - 1, NS_PER_S, 123_456_789_012, -1, -NS_PER_S - 5):
        sec, nsec = split_ns(t_ns)
        assert 0 <= nsec < NS_PER_S
        assert join_ns(sec, nsec) == t_ns


def test_seconds_and_back_is_exact_for_a_day_of_stamps():
    """Within 27 h a float second holds every nanosecond (spacing < 2e-11 s): s_to_ns undoes
    ns_to_s exactly. It rounds to the nearest nanosecond: int() of the product truncates, and
    the stamp 65.543315395 s comes back as 65543315394 ns that way."""
    rng = random.Random(2)
    for _ in range(5000):
        t_ns = rng.randrange(0, 100_000 * NS_PER_S)
        assert s_to_ns(ns_to_s(t_ns)) == t_ns
    assert s_to_ns(ns_to_s(65_543_315_395)) == 65_543_315_395
    assert int(ns_to_s(65_543_315_395) * NS_PER_S) == 65_543_315_394


def test_stamps_age_uses_the_one_conversion():
    from csad_common.stamps import age_s
    rng = random.Random(3)
    for _ in range(1000):
        now = rng.randrange(10**9, 10**13)
        stamp = now - rng.randrange(0, 10**11)
        assert age_s(now, stamp) == ns_to_s(now - stamp)
