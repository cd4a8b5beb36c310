"""The estimator's shape (issue 16): one interface for every kind, a mode table that the
module docstring shows, each check with its one counter, every constant a parameter, the trust
(variances) in the core, and the observer's written-out rotation equal to the model's R(psi)."""
import math
import random

import numpy as np
import pytest

from csad_estimator import checks, core
from csad_estimator.config import EstimatorConfig
from csad_estimator.core import (KIND_CLASSES, LEARNING, MODE_TABLE, MODES, Estimator,
                                 make_estimator)
from csad_model.config import ConfigError, build, specs
from csad_model.model import rot

pytestmark = pytest.mark.core

LOST_VARIANCE = 1.0e4      # the contract's value (csad_common.msgs.LOST_VARIANCE)


# ------------------------------------------------------------------ the interface
@pytest.mark.parametrize("kind", ["thesis", "observer", "plain"])
def test_every_kind_is_an_estimator_behind_the_same_interface(kind):
    est = make_estimator(build(EstimatorConfig, {"kind": kind}))
    assert isinstance(est, Estimator) and type(est) is KIND_CLASSES[kind]
    for name in ("step", "step_pose", "tick", "set_applied_force", "diagnostics", "reset",
                 "variances"):
        assert callable(getattr(est, name))
    assert est.diagnostics()["kind"] == kind
    e = est.step(1.0, (0.1, 0.2, 0.3))
    assert e.answered and e.accepted and e.eta_ned == pytest.approx((0.1, 0.2, 0.3))


def test_the_interface_is_abstract_and_an_unknown_kind_is_refused():
    with pytest.raises(TypeError):
        Estimator()                       # abstract: the kinds implement it
    with pytest.raises(TypeError):
        core.PoseEstimator(EstimatorConfig())   # the frame needs a filter
    cfg = EstimatorConfig()
    object.__setattr__(cfg, "kind", "kalman")   # past validation, to reach the factory
    with pytest.raises(ValueError, match="unknown estimator kind 'kalman'; expected one of"):
        make_estimator(cfg)


def test_plain_has_no_freeze_or_jump_test_and_thesis_has_both():
    """A held value for 2 s and a 5 cm single-sample jump: the thesis kind declares a freeze
    and refuses the jump; kind plain takes both as measurements."""
    seen = {}
    for kind in ("thesis", "plain"):
        est = make_estimator(build(EstimatorConfig, {"kind": kind, "capture_rate_hz": 100.0}))
        for k in range(600):
            x = 0.001 * k if not 200 <= k < 400 else 0.2
            if k == 500:
                x += 0.05
            est.step(k * 0.01, (x, 0.0, 0.0))
        seen[kind] = (est.counters.freezes, est.counters.jumps_refused)
    assert seen["thesis"][0] >= 1 and seen["thesis"][1] >= 1
    assert seen["plain"] == (0, 0)


# ------------------------------------------------------------------ the mode table
def test_the_mode_table_covers_every_mode_and_its_transitions_are_modes():
    assert set(MODE_TABLE) == set(MODES) - {LEARNING}     # learning is how two are reported
    for name, m in MODE_TABLE.items():
        assert m.name == name and m.on_silence in MODE_TABLE
        # a mode that dead-reckons stays in it through a silence; the others start it
        assert (m.on_silence == name) == (m.reckoning or name == "init")
        assert m.freeze_test == (not m.repeat_reckons)
    assert {n for n, m in MODE_TABLE.items() if m.shown_learning} == {"normal", "recovering"}


def test_the_module_docstring_shows_the_mode_table():
    rows = [line.split()[0] for line in core.__doc__.splitlines()
            if line and line.split()[0] in MODE_TABLE and not line.startswith(" ")]
    assert sorted(set(rows)) == sorted(MODE_TABLE)


def test_modes_follow_the_table_through_a_freeze_a_silence_and_lost():
    cfg = build(EstimatorConfig, {"capture_rate_hz": 100.0, "dead_reckoning_limit_s": 1.0,
                                  "recovery_samples": 5})
    est = make_estimator(cfg)
    modes = []
    t = 0.0
    for k in range(900):
        t = k * 0.01
        if 300 <= k < 500:
            e = est.step(t, (0.3, 0.0, 0.0))          # frozen for 2 s: frozen, then lost
        elif 600 <= k < 700:
            e = est.tick(t) if k % 10 == 0 else None   # silent for 1 s: dead reckoning
        else:
            e = est.step(t, (0.001 * k, 0.0, 0.0))
        if e is not None and (not modes or modes[-1] != e.mode):
            modes.append(e.mode)
    assert modes[:5] == ["normal", "frozen", "lost", "recovering", "normal"]
    assert "dead_reckoning" in modes[5:] and modes[-1] in ("recovering", "normal")


# ------------------------------------------------------------------ the checks and counters
COUNTERS = [f for f in checks.Counters().as_dict() if f not in ("samples", "dead_reckoning_s",
                                                                  "max_dnu_per_sample")]


def _counts(est):
    return {k: v for k, v in est.counters.as_dict().items() if k in COUNTERS}


def _steady(kind="thesis"):
    est = make_estimator(build(EstimatorConfig, {"kind": kind, "capture_rate_hz": 100.0}))
    for k in range(100):
        est.step(k * 0.01, (0.001 * k, 0.0, 0.1))
    return est


@pytest.mark.parametrize("bad, counter", [
    (lambda e: e.step(1.005, (float("nan"), 0.0, 0.1)), "refused_nonfinite"),
    (lambda e: e.step(1.005, (0.0, 1e5, 0.1)), "refused_implausible"),
    (lambda e: e.step_pose(1.005, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0), "refused_quaternion"),
    (lambda e: e.step_pose(1.005, 0.1, 0.0, 0.0, 0.0, 0.1, 1.5), "quaternion_normalised"),
    (lambda e: e.step(0.99, (0.099, 0.0, 0.1)), "refused_duplicate_stamp"),
    (lambda e: e.step(0.5, (0.099, 0.0, 0.1)), "refused_old_stamp"),
    # a single future stamp: taken provisionally, undone by the next sample on the old timeline
    (lambda e: (e.step(30.0, (0.1, 0.0, 0.1)), e.step(1.005, (0.1, 0.0, 0.1))),
     "refused_stamp_jump"),
    (lambda e: e.step(1.0, (0.2, 0.0, 0.1)), "jumps_refused"),
    (lambda e: e.set_applied_force((float("inf"), 0.0, 0.0)), "refused_force"),
    (lambda e: e.set_applied_force((1e4, 0.0, 0.0)), "force_clamped"),
], ids=lambda x: x if isinstance(x, str) else "")
def test_each_check_counts_on_its_one_counter(bad, counter):
    est = _steady()
    before = _counts(est)
    bad(est)
    after = _counts(est)
    changed = {k for k in COUNTERS if after[k] != before[k]}
    assert changed == {counter}
    assert after[counter] == before[counter] + 1


def test_a_refusal_for_the_stamp_is_not_answered_one_for_the_content_is():
    """The publish rule (Estimate.answered), the same for node, twin and replay."""
    est = _steady()
    e = est.step(0.5, (0.0, 0.0, 0.1))
    assert not e.accepted and not e.answered
    e = est.step(1.005, (float("nan"), 0.0, 0.1))
    assert not e.accepted and e.answered and e.t_s == 1.005
    e = est.step(1.01, (0.5, 0.0, 0.1))              # a jump: refused, answered dead-reckoned
    assert not e.accepted and e.answered and e.reason == "jump"


# ------------------------------------------------------------------ trust
def test_variances_lost_is_the_contract_value_and_dead_reckoning_grows_the_pose_variance():
    cfg = build(EstimatorConfig, {"capture_rate_hz": 100.0, "dead_reckoning_limit_s": 2.0})
    est = make_estimator(cfg)
    for k in range(100):
        est.step(k * 0.01, (0.001 * k, 0.0, 0.1))
    e = est.step(1.0, (0.1, 0.0, 0.1))
    pv, tv = est.variances(e, LOST_VARIANCE)
    assert pv[0] == pv[1] == cfg.pose_variance_m2 and tv == (cfg.twist_variance,) * 3
    assert pv[2] == pytest.approx(cfg.heading_variance_ratio * cfg.pose_variance_m2)
    last = pv[0]
    for k in range(1, 80):
        e = est.tick(1.0 + 0.05 * k)
        if e is None:
            continue
        pv, _ = est.variances(e, LOST_VARIANCE)
        if e.lost:
            assert pv == (LOST_VARIANCE,) * 3
            break
        # the standard deviation grows by dead_reckoning_drift_m_s per second of dead reckoning
        sd = math.sqrt(pv[0] - cfg.pose_variance_m2)
        assert sd == pytest.approx(cfg.dead_reckoning_drift_m_s * e.dead_reckoning_s)
        assert pv[0] >= last
        last = pv[0]
    else:
        pytest.fail("never lost")
    assert e.dead_reckoning_s > cfg.dead_reckoning_limit_s


# ------------------------------------------------------------------ the constants
def test_every_constant_is_a_described_parameter_with_a_range():
    new = ("accel_limit_rate_hz", "jump_sigma", "recovery_caught_up_m", "recovery_caught_up_rad",
           "obs_max_correction_s", "pose_variance_m2", "dead_reckoning_drift_m_s",
           "heading_variance_ratio", "twist_variance", "quaternion_normalise_tol",
           "quaternion_count_tol", "state_position_factor", "max_speed",
           "capture_window_holds", "capture_min_holds", "capture_max_hold_samples",
           "capture_gap_samples", "capture_change_fraction")
    by_name = {s.name: s for s in specs(EstimatorConfig)}
    for n in new:
        s = by_name[n]
        assert len(s.description) > 20 and (s.lo is not None or s.hi is not None), n
    for n, bad in (("jump_sigma", 0.0), ("accel_limit_rate_hz", 0.5), ("max_speed", (0, 1, 1))):
        with pytest.raises(ConfigError, match=n):
            build(EstimatorConfig, {n: bad})
    with pytest.raises(ConfigError, match="quaternion_count_tol"):
        build(EstimatorConfig, {"quaternion_count_tol": 1e-8})
    with pytest.raises(ConfigError, match="capture_min_holds 50 must be at most"):
        build(EstimatorConfig, {"capture_min_holds": 50})


def test_the_capture_learning_parameters_reach_the_learner():
    """At 20 Hz capture a hold is 5 samples: the rate is known after capture_min_holds holds."""
    known_at = {}
    for n in (12, 24):
        est = make_estimator(build(EstimatorConfig, {"capture_min_holds": n}))
        for k in range(2000):
            est.step(k * 0.01, (0.001 * (k // 5), 0.0, 0.0))
            if est.learner.rate_hz is not None:
                known_at[n] = k
                break
        assert est.learner.rate_hz == pytest.approx(20.0)
    # the first sample starts the first hold (a new value): the n-th hold ends at sample 5 n
    assert known_at == {12: 60, 24: 120}


def test_accel_limit_rate_is_the_unit_of_table_4_3():
    """accel_limit per sample of accel_limit_rate_hz: at 50 instead of 100 the smoothing
    derivative and the published velocity may change half as much per 0.01 s."""
    worst = {}
    for rate in (100.0, 50.0):
        est = make_estimator(build(EstimatorConfig, {
            "derivative": "smoothing", "capture_rate_hz": 100.0, "accel_limit_rate_hz": rate,
            "jump_test": False}))
        # creeping (every sample new: no freeze), then 0.5 m/s: the velocity slews up
        x = [1e-5 * k if k < 100 else 1e-3 + 0.005 * (k - 100) for k in range(300)]
        nus = [est.step(k * 0.01, (x[k], 0.0, 0.0)).nu_body for k in range(300)]
        assert est.counters.freezes == 0
        worst[rate] = np.abs(np.diff(np.array(nus)[:, 0])).max()
    limit = EstimatorConfig().accel_limit[0]
    assert worst[100.0] == pytest.approx(limit, rel=1e-9)
    assert worst[50.0] == pytest.approx(limit / 2.0, rel=1e-9)


# ------------------------------------------------------------------ R(psi)
def test_the_observers_written_out_rotation_equals_the_models():
    """ModelObserver._predict writes tau + R(psi)^T b out (the order of its sums kept, see
    there); one prediction step equals the same step with csad_model.model.rot to rounding."""
    rnd = random.Random(3)
    est = make_estimator(build(EstimatorConfig, {"kind": "observer"}))
    model = est.model
    for _ in range(200):
        eta = (rnd.uniform(-5, 5), rnd.uniform(-5, 5), rnd.uniform(-7, 7))
        nu = (rnd.uniform(-0.3, 0.3), rnd.uniform(-0.2, 0.2), rnd.uniform(-0.2, 0.2))
        b = (rnd.uniform(-2, 2), rnd.uniform(-2, 2), rnd.uniform(-0.5, 0.5))
        tau = (rnd.uniform(-3, 3), rnd.uniform(-3, 3), rnd.uniform(-1, 1))
        dt = 0.01
        est.eta_hat_u, est.nu_hat, est.b_hat, est.tau_body = eta, nu, b, tau
        est._predict(dt)
        R = rot(eta[2])
        force = np.array(tau) + R.T @ np.array(b)
        nu_dot = model.nu_dot(np.array(nu), force)
        eta_ref = np.array(eta) + dt * R @ np.array(nu)
        nu_ref = np.array(nu) + dt * np.asarray(nu_dot)
        assert np.allclose(est.eta_hat_u, eta_ref, rtol=0, atol=1e-12)
        assert np.allclose(est.nu_hat, nu_ref, rtol=0, atol=1e-12)


def test_every_reported_mode_has_a_severity_and_lost_is_an_error():
    from csad_estimator.core import SEVERITY
    assert set(SEVERITY) == set(MODES)
    assert set(SEVERITY.values()) <= {"ok", "warn", "error", "stale"}
    assert SEVERITY["lost"] == "error" and SEVERITY["normal"] == "ok"
    assert SEVERITY["learning"] == "warn" and SEVERITY["frozen"] == "warn"


def test_refused_counts_the_refusals_for_content_and_stamp_not_the_jumps():
    est = _steady()
    est.step(0.5, (0.0, 0.0, 0.1))                     # old stamp
    est.step(1.005, (float("nan"), 0.0, 0.1))          # non-finite
    est.step(1.01, (0.5, 0.0, 0.1))                    # a jump: not a refusal of the sample
    assert est.counters.refused() == 2 and est.counters.jumps_refused == 1
