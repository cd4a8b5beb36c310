"""The recorder's time axis (issue 15, csad_metrics.logtime, docs/LOCKSTEP.md "The bag's time
axis"): with /clock at 10 Hz in lockstep, a stamped message is logged at its stamp within
[newest /clock, newest /clock + window], anything else at the newest /clock, monotone per
topic, a reset starts again; in real time the receive time, as before. The pure rule (the
recorder node on a bag: test_recorder_timeaxis.py)."""
import pytest

from csad_metrics.logtime import LogClock

pytestmark = pytest.mark.core

MS = 1_000_000
S = 1_000_000_000
W = 500 * MS


def test_without_a_clock_the_log_time_is_the_receive_time():
    lc = LogClock(W)
    assert lc.log_time("/a", 5 * S, receive_ns=123) == 123
    assert lc.log_time("/a", None, receive_ns=7) == 7         # no floor kept in real time


def test_a_stamp_in_the_window_is_the_log_time_else_the_clock():
    lc = LogClock(W)
    lc.on_clock(1 * S)
    assert lc.log_time("/truth", 1 * S + 30 * MS, receive_ns=0) == 1 * S + 30 * MS
    assert lc.log_time("/pose", 1 * S, receive_ns=0) == 1 * S              # at the clock
    assert lc.log_time("/pose", 1 * S + W, receive_ns=0) == 1 * S + W      # at the window's end
    assert lc.log_time("/metrics", None, receive_ns=0) == 1 * S            # unstamped
    assert lc.log_time("/late", 1 * S - 20 * MS, receive_ns=0) == 1 * S    # late: the clock
    assert lc.log_time("/future", 1 * S + W + 1, receive_ns=0) == 1 * S    # beyond: the clock


def test_per_topic_the_log_time_never_goes_backwards():
    lc = LogClock(W)
    lc.on_clock(2 * S)
    # /diagnostics has several publishers: their stamps interleave
    got = [lc.log_time("/diagnostics", st, 0) for st in (2 * S + 50 * MS, 2 * S, 2 * S + 40 * MS,
                                                         None, 2 * S + 60 * MS)]
    assert got == [2 * S + 50 * MS] * 4 + [2 * S + 60 * MS]
    # another topic has its own axis
    assert lc.log_time("/other", 2 * S + 10 * MS, 0) == 2 * S + 10 * MS


def test_a_clock_going_back_restarts_the_axis():
    lc = LogClock(W)
    lc.on_clock(5 * S)
    assert lc.log_time("/a", 5 * S + 90 * MS, 0) == 5 * S + 90 * MS
    lc.on_clock(0)                                  # the plant was reset to t = 0
    assert lc.log_time("/a", 10 * MS, 0) == 10 * MS


def test_a_zero_window_logs_at_the_newest_clock():
    lc = LogClock(0)
    lc.on_clock(S)
    assert lc.log_time("/a", S + 10 * MS, 0) == S
    assert lc.log_time("/a", S, 0) == S
    with pytest.raises(ValueError, match="negative"):
        LogClock(-1)


def test_a_ten_hz_clock_keeps_a_hundred_hz_axis_and_the_metrics_refusals():
    """A lockstep step as the recorder sees it: /clock every 10th sample, the sample's messages
    after it (sometimes before the clock they follow). Every log time is the stamp, each
    /clock's log time is its value, and a stamp is ahead of its log time by more than the
    metrics' tolerance exactly when it is ahead of the newest /clock by more than it (what
    runlog's join refuses)."""
    from csad_common.stamps import DEFAULT_MAX_FUTURE_S, FUTURE, check_stamp, s_to_ns
    tol = s_to_ns(DEFAULT_MAX_FUTURE_S)
    lc = LogClock(W)
    for k in range(300):
        t = k * 10 * MS
        late_clock = k % 30 == 0 and k > 0          # the data of the step before its /clock
        if k % 10 == 0 and not late_clock:
            lc.on_clock(t)
            assert lc.log_time("/clock", t, 0) == t
        for topic in ("/truth", "/pose", "/estimate", "/tau"):
            assert lc.log_time(topic, t, 0) == t, (topic, t)
        if late_clock:
            lc.on_clock(t)
            assert lc.log_time("/clock", t, 0) == t
        for ahead in (tol - 1, tol, tol + 1, 3 * tol):
            lc2 = LogClock(W, clock_ns=lc.clock_ns)
            st = lc.clock_ns + ahead
            assert (check_stamp(st, lc2.log_time("/x", st, 0), max_future_ns=tol) == FUTURE) \
                == (check_stamp(st, lc.clock_ns, max_future_ns=tol) == FUTURE)
