"""The estimator's hot-path shortcuts give what the plain computation gives (issue 15: the twin
sped up bit for bit): the capture-rate learner re-evaluates its histogram only when it changed,
and the tracking filter keeps its gains per capture interval."""
import math
import random

import pytest

from csad_estimator.capture import CaptureRateLearner, rate_of
from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_estimator.filters import tracking_gains

pytestmark = pytest.mark.core


def test_learner_shortcut_equals_a_fresh_evaluation_of_the_histogram():
    rnd = random.Random(3)
    lr = CaptureRateLearner(100.0, window=16, min_holds=4)
    t, k, checked = 0.0, 0, 0
    for i in range(4000):
        # steady stretches (the shortcut) and changes of rate and jitter (a real change)
        hold = (2 if (i // 500) % 2 == 0 else 5) + (1 if rnd.random() < 0.1 else 0)
        for j in range(hold):
            k += 1
            t = k / 100.0
            lr.observe(t, j == 0)
        if len(lr.holds) >= lr.min_holds:
            assert lr._last_rate == rate_of(lr.counts, lr.fs)
            fresh = rate_of(lr.counts, lr.fs)
            assert lr.rate_hz is not None and abs(lr.rate_hz - fresh) <= \
                lr.change_fraction * lr.rate_hz + 1e-12
            checked += 1
    assert checked > 3000
    assert lr.changes >= 2          # it did follow the changes of rate


def test_tracking_gains_kept_per_interval_are_the_gains_of_that_interval():
    cfg = EstimatorConfig(capture_rate_hz=50.0)
    est = make_estimator(cfg)
    k = 0
    for i in range(3000):
        k += 1
        t = k / 100.0
        # a pose that moves: a new capture every other sample, held in between
        x = 0.01 * math.sin(0.002 * (k - k % 2))
        r = est.step(t, (x, 0.5 * x, 0.1 * x))
        assert r.answered
        if est._gains_h is not None:
            assert est._gains == tracking_gains(est._gains_h, cfg.bandwidth_rad_s,
                                                cfg.tracking_order)
    # the cache holds the few intervals a sum of sample steps makes, no more
    assert 1 <= len(est._gains_cache) <= 64
