"""The real-time plant's sample ledger under the two orders its threads can take (the review of
issue 15): a force whose sample the loop thread has already counted lost is refused as stale
even when the clock was read before the expiry (never applied while counted lost), and a stamp
published twice keeps published = answered + lost + pending."""
import pytest

from csad_common import realtime as rt

pytestmark = pytest.mark.core

MS = 1_000_000


def _balanced(led):
    return led.published == led.answered + led.lost + len(led.pending)


def test_an_answer_to_a_sample_already_lost_is_stale_whatever_the_clock_said():
    led = rt.SampleLedger(max_age_ns=100 * MS)
    led.publish(0)
    led.publish(10 * MS)
    # the loop thread expires sample 0 at 101 ms ...
    assert led.expire(101 * MS) == 1
    # ... while the executor had read its clock at 99 ms, before taking the lock
    assert led.answer(0, 99 * MS) == rt.STALE
    assert led.answered == 0 and led.lost == 1 and led.stale == 1
    assert led.answer(10 * MS, 99 * MS) == rt.FRESH
    assert _balanced(led)


def test_a_fresh_answer_to_an_unknown_stamp_is_still_other():
    led = rt.SampleLedger(max_age_ns=100 * MS)
    led.publish(0)
    assert led.answer(5 * MS, 20 * MS) == rt.OTHER
    assert led.answer(0, 20 * MS) == rt.FRESH
    assert _balanced(led)


def test_a_repeated_stamp_keeps_the_sum():
    led = rt.SampleLedger(max_age_ns=100 * MS)
    led.publish(0)
    led.publish(0)                      # the system clock repeated
    assert _balanced(led) and led.lost == 1
    assert led.answer(0, 5 * MS) == rt.FRESH
    assert _balanced(led)
    led.expire(1000 * MS)
    assert _balanced(led)
