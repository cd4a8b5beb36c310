"""The capture rate learned from the stream (issue 11): synthetic streams at many rates with
freezes, jumps and a drop-out, noise-free data, a rate change mid-stream, a configured rate
that disagrees, and the real 2017 logs (50 Hz)."""
import glob
from pathlib import Path

import numpy as np
import pytest

from csad_estimator.capture import CaptureRateLearner
from csad_estimator.config import EstimatorConfig
from csad_estimator.core import LEARNING, make_estimator
from csad_common.mclab import identical_runs, read_log
from csad_model.config import ConfigError, build
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

pytestmark = pytest.mark.core

LOGS = sorted(glob.glob(str(Path(__file__).resolve().parents[3] / "shared/data/mclab_2017/*.tsv")))
FAULTS = {"freeze_rate": 0.1, "freeze_min_s": 0.2, "freeze_max_s": 3.0, "jump_rate": 0.1,
          "jump_size_m": 0.02, "scripted": [3, 20.0, 0.5, 0.0]}


def stream(capture, faults=FAULTS, t_end=40.0, seed=4, noise=True, tau=(2.0, 0.6, 0.3)):
    """(t, measurement or None, true eta, true nu) of a moving ship seen by the emulated
    Qualisys at ``capture`` Hz, published at 100 Hz."""
    p = Plant(build(PlantConfig, {"seed": seed, "mocap": {
        "capture_rate_hz": capture, "noise_enabled": noise, "faults": faults}}))
    out = []
    for _ in range(int(t_end * 100)):
        m, _ = p.measure()
        out.append((p.t, None if m is None else m.eta_ned, p.eta, p.nu))
        p.command(tau, p.t)
        p.advance()
    return out


def feed(est, data):
    modes = []
    for t, m, _eta, _nu in data:
        if m is not None:
            modes.append((t, est.step(t, m).mode))
    return modes


@pytest.mark.parametrize("capture", [20.0, 30.0, 40.0, 50.0, 100.0, 200.0])
def test_rate_is_learned_with_freezes_jumps_and_a_dropout(capture):
    est = make_estimator(build(EstimatorConfig, {}))      # capture_rate_hz: auto
    modes = feed(est, stream(capture))
    expected = min(capture, 100.0)                        # every sample new: f_s or faster
    assert est.learner.rate_hz == pytest.approx(expected, rel=0.05)
    assert est.learner.stream_rate_hz == pytest.approx(expected, rel=0.03)
    assert est.capture_hz == est.learner.rate_hz
    # the freeze threshold is the capture's samples + 2 (7 at 20 Hz as in the thesis)
    assert est.freeze_run == EstimatorConfig(capture_rate_hz=expected).freeze_run()
    # learning is reported at the start and ends within a second
    assert modes[0][1] == LEARNING
    assert all(m != LEARNING for t, m in modes if t > 1.0)
    # holds were not taken for freezes: the injected ones only (4 s of 40 expected at most)
    assert est.counters.dead_reckoning_s < 12.0


def test_noise_free_moving_ship_is_learned_and_a_ship_at_rest_gives_no_evidence():
    est = make_estimator(build(EstimatorConfig, {}))
    feed(est, stream(20.0, faults={}, noise=False, t_end=10.0))
    assert est.learner.rate_hz == pytest.approx(20.0, rel=0.02)
    rest = make_estimator(build(EstimatorConfig, {}))
    modes = feed(rest, stream(20.0, faults={}, noise=False, t_end=3.0, tau=(0.0, 0.0, 0.0)))
    assert rest.learner.rate_hz is None and rest.capture_hz is None
    assert rest.freeze_run == 7                          # the conservative learning threshold
    assert modes[-1][1] in ("frozen", "dead_reckoning", "lost", LEARNING)


def test_a_capture_rate_change_mid_stream_is_followed_within_the_documented_holds():
    lr = CaptureRateLearner(100.0)
    t, k = 0.0, 0
    for _ in range(2000):                     # 100 Hz capture: every sample new
        lr.observe(round(k * 0.01, 6), True)
        k += 1
    assert lr.rate_hz == pytest.approx(100.0)
    k0 = k
    followed_at = None
    for i in range(2000):                     # reconfigured to 20 Hz: a new value every 5th
        lr.observe(round(k * 0.01, 6), i % 5 == 0)
        k += 1
        if followed_at is None and lr.rate_hz is not None and abs(lr.rate_hz - 20.0) < 1.0:
            followed_at = (k - k0) // 5           # holds of the new rate seen
    assert followed_at is not None and followed_at <= lr.follow_holds + 1
    assert lr.changes == 1


def test_a_configured_rate_that_disagrees_is_reported_and_replaced_unless_locked():
    data = stream(20.0, t_end=15.0)
    est = make_estimator(build(EstimatorConfig, {"capture_rate_hz": 50.0}))
    feed(est, data)
    assert "50 Hz" in est.rate_warning and "20.0 Hz" in est.rate_warning
    assert est.capture_hz == pytest.approx(20.0, rel=0.05) and est.freeze_run == 7
    d = est.diagnostics()
    assert d["capture_rate_configured_hz"] == 50.0 and d["capture_rate_warning"]
    locked = make_estimator(build(EstimatorConfig, {"capture_rate_hz": 50.0,
                                                   "capture_rate_lock": True}))
    feed(locked, data)
    assert locked.rate_warning and locked.capture_hz == 50.0 and locked.freeze_run == 4
    # the stream's holds of 5 are taken for freezes under the locked (wrong) rate
    assert locked.counters.freezes > 10 * max(1, est.counters.freezes)
    agree = make_estimator(build(EstimatorConfig, {"capture_rate_hz": 20.0}))
    feed(agree, data)
    assert agree.rate_warning == "" and agree.capture_hz == 20.0


def test_capture_rate_parameter_takes_auto_or_a_number_only():
    assert build(EstimatorConfig, {}).capture_auto
    assert build(EstimatorConfig, {"capture_rate_hz": 50}).capture_rate_hz == 50.0
    with pytest.raises(ConfigError, match="expected a number or one of auto"):
        build(EstimatorConfig, {"capture_rate_hz": "fast"})
    with pytest.raises(ConfigError, match="out of range"):
        build(EstimatorConfig, {"capture_rate_hz": 0.0})


@pytest.mark.skipif(not LOGS, reason="the 2017 logs (../shared/data/mclab_2017) are not here")
@pytest.mark.parametrize("path", LOGS, ids=lambda p: Path(p).stem)
def test_real_logs_are_learned_as_50_hz_and_limits_hold_with_no_flags(path):
    log = read_log(path)
    est = make_estimator(build(EstimatorConfig, {}))
    lim = np.array(est.config.accel_limit)
    prev = None
    for t, eta in zip(log.t_unix_s, log.eta_ned):
        e = est.step(float(t), tuple(eta))
        if prev is not None and e.accepted:
            assert np.all(np.abs(np.array(e.nu_body) - prev[1]) <= lim * (t - prev[0]) / 0.01
                          + 1e-12)
        if e.accepted:
            prev = (t, np.array(e.nu_body))
    assert est.learner.stream_rate_hz == pytest.approx(50.0, rel=0.02)
    assert est.rate_warning == ""
    runs = np.array(identical_runs(log.eta_ned))
    assert est.counters.freezes == int((runs >= 4).sum())
