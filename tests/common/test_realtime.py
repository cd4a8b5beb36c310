"""csad_common.realtime: the process policy of a real-time run (asked through CSAD_RT_*, refused
or failing with a warning, never fatal), absolute deadlines, whole-run statistics and the sample
ledger (every sample answered in time, lost, or its late answer refused)."""
import gc
import json
import math
import random
import statistics
import time

import pytest

from csad_common import realtime as rt

pytestmark = pytest.mark.core


# ---------------------------------------------------------------- the policy
def test_nothing_asked_touches_nothing():
    assert rt.apply_from_env(env={}) is None
    assert rt.apply_from_env(env={"CSAD_RT_GC": "", "OTHER": "1"}) is None


def test_a_realtime_node_freezes_the_collector_unless_told_otherwise():
    """CSAD_RT_GC=freeze is the real-time default (a node on the wall clock); an explicit value
    wins; lockstep nodes get nothing unasked; the policy is said once, in one line."""
    lines = []
    frozen = gc.get_freeze_count()
    try:
        out = rt.apply_from_env(_FakeNode(sim=False), env={}, log=lines.append)
        assert out.config.gc == "freeze" and out.defaults == ("gc",)
        assert any(d.startswith("gc.freeze") for d in out.done)
        assert gc.get_freeze_count() > 0
        assert len(lines) == 1 and "normal scheduler" in lines[0] \
            and "gc.freeze after start-up (the real-time default" in lines[0]
        gc.unfreeze()
        for off in ("off", "default"):
            lines.clear()
            out = rt.apply_from_env(_FakeNode(sim=False), env={"CSAD_RT_GC": off},
                                    log=lines.append)
            assert out.config.gc == off and out.defaults == ()
            assert not any(d.startswith("gc.freeze") for d in out.done)
            assert gc.get_freeze_count() == 0
            assert lines == [f"real-time process policy: normal scheduler (SCHED_FIFO is "
                             f"opt-in: CSAD_RT_PRIORITY); Python's collector untouched "
                             f"(CSAD_RT_GC={off})"]
        # a refused value: the real-time default, with the warning
        lines.clear()
        out = rt.apply_from_env(_FakeNode(sim=False), env={"CSAD_RT_GC": "thaw"},
                                log=lines.append)
        assert out.config.gc == "freeze" and out.defaults == ("gc",)
        assert any("CSAD_RT_GC" in w for w in out.warnings) and "1 warning(s)" in lines[0]
        gc.unfreeze()
        # lockstep (simulated time) and no node: nothing unasked
        assert rt.apply_from_env(_FakeNode(sim=True), env={}, log=lines.append) is None
        assert rt.apply_from_env("plant", env={}) is None
        assert gc.get_freeze_count() == 0
        # a refused SCHED_FIFO reads as the normal scheduler
        fake = rt.Applied(rt.RealtimePolicyConfig(priority=50), [], ["SCHED_FIFO refused"])
        assert "normal scheduler (SCHED_FIFO 50 asked and refused" in rt.policy_line(fake)
        ok = rt.Applied(rt.RealtimePolicyConfig(priority=50), ["SCHED_FIFO 50"], [])
        assert rt.policy_line(ok).startswith("real-time process policy: SCHED_FIFO 50")
    finally:
        gc.unfreeze()
        if frozen:
            gc.freeze()


def test_the_freeze_collection_is_not_counted_as_the_runs(monkeypatch):
    """A monitor installed before the policy (the real-time plant's, in its constructor) does
    not count the full collection of gc.freeze: it is the start-up's, before the first sample,
    not a pause of the run."""
    mon = rt.GcMonitor().install()
    monkeypatch.setattr(rt, "_MONITOR", mon)
    try:
        rt.apply(rt.RealtimePolicyConfig(gc="freeze"))
        assert mon.count[2] == 0
        gc.collect()                                   # a collection of the run: counted
        assert mon.count[2] == 1
    finally:
        mon.remove()
        gc.unfreeze()


def test_env_values_are_checked_and_a_bad_one_is_refused_with_its_name():
    cfg, warns = rt.config_from_env({"CSAD_RT_GC": "freeze", "CSAD_RT_PRIORITY": "40",
                                     "CSAD_RT_CPUS": "0-1", "CSAD_RT_SWITCH_INTERVAL_S": "0.001"})
    assert warns == []
    assert (cfg.gc, cfg.priority, cfg.cpus, cfg.switch_interval_s) == ("freeze", 40, "0-1",
                                                                       0.001)
    cfg, warns = rt.config_from_env({"CSAD_RT_GC": "thaw", "CSAD_RT_PRIORITY": "120",
                                     "CSAD_RT_CPUS": "a", "CSAD_RT_GC_THRESHOLD": "x"})
    assert cfg == rt.RealtimePolicyConfig()          # every bad one left at its default
    text = " | ".join(warns)
    assert len(warns) == 4
    for var in ("CSAD_RT_GC", "CSAD_RT_PRIORITY", "CSAD_RT_CPUS", "CSAD_RT_GC_THRESHOLD"):
        assert var in text
    assert "freeze" in text and "98" in text          # what is expected


def test_parse_cpus():
    assert rt.parse_cpus("") == ()
    assert rt.parse_cpus("1") == (1,)
    assert rt.parse_cpus("0-2, 5,1") == (0, 1, 2, 5)
    for bad in ("x", "3-1", "-1"):
        with pytest.raises(ValueError):
            rt.parse_cpus(bad)


def test_a_failing_knob_warns_and_the_others_apply(capsys):
    before = gc.get_threshold()
    try:
        out = rt.apply(rt.RealtimePolicyConfig(cpus="999", gc_threshold=1234), name="t")
        assert gc.get_threshold()[0] == 1234                    # applied
        assert any("no CPU 999" in w for w in out.warnings)      # refused, said why
        assert "no CPU 999" in capsys.readouterr().err
        assert "gc threshold 1234" in out.done
    finally:
        gc.set_threshold(*before)


def test_an_impossible_priority_is_a_warning_not_an_error():
    why = rt.set_fifo(99 + 1)
    assert why and "expected" in why
    assert rt.apply(rt.RealtimePolicyConfig(), name="t").warnings == []


def test_freeze_moves_the_start_up_objects_out_of_the_collector():
    try:
        out = rt.apply(rt.RealtimePolicyConfig(gc="freeze"), name="t")
        assert gc.get_freeze_count() > 1000                     # an interpreter's worth
        assert any(d.startswith("gc.freeze") for d in out.done)
    finally:
        gc.unfreeze()


def test_the_report_has_the_collections(tmp_path):
    mon = rt.gc_monitor()
    n0 = sum(mon.count)
    gc.collect()
    assert sum(mon.count) == n0 + 1 and mon.count[2] >= 1       # a full collection, timed
    app = rt.Applied(rt.RealtimePolicyConfig(report_dir=str(tmp_path)), ["x"], [], "plant")
    path = rt.write_report(app)
    rep = json.loads(open(path).read())
    assert rep["name"] == "plant" and rep["gc"]["gc_collections"][2] >= 1
    assert path.endswith(".json") and "gc-plant-" in path


def test_gc_monitor_counts_pauses_by_size():
    m = rt.GcMonitor()
    m.record(0, 200_000, 1)
    m.record(2, 12_000_000, 2)
    m.record(1, 3_000_000, 3)
    s = m.summary()
    assert s["gc_collections"] == (1, 1, 1)
    assert s["gc_pauses_over_1ms"] == 2 and s["gc_pauses_over_10ms"] == 1
    assert s["gc_pause_max_ms"] == (0.2, 3.0, 12.0)
    assert m.worst[0] == (12_000_000, 2, 2)


# ---------------------------------------------------------------- absolute deadlines
class FakeClock:
    def __init__(self, t=1_000):
        self.t = t
        self.slept = []

    def now(self):
        return self.t

    def sleep_until(self, d):
        self.slept.append(d)
        self.t = max(self.t, d)


def test_ticker_keeps_the_grid_whatever_each_tick_costs():
    c = FakeClock()
    tk = rt.AbsoluteTicker(10, start_ns=1_000, now=c.now, sleep_until=c.sleep_until)
    deadlines = []
    for work in (3, 7, 1, 9, 0):
        tick = tk.wait()
        deadlines.append(tick.deadline_ns)
        c.t += work                                   # the tick's work
    assert deadlines == [1_000, 1_010, 1_020, 1_030, 1_040]   # no drift
    assert tk.skipped == 0


def test_ticker_skips_missed_deadlines_and_counts_them():
    c = FakeClock()
    tk = rt.AbsoluteTicker(10, start_ns=1_000, now=c.now, sleep_until=c.sleep_until)
    tk.wait()                                         # k = 0 at 1000
    c.t += 35                                         # a stall: 1035, deadlines 1010..1030 gone
    tick = tk.wait()
    assert tick.skipped == 2 and tick.k == 3 and tick.deadline_ns == 1_030
    assert tick.late_ns == 5
    assert tk.wait().deadline_ns == 1_040             # on the grid again


def test_sleep_until_does_not_return_early():
    for _ in range(5):
        d = time.monotonic_ns() + 2_000_000
        rt.sleep_until_ns(d)
        assert time.monotonic_ns() >= d
    rt.sleep_until_ns(time.monotonic_ns() - 10)       # the past: returns


# ---------------------------------------------------------------- whole-run statistics
def test_run_stats_against_exact_statistics():
    rng = random.Random(3)
    xs = [rng.lognormvariate(math.log(2e-3), 0.6) for _ in range(20000)]
    s = rt.RunStats(thresholds_s=(0.002, 0.02))
    for x in xs:
        s.add(x)
    v = sorted(xs)
    for q in (50.0, 99.0, 99.9):
        exact = v[math.ceil(q / 100 * len(v)) - 1]
        assert exact <= s.percentile(q) <= exact * 1.0101      # the bin's upper edge
    assert s.max == max(xs) and s.n == len(xs)
    assert math.isclose(s.std(), statistics.stdev(xs), rel_tol=1e-9)
    out = s.summary_ms("lat")
    assert out["lat_over_2ms"] == sum(x > 0.002 for x in xs)
    assert out["lat_over_20ms"] == sum(x > 0.02 for x in xs)
    assert out["lat_max_ms"] == 1e3 * max(xs)


def test_run_stats_edges():
    s = rt.RunStats()
    assert s.summary_ms("x") == {} and math.isnan(s.percentile(50))
    for x in (0.0, 5e3, float("nan"), 1e-3):          # below lo, above hi, not finite
        s.add(x)
    assert s.n == 3 and s.max == 5e3
    assert s.percentile(100) == 5e3 and s.percentile(1) == s.lo


# ---------------------------------------------------------------- every sample accounted for
def test_ledger_accounts_for_every_sample():
    led = rt.SampleLedger(max_age_ns=100)
    for stamp in (0, 10, 20, 30):
        led.publish(stamp)
    assert led.answer(10, 15) == rt.FRESH
    assert led.answer(10, 16) == rt.OTHER             # a second answer: no pending sample
    assert led.answer(0, 150) == rt.STALE             # 150 ns old: refused
    assert led.expire(125) == 2                       # 0 and 20 were never answered in time
    assert led.answer(30, 60) == rt.FRESH
    s = led.summary()
    assert s["samples_published"] == 4
    assert s["samples_answered"] + s["samples_lost"] + s["samples_pending"] == 4
    assert (s["samples_answered"], s["samples_lost"], s["forces_stale_refused"]) == (2, 2, 1)
    assert led.stale_max_age_ns == 150


def test_ledger_bounded():
    led = rt.SampleLedger(max_age_ns=10**12, capacity=3)
    for stamp in range(5):
        led.publish(stamp)
    assert len(led.pending) == 3 and led.lost == 2


def test_loop_thread_runs_on_deadlines_and_stops():
    ticks = []
    loop = rt.LoopThread(2_000_000, ticks.append).start()
    t_end = time.monotonic() + 5.0
    while len(ticks) < 10 and time.monotonic() < t_end:
        time.sleep(0.01)
    loop.stop()
    assert not loop.thread.is_alive() and loop.error is None
    assert len(ticks) >= 10
    d = [t.deadline_ns for t in ticks]
    assert all((b - a) % 2_000_000 == 0 and b > a for a, b in zip(d, d[1:]))
    assert all(t.woke_ns >= t.deadline_ns for t in ticks)


def test_loop_thread_error_ends_the_loop_and_is_reported():
    seen = []

    def step(tick):
        raise RuntimeError("boom")
    loop = rt.LoopThread(1_000_000, step, on_error=seen.append).start()
    loop.thread.join(5.0)
    assert isinstance(loop.error, RuntimeError) and seen == [loop.error]


def test_window_stats_cover_the_recent_values_only():
    w = rt.WindowStats(n=100)
    for _ in range(300):
        w.add(0.5)                    # old values, pushed out
    for _ in range(150):
        w.add(0.001)                  # recent: the last full window and the one being filled
    s = w.summary_ms("x")
    assert s["x_n"] == 450
    assert math.isclose(s["x_max_ms"], 1.0) and s["x_p99_ms"] <= 1.0
    assert math.isclose(s["x_std_ms"], 0.0, abs_tol=1e-9)
    w.add(0.004)
    assert math.isclose(w.summary_ms("x")["x_max_ms"], 4.0)


def test_merged_moments_equal_the_whole():
    rng = random.Random(5)
    a, b = rt.RunStats(), rt.RunStats()
    xs = [rng.random() for _ in range(1000)]
    for x in xs[:300]:
        a.add(x)
    for x in xs[300:]:
        b.add(x)
    m = a.merged(b)
    assert m.n == 1000 and math.isclose(m.mean, statistics.fmean(xs))
    assert math.isclose(m.std(), statistics.stdev(xs), rel_tol=1e-9)
    assert m.max == max(xs) and sum(m.bins) == 1000


class _FakeNode:
    def __init__(self, sim):
        self.sim = sim

    def get_name(self):
        return "fake"

    def get_parameter(self, name):
        assert name == "use_sim_time"

        class P:
            value = self.sim
        return P()


def test_lockstep_nodes_get_no_priority_but_the_collector_policy(capsys):
    env = {"CSAD_RT_PRIORITY": "120", "CSAD_RT_GC_THRESHOLD": "900"}
    before = gc.get_threshold()
    try:
        out = rt.apply_from_env(_FakeNode(sim=True), env={**env, "CSAD_RT_PRIORITY": "30"})
        assert out.name == "fake" and out.config.priority == 0
        assert any("lockstep" in w for w in out.warnings)
        assert gc.get_threshold()[0] == 900
        assert not any("SCHED_FIFO" in d for d in out.done)
    finally:
        gc.set_threshold(*before)
    assert rt.simulated_time(_FakeNode(sim=False)) is False
    assert rt.simulated_time(object()) is False


def test_run_stats_remember_when_the_maximum_happened():
    s = rt.RunStats()
    for i, x in enumerate((1e-3, 5e-3, 2e-3)):
        s.add(x, at_s=float(i))
    assert s.max_at_s == 1.0 and s.summary_ms("x")["x_max_at_s"] == 1.0
