"""The loop closes on what the thrusters give (issue 17): L1's predictor, I&I's adaptation and the
MRS state integrate the attained force (``attained.source: topic``, ``Controller.set_attained``).

The windup this fixes, from the mathematics: L1's predictor (2.57) predicts
M nu^' = tau + R^T w^ - C nu - D nu. If tau is the applied force but the thrusters give less,
the predicted acceleration exceeds the real one by M^-1 (tau - tau_attained), the adaptation
(2.60) drives w^ to -(tau - tau_attained) in NED, the law (2.62) adds -R^T w^ to its output, the
applied force grows, and so on until the projection stops w^ at its bound: the estimate of a
disturbance that is not there. I&I's disturbance parameters phi[8:] see the same error
e = tau - M alpha' - C nu + g nu + Phi theta. With the attained force the prediction is the
truth and nothing winds up.
"""
import pytest

from csad_control.core import Controller, Target

from closed_loop import MODEL, config, simulate

pytestmark = pytest.mark.core

LIMIT = (0.3, 0.3, 0.2)          # what the (saturated) thrusters give (N, N, N m)
TARGET = (5.0, 3.0, 0.5)         # far: the law asks more than LIMIT for the whole run
T_END = 60.0


def _saturate(tau):
    return tuple(max(-lim, min(lim, x)) for x, lim in zip(tau, LIMIT))


def _run(law, handling, source, *, actuator=_saturate):
    cfg = config(law=law, handling=handling, **{"attained.source": source})
    return simulate(cfg, TARGET, T_END, actuator=actuator, feed_attained=source == "topic")


def _disturbance_estimate(ctl):
    return ctl.l1.w_hat if ctl.config.law == "l1" else ctl.ii.phi_hat[8:]


@pytest.mark.parametrize("law", ["l1", "ii"])
def test_a_saturated_actuator_winds_the_adaptation_up_only_with_the_applied_force(law):
    ctl_applied, _ = _run(law, "none", "applied")
    ctl_attained, log = _run(law, "none", "topic")
    bound = ctl_applied.config.l1.w_max if law == "l1" else ctl_applied.config.ii.phi_max[8:]
    # the applied force: the surge estimate runs to its bound, the applied force far above
    # what the thrusters give
    w = _disturbance_estimate(ctl_applied)
    assert abs(w[0]) == pytest.approx(bound[0]), w
    assert abs(ctl_applied.tau_applied[0]) > 10 * LIMIT[0]
    # the attained force: no disturbance is there, and the estimate stays far from its bound
    w = _disturbance_estimate(ctl_attained)
    assert all(abs(w[i]) < 0.15 * bound[i] for i in range(3)), w
    if law == "l1":
        assert all(abs(x) < 0.05 for x in w), w      # L1's w^ estimates the true w = 0
        assert not ctl_attained.l1.saturated
    assert ctl_attained.attained_used == len(log) - 1 and ctl_attained.attained_missing == 0


@pytest.mark.parametrize("law", ["l1", "ii"])
def test_the_mrs_state_follows_the_attained_force(law):
    """Without the attained force the MRS state runs on past sat_m (its own clip); with it the
    applied force stays within one rate step of what the thrusters give."""
    ctl_applied, _ = _run(law, "mrs", "applied")
    assert ctl_applied.mrs.delta[0] > ctl_applied.config.mrs.sat_m[0]
    ctl, log = _run(law, "mrs", "topic")
    rate = ctl.config.mrs.sat_r
    assert abs(ctl.mrs.delta[0]) <= LIMIT[0] + rate[0] * 0.01 + 1e-12
    applied = ctl.tau_applied
    attained = _saturate(applied)
    assert all(abs(applied[i] - attained[i]) <= rate[i] * 0.01 + 1e-12 for i in range(3))


@pytest.mark.parametrize("law", ["npnv", "l1", "ii"])
@pytest.mark.parametrize("handling", ["none", "mrs", "mrs+cg"])
def test_attained_equal_to_applied_changes_nothing_bit_for_bit(law, handling):
    _, log_applied = _run(law, handling, "applied", actuator=None)
    ctl, log_topic = _run(law, handling, "topic", actuator=None)
    assert (log_applied == log_topic).all()
    assert ctl.attained_missing == 0


def test_no_attained_force_for_a_tick_falls_back_to_the_applied_one_and_is_counted():
    target = Target(TARGET)
    a = Controller(config(law="l1", handling="mrs"), MODEL)
    b = Controller(config(law="l1", handling="mrs", **{"attained.source": "topic"}), MODEL)
    for k in range(100):
        t = k * 0.01
        oa = a.step(t, (0.001 * k, 0.0, 0.0), (0.1, 0.0, 0.0), target)
        ob = b.step(t, (0.001 * k, 0.0, 0.0), (0.1, 0.0, 0.0), target)
        assert oa.tau_applied == ob.tau_applied
        if k % 10 == 3:
            b.set_attained(ob.tau_applied, t + 0.005)   # stamped for no tick: not used
    assert b.attained_missing == 99 and b.attained_used == 0
    d = b.diagnostics()
    assert d["attained_source"] == "topic" and d["attained_missing"] == 99
    assert "attained_missing" not in a.diagnostics()


def test_attained_pending_says_when_the_previous_ticks_force_has_not_arrived():
    ctl = Controller(config(law="l1", **{"attained.source": "topic"}), MODEL)
    assert not ctl.attained_pending()                  # nothing answered yet
    out = ctl.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), Target(TARGET))
    assert ctl.attained_pending()
    ctl.set_attained(out.tau_applied, 0.0)
    assert not ctl.attained_pending()
    off = Controller(config(law="l1"), MODEL)
    off.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), Target(TARGET))
    assert not off.attained_pending()                  # source applied: never waits


def test_a_non_finite_attained_force_is_refused_counted_and_does_not_poison_l1():
    """Review of #17: integrated, a NaN attained force makes w^ NaN for good (every later answer
    a safe step); refused, the tick falls back to the applied force and is counted."""
    target = Target(TARGET)
    ctl = Controller(config(law="l1", handling="mrs", **{"attained.source": "topic"}), MODEL)
    for k in range(50):
        t = k * 0.01
        out = ctl.step(t, (0.001 * k, 0.0, 0.0), (0.1, 0.0, 0.0), target)
        ctl.set_attained((float("nan"), 0.0, 0.0) if k == 10 else out.tau_applied, t)
    assert ctl.attained_refused == 1 and ctl.attained_missing == 1
    assert ctl.diagnostics()["attained_refused"] == 1
    assert all(x == x for x in ctl.l1.w_hat), ctl.l1.w_hat       # no NaN
    ctl.set_attained((0.1, 0.0, 0.0), float("inf"))
    assert ctl.attained_refused == 2
