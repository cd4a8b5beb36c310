"""Estimators: fault handling on episodes with known truth, the real 2017 logs, refusals."""
import glob
import math
from pathlib import Path

import numpy as np
import pytest

from csad_estimator.config import EstimatorConfig
from csad_estimator.core import LOST, make_estimator
from csad_common.mclab import identical_runs, read_log
from csad_model.config import build
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

pytestmark = pytest.mark.core

LOGS = sorted(glob.glob(str(Path(__file__).resolve().parents[3] / "shared/data/mclab_2017/*.tsv")))


def episode(faults, seed=3, capture=20.0, t_end=60.0):
    """A moving ship (constant thrust, turning) seen by the emulated Qualisys."""
    p = Plant(build(PlantConfig, {"seed": seed, "mocap": {
        "capture_rate_hz": capture, "noise": {"pos_filtered": [1e-10] * 3,
                                              "pos_added": [1e-10] * 3},
        "faults": faults}}))
    out = []
    tau = (2.0, 0.6, 0.3)
    for _ in range(int(t_end * 100)):
        m, _ = p.measure()
        out.append((p.t, None if m is None else m.eta_ned, p.eta, p.nu))
        p.command(tau, p.t)
        p.advance()
    return out, tau


def run_estimator(kind, data, capture=20.0, tau=None):
    est = make_estimator(build(EstimatorConfig, {"kind": kind, "capture_rate_hz": capture}))
    if tau is not None:
        est.set_applied_force(tau)
    errs, steps, prev, t_prev = [], [], None, None
    for t, meas, eta, nu in data:
        if meas is None:
            continue
        e = est.step(t, meas)
        if t > 10.0:
            errs.append(np.abs(np.array(e.nu_body) - np.array(nu)))
            if prev is not None:      # the change per 100 Hz sample
                steps.append(np.abs(np.array(e.nu_body) - prev) * 0.01 / (t - t_prev))
        prev, t_prev = np.array(e.nu_body), t
    return est, np.max(errs, axis=0), np.max(steps, axis=0)


FAULTS = {"freeze_rate": 0.1, "freeze_min_s": 0.1, "freeze_max_s": 3.0,
          "jump_rate": 0.1, "jump_size_m": 0.02, "dropout_rate": 0.05}


def test_thesis_estimator_beats_the_plain_filter_on_faults():
    data, tau = episode(FAULTS)
    est, err_t, step_t = run_estimator("thesis", data)
    _, err_p, step_p = run_estimator("plain", data)
    assert est.counters.freezes > 0 and est.counters.jumps_refused > 0
    lim = np.array(EstimatorConfig().accel_limit)
    # the velocity never changes by more than the per-sample limits (Table 4.3)
    assert np.all(step_t <= lim + 1e-12)
    # the plain filter jumps by far more at a recovery or a reflection jump
    assert np.all(step_p[:2] > 5 * lim[:2])
    assert err_t[0] < 0.5 * err_p[0] and err_t[1] < 0.5 * err_p[1]


def test_observer_dead_reckons_with_the_model_through_freezes():
    data, tau = episode({"freeze_rate": 0.1, "freeze_min_s": 1.0, "freeze_max_s": 3.0})
    est, err_o, _ = run_estimator("observer", data, tau=tau)
    _, err_p, _ = run_estimator("plain", data)
    assert est.counters.freezes > 0
    assert err_o[0] < 0.05 and err_o[0] < 0.3 * err_p[0]


def test_freeze_threshold_follows_the_capture_rate():
    assert EstimatorConfig(capture_rate_hz=20.0).freeze_run() == 7      # the thesis' 7
    assert EstimatorConfig(capture_rate_hz=50.0).freeze_run() == 4
    assert EstimatorConfig(freeze_threshold=9).freeze_run() == 9


def test_refusals_are_counted_and_lose_nothing():
    est = make_estimator(EstimatorConfig())
    est.step(0.0, (0.0, 0.0, 0.0))
    est.step(0.01, (0.001, 0.0, 0.0))
    e = est.step(0.01, (0.002, 0.0, 0.0))
    assert not e.accepted and est.counters.refused_duplicate_stamp == 1
    e = est.step(0.005, (0.002, 0.0, 0.0))
    assert not e.accepted and est.counters.refused_old_stamp == 1
    e = est.step(0.02, (float("nan"), 0.0, 0.0))
    assert not e.accepted and est.counters.refused_nonfinite == 1
    assert est.step(0.02, (0.002, 0.0, 0.0)).accepted


def test_silence_dead_reckons_then_reports_lost():
    cfg = build(EstimatorConfig, {"silence_s": 0.2, "dead_reckoning_limit_s": 2.0,
                                  "capture_rate_hz": 100.0})
    est = make_estimator(cfg)
    for k in range(500):
        est.step(k * 0.01, (0.001 * k, 0.0, 0.0))       # 0.1 m/s north
    assert est.tick(4.99 + 0.1) is None                  # not silent yet
    e = est.tick(4.99 + 0.5)
    assert e.mode == "dead_reckoning" and e.eta_ned[0] == pytest.approx(0.549, abs=0.01)
    e = est.tick(4.99 + 3.0)
    assert e.mode == LOST
    # the stream comes back: recovering, no velocity spike
    e = est.step(8.0, (0.8, 0.0, 0.0))
    assert e.mode == "recovering"
    assert abs(e.nu_body[0] - 0.1) < 0.01


def test_heading_is_unwrapped_across_pi():
    est = make_estimator(build(EstimatorConfig, {"capture_rate_hz": 100.0}))
    psi = 3.0
    for k in range(2000):
        psi_k = psi + 0.05 * k * 0.01                      # 0.05 rad/s through +pi
        e = est.step(k * 0.01, (0.0, 0.0, (psi_k + math.pi) % (2 * math.pi) - math.pi))
    assert e.nu_body[2] == pytest.approx(0.05, abs=1e-3)


@pytest.mark.skipif(not LOGS, reason="the 2017 logs (../shared/data/mclab_2017) are not here")
@pytest.mark.parametrize("derivative", ["tracking", "smoothing"])
@pytest.mark.parametrize("path", LOGS, ids=lambda p: Path(p).stem)
def test_real_logs_limits_hold_and_every_freeze_is_detected(path, derivative):
    log = read_log(path)
    cfg = build(EstimatorConfig, {"capture_rate_hz": 50.0, "derivative": derivative})
    est = make_estimator(cfg)
    prev, t_prev = None, None
    lim = np.array(cfg.accel_limit)
    for t, eta in zip(log.t_unix_s, log.eta_ned):
        e = est.step(float(t), tuple(eta))
        if prev is not None and e.accepted:      # limits per 100 Hz sample, scaled by dt
            assert np.all(np.abs(np.array(e.nu_body) - prev) <= lim * (t - t_prev) / 0.01
                          + 1e-12)
        if e.accepted:
            prev, t_prev = np.array(e.nu_body), t
    runs = np.array(identical_runs(log.eta_ned))
    expected = int((runs >= cfg.freeze_run()).sum())
    assert est.counters.freezes == expected
