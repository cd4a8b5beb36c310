"""The controller's policies in the core (issue 16): a lost estimate or a refused input gives a
safe step, counted, with the reason kept; the node and the twin call ``Controller.command``."""
import math

import pytest

from csad_control.core import Controller, ControllerError, EstimateState, Target

from closed_loop import MODEL, config

pytestmark = pytest.mark.core

ZERO = (0.0, 0.0, 0.0)
FAR = Target((2.0, 1.0, 0.3))


def _driven(law="npnv", handling="mrs", n=200):
    ctl = Controller(config(law=law, handling=handling), MODEL)
    for k in range(n):
        ctl.command(k * 0.01, ZERO, ZERO, FAR)
    return ctl


def test_a_tracked_estimate_is_answered_by_the_law_exactly_as_step():
    a = Controller(config(law="l1", handling="mrs"), MODEL)
    b = Controller(config(law="l1", handling="mrs"), MODEL)
    for k in range(300):
        eta = (0.01 * k, -0.002 * k, 0.001 * k)
        oa = a.command(k * 0.01, eta, (0.1, 0.0, 0.01), FAR, estimate=EstimateState.TRACKED)
        ob = b.step(k * 0.01, eta, (0.1, 0.0, 0.01), FAR)
        assert oa.tau_applied == ob.tau_applied and oa.tau_desired == ob.tau_desired
        assert not oa.safe and oa.reason == ""
    assert (a.safe_steps, a.lost, a.law_errors) == (0, 0, 0)


def test_a_lost_estimate_ramps_the_force_to_zero_and_is_counted_with_its_reason():
    ctl = _driven()
    start = ctl.tau_applied
    assert max(abs(x) for x in start) > 0.1
    cfg = ctl.config
    prev = start
    for k in range(200, 260):
        # the pose of a lost estimate is not used: a wild one changes nothing
        out = ctl.command(k * 0.01, (1e3, -1e3, 3.0), ZERO, FAR, estimate=EstimateState.LOST)
        assert out.safe and "lost" in out.reason
        for i in range(3):
            assert abs(out.tau_applied[i]) <= abs(prev[i])
            assert abs(prev[i]) - abs(out.tau_applied[i]) <= (cfg.mrs.sat_r[i] * 0.01 + 1e-12)
        prev = out.tau_applied
    assert (ctl.lost, ctl.safe_steps, ctl.law_errors) == (60, 60, 0)
    assert "lost" in ctl.safe_reason and ctl.diagnostics()["safe_stop"]
    # back to a tracked estimate: a normal answer clears the reason, bumplessly (MRS rate)
    out = ctl.command(2.6, ZERO, ZERO, FAR)
    assert not out.safe and ctl.safe_reason == ""
    assert all(abs(out.tau_applied[i] - prev[i]) <= cfg.mrs.sat_r[i] * 0.01 + 1e-12
               for i in range(3))


def test_a_refused_input_is_a_safe_step_counted_as_a_law_error():
    ctl = _driven(handling="none")
    t_last = ctl.t_prev
    with pytest.raises(ControllerError, match="time went back"):
        ctl.step(t_last - 0.05, ZERO, ZERO, FAR)         # step itself refuses ...
    out = ctl.command(t_last - 0.05, ZERO, ZERO, FAR)  # ... command answers with a safe step
    assert out.safe and "time went back" in out.reason
    out = ctl.command(t_last + 0.01, (math.nan, 0.0, 0.0), ZERO, FAR)
    assert out.safe and "non-finite" in ctl.safe_reason
    assert ctl.law_errors == 2 and ctl.safe_steps == 2 and ctl.lost == 0
    d = ctl.diagnostics()
    assert (d["law_errors"], d["safe_steps"], d["lost"]) == (2, 2, 0)


def test_estimate_state_from_the_estimator_mode():
    assert EstimateState.from_mode("lost") is EstimateState.LOST
    for mode in ("normal", "frozen", "dead_reckoning", "recovering", "truth", "measured"):
        assert EstimateState.from_mode(mode) is EstimateState.TRACKED


def test_safe_step_from_the_watchdog_keeps_its_reason():
    ctl = _driven()
    out = ctl.safe_step(2.5, "estimate is 0.80 s old")
    assert out.safe and ctl.safe_reason == "estimate is 0.80 s old" and ctl.safe_steps == 1
