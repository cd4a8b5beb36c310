"""csad_plant.lockstep, the plant's lockstep protocol without rclpy (docs/LOCKSTEP.md): the start
barrier's states, the answer to a sample, the recorder window, with a clock the test moves."""
import pytest

from csad_model.config import ConfigError, build
from csad_plant import lockstep as ls
from csad_plant.config import PlantNodeConfig

pytestmark = pytest.mark.core

MS = 1_000_000
S = 1_000_000_000


def run_barrier(b, now_ns, met_of, max_calls=100000):
    """Drive a barrier as the node does: ask, then let ``spin`` ns pass. Returns the states
    visited (in order, one entry per state) and the time it passed."""
    visited = []
    for _ in range(max_calls):
        if not visited or visited[-1] != b.state:
            visited.append(b.state)
        spin = b.step(now_ns, met_of(b.state, now_ns))
        if spin is None:
            if visited[-1] != b.state:
                visited.append(b.state)
            return visited, now_ns
        now_ns += spin
    raise AssertionError("barrier never passed")


# ---------------------------------------------------------------------- start barrier
def test_a_ready_graph_without_recorder_passes_after_the_settle_only():
    b = ls.StartBarrier.start(5 * S, timeout_ns=30 * S, settle_ns=300 * MS)
    met = {ls.ANSWERER: True, ls.RECORDER: False, ls.READY: True}
    visited, t_end = run_barrier(b, 5 * S, lambda st, _t: met.get(st, False))
    assert visited == [ls.ANSWERER, ls.RECORDER, ls.READY, ls.SETTLE, ls.DONE]
    assert b.outcome == "ready"
    assert t_end - 5 * S == 300 * MS            # nothing waited for but the settle
    assert b.step(t_end, True) is None          # passed stays passed


def test_a_recorder_on_the_graph_is_waited_for_topic_list_then_subscriptions():
    b = ls.StartBarrier.start(0, timeout_ns=30 * S, settle_ns=0)
    # the topic list arrives at 1 s, the recorder has subscribed everything at 2 s
    cond = {ls.ANSWERER: lambda t: True, ls.RECORDER: lambda t: True,
            ls.RECORDER_TOPICS: lambda t: t >= 1 * S, ls.RECORDED: lambda t: t >= 2 * S,
            ls.READY: lambda t: True}
    visited, t_end = run_barrier(b, 0, lambda st, t: cond.get(st, lambda t: False)(t))
    assert visited == [ls.ANSWERER, ls.RECORDER, ls.RECORDER_TOPICS, ls.RECORDED, ls.READY,
                       ls.SETTLE, ls.DONE]
    assert b.outcome == "ready"
    # polled every BARRIER_SPIN_NS: the barrier passes within one spin of the last condition
    assert 2 * S <= t_end < 2 * S + ls.BARRIER_SPIN_NS


def test_the_barrier_gives_up_at_its_deadline_and_still_settles():
    b = ls.StartBarrier.start(0, timeout_ns=3 * S, settle_ns=300 * MS)
    asked = []

    def met(state, t):
        asked.append((state, t))
        return state == ls.ANSWERER            # the awaited nodes never announce

    visited, t_end = run_barrier(b, 0, met)
    assert b.outcome == "timed_out"
    assert visited[-2:] == [ls.SETTLE, ls.DONE]
    waits = [t for st, t in asked if st == ls.READY]
    assert max(waits) >= 3 * S and min(waits) < 3 * S
    assert 3 * S + 300 * MS <= t_end < 3 * S + 300 * MS + ls.BARRIER_SPIN_NS


def test_after_the_deadline_no_further_state_is_waited_for():
    """One deadline for all waits: a graph that took the whole timeout to find an answerer
    does not wait again for the recorder or the ready nodes."""
    b = ls.StartBarrier.start(0, timeout_ns=1 * S, settle_ns=0)
    states_after = []

    def met(state, t):
        if t >= 1 * S:
            states_after.append(state)
        return state == ls.RECORDER               # a recorder exists, nothing else holds

    _visited, t_end = run_barrier(b, 0, met)
    assert b.outcome == "timed_out"
    assert t_end < 1 * S + ls.BARRIER_SPIN_NS
    assert ls.RECORDED not in states_after and ls.READY not in states_after


def test_a_zero_timeout_starts_at_once():
    b = ls.StartBarrier.start(0, timeout_ns=0, settle_ns=0)
    _visited, t_end = run_barrier(b, 0, lambda st, t: False)
    assert (b.outcome, t_end) == ("timed_out", 0)


def test_a_negative_barrier_time_is_refused():
    with pytest.raises(ValueError, match="negative"):
        ls.StartBarrier.start(0, timeout_ns=-1, settle_ns=0)


# ---------------------------------------------------------------------- one sample
def test_the_command_stamped_with_the_sample_is_the_answer_and_ends_the_wait():
    hs = ls.SampleHandshake()
    hs.begin(10 * MS)
    hs.expect(0, timeout_ns=2 * S, wait=True)
    assert hs.wait(0) == ls.ANSWER_SPIN_NS
    assert hs.offer(10 * MS) == ls.ANSWER
    assert hs.offer(10 * MS) == ls.REPEAT          # a second answer changes nothing
    assert hs.wait(50 * MS) is None and not hs.timed_out


def test_no_answer_times_out_exactly_at_the_deadline_with_short_spins():
    hs = ls.SampleHandshake()
    hs.begin(0)
    hs.expect(1000, timeout_ns=250 * MS, wait=True)
    now, spins = 1000, []
    while (spin := hs.wait(now)) is not None:
        spins.append(spin)
        now += spin
    assert hs.timed_out
    assert now == 1000 + 250 * MS                  # not a nanosecond earlier or later
    assert spins == [100 * MS, 100 * MS, 50 * MS]  # no spin longer than ANSWER_SPIN_NS


def test_a_sample_without_measurement_spins_once_without_blocking():
    hs = ls.SampleHandshake()
    hs.begin(0)
    hs.expect(0, timeout_ns=2 * S, wait=False)
    assert hs.wait(0) == 0
    assert hs.wait(0) is None and not hs.timed_out


def test_late_commands_are_taken_only_when_newest():
    hs = ls.SampleHandshake()
    for k in range(3):                             # samples 0, 1, 2 answered in time
        hs.begin(k * 10 * MS)
        hs.expect(0, S, True)
        assert hs.offer(k * 10 * MS) == ls.ANSWER
        hs.end(k * 10 * MS)
    hs.begin(30 * MS)
    hs.expect(0, S, True)
    assert hs.offer(10 * MS) == ls.LATE_IGNORED    # an answer to sample 1 arrives late: old
    assert hs.offer(40 * MS) == ls.LATE_TAKEN      # an early one (sample 4): the newest
    assert hs.offer(35 * MS) == ls.LATE_IGNORED    # older than the one just taken
    assert hs.offer(30 * MS) == ls.ANSWER          # the awaited answer is still the answer
    hs.end(30 * MS)
    assert hs.last_cmd_ns == 40 * MS


def test_between_samples_a_command_newer_than_every_applied_one_is_taken():
    """With no sample awaited (the recorder wait, the barrier) a command is applied when it is
    newer than every command applied so far (a sample that ended unanswered does not count)."""
    hs = ls.SampleHandshake()
    hs.begin(20 * MS)
    hs.end(20 * MS)
    assert hs.awaited_ns is None
    assert hs.offer(5 * MS) == ls.LATE_TAKEN
    assert hs.offer(4 * MS) == ls.LATE_IGNORED       # older than the one just applied


def test_a_late_answer_after_a_newer_answer_is_not_applied_between_samples():
    """Sample j times out, j+1 is answered, then j's answer arrives while the plant waits
    between samples (the recorder): the older force must not go back on the ship (it did,
    and during the next sample's wait every command newer than t_j was taken)."""
    hs = ls.SampleHandshake()
    hs.begin(10 * MS)
    hs.expect(0, S, True)
    assert hs.wait(2 * S) is None and hs.timed_out          # j = 10 ms gave up
    hs.end(10 * MS)
    hs.begin(20 * MS)
    hs.expect(0, S, True)
    assert hs.offer(20 * MS) == ls.ANSWER                   # j+1 answered
    hs.end(20 * MS)
    assert hs.offer(10 * MS) == ls.LATE_IGNORED             # j's late answer, between samples
    hs.begin(30 * MS)
    hs.expect(0, S, True)
    assert hs.offer(10 * MS) == ls.LATE_IGNORED             # nor during the next wait
    assert hs.offer(30 * MS) == ls.ANSWER


def test_reset_forgets_the_newest_command():
    hs = ls.SampleHandshake()
    hs.begin(90 * MS)
    hs.end(90 * MS)
    hs.reset()
    hs.begin(0)
    hs.expect(0, S, True)
    assert hs.offer(0) == ls.ANSWER                # t = 0 again is the answer, not "old"


@pytest.mark.parametrize("n,logged", [(1, True), (2, False), (10, True), (11, False),
                                      (100, True), (1000, True), (1001, False)])
def test_timeouts_logged_at_decades(n, logged):
    assert ls.timeout_logged(n) is logged


# ---------------------------------------------------------------------- recorder window
def test_the_recorder_window_waits_while_the_recorder_is_behind():
    w = ls.RecorderWindow(window_ns=2 * S, give_up_ns=10 * S)
    w.start(0)
    t = 10 * S
    assert w.wait(0, t, recorder_ns=None) is None          # no recorder heard: no wait
    assert w.wait(0, t, recorder_ns=8 * S) is None         # exactly the window behind: go
    assert w.wait(0, t, recorder_ns=8 * S - 1) == ls.RECORDER_SPIN_NS
    assert not w.gave_up


def test_the_recorder_window_gives_up_after_its_wall_time():
    w = ls.RecorderWindow(window_ns=2 * S, give_up_ns=10 * S)
    w.start(7 * S)
    now, spins = 7 * S, 0
    while w.wait(now, 100 * S, recorder_ns=0) is not None:
        now += ls.RECORDER_SPIN_NS
        spins += 1
    assert w.gave_up and now == 17 * S
    assert spins == 10 * S // ls.RECORDER_SPIN_NS


def test_a_zero_window_never_waits():
    w = ls.RecorderWindow(window_ns=0, give_up_ns=10 * S)
    w.start(0)
    assert w.wait(0, 100 * S, recorder_ns=0) is None


# ---------------------------------------------------------------------- small rules
@pytest.mark.parametrize("dt_ns,period_ns", [(10 * MS, 10 * S), (30 * MS, 100 * MS),
                                             (7 * MS, 50 * MS)])
def test_progress_is_due_at_the_first_sample_of_each_period(dt_ns, period_ns):
    ts = [k * dt_ns for k in range(2000)]
    due = [t for t in ts if ls.progress_due(t, period_ns, dt_ns)]
    # independently: the first sample at or after each positive multiple of the period
    want = []
    m = 1
    for t in ts:
        if t >= m * period_ns:
            want.append(t)
            m = t // period_ns + 1
    assert due == want and due


def test_progress_never_due_with_a_zero_period():
    assert not any(ls.progress_due(k * 10 * MS, 0, 10 * MS) for k in range(100))


@pytest.mark.parametrize("rate_hz,want", [(100.0, 100), (50.0, 50), (1000.0, 1000)])
def test_one_second_of_samples(rate_hz, want):
    dt_ns = int(round(1e9 / rate_hz))
    assert ls.samples_in(S, dt_ns) == want


# ---------------------------------------------------------------------- /clock
def _clocks(n, dt_ns, period_ns, last=None):
    """The samples that publish /clock over n samples (the node's loop; ``last``: the index of
    the last sample of node.run_time_s)."""
    out, clock = [], None
    for k in range(n):
        t = k * dt_ns
        if ls.clock_due(t, clock, period_ns, dt_ns, last_sample=(k == last)):
            out.append(t)
            clock = t
    return out


@pytest.mark.parametrize("dt_ns,period_ns", [(10 * MS, 100 * MS), (30 * MS, 100 * MS),
                                             (7 * MS, 50 * MS), (10 * MS, 1000 * MS)])
def test_the_clock_is_published_at_zero_and_the_first_sample_of_each_period(dt_ns, period_ns):
    ts = [k * dt_ns for k in range(3000)]
    got = _clocks(3000, dt_ns, period_ns)
    # independently: t = 0, then the first sample at or after each multiple of the period
    want, m = [0], 1
    for t in ts[1:]:
        if t >= m * period_ns:
            want.append(t)
            m = t // period_ns + 1
    assert got == want
    # never backwards, never ahead of the samples (each a sample time), never more than a
    # period (plus a step) behind the newest sample
    assert got == sorted(set(got)) and set(got) <= set(ts)
    assert all(b - a < period_ns + dt_ns for a, b in zip(got, got[1:]))


def test_at_the_default_ten_hz_a_hundred_hz_run_publishes_every_tenth_sample():
    assert _clocks(31, 10 * MS, 100 * MS) == [0, 100 * MS, 200 * MS, 300 * MS]


@pytest.mark.parametrize("period_ns", [0, 5 * MS, 10 * MS])
def test_a_period_not_above_the_step_publishes_every_sample(period_ns):
    assert _clocks(50, 10 * MS, period_ns) == [k * 10 * MS for k in range(50)]


def test_the_last_sample_of_the_run_publishes_the_clock():
    assert _clocks(26, 10 * MS, 100 * MS, last=25) == [0, 100 * MS, 200 * MS, 250 * MS]
    # the last sample on a multiple: once
    assert _clocks(21, 10 * MS, 100 * MS, last=20) == [0, 100 * MS, 200 * MS]


def test_the_clock_never_goes_backwards_nor_repeats_a_sample():
    assert not ls.clock_due(5 * MS, 10 * MS, 0, 10 * MS)
    assert not ls.clock_due(10 * MS, 10 * MS, 0, 10 * MS, last_sample=True)
    # a reset forgets the newest clock (the node passes None): t = 0 publishes again
    assert ls.clock_due(0, None, 100 * MS, 10 * MS)


def test_the_recorder_window_is_at_least_the_clock_period():
    assert ls.recorder_window_ns(2 * S, 100 * MS) == 2 * S
    assert ls.recorder_window_ns(50 * MS, 100 * MS) == 100 * MS
    assert ls.recorder_window_ns(0, 100 * MS) == 0                 # 0: never wait, still


# ---------------------------------------------------------------------- the parameters
def test_the_protocol_timings_default_to_the_former_constants():
    """Pins the defaults to what the node did before they were parameters (10 s recorder
    give-up, 0.3 s settle, a progress line every 10 s, statistics after 1 s)."""
    c = PlantNodeConfig()
    assert (c.recorder_wait_max_s, c.start_settle_s, c.progress_period_s,
            c.realtime_warmup_s) == (10.0, 0.3, 10.0, 1.0)
    assert (c.lockstep_timeout_s, c.startup_timeout_s, c.max_recorder_lag_s) == (2.0, 30.0, 2.0)
    assert c.clock_period_s == 0.1                     # issue 15: /clock at 10 Hz simulated


@pytest.mark.parametrize("name,value", [("start_settle_s", -0.1), ("recorder_wait_max_s", -1.0),
                                        ("progress_period_s", -1.0),
                                        ("realtime_warmup_s", 1e9),
                                        ("lockstep_timeout_s", 0.0),
                                        ("clock_period_s", -0.01), ("clock_period_s", 0.3)])
def test_out_of_range_timings_are_refused_with_the_name(name, value):
    with pytest.raises(ConfigError, match=name):
        build(PlantNodeConfig, {name: value})


def test_the_protocol_module_imports_no_rclpy():
    import subprocess
    import sys
    code = ("import sys, csad_plant.lockstep, csad_plant.core, csad_plant.config; "
            "print('rclpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
