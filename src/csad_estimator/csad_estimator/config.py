"""Estimator configuration (Section 4.3.1, Table 4.3, and the model-based option)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from csad_model.config import param

KINDS = ("thesis", "observer", "plain")


@dataclass(frozen=True)
class EstimatorConfig:
    kind: str = param("thesis", "thesis: the derivative filter of eqs. 4.4-4.11; observer: the "
                      "model-based nonlinear observer; plain: the lab's original derivative "
                      "filter (no limits, no freeze handling), for comparison", choices=KINDS)
    vessel: str = param("lab2", "vessel model of the observer")
    rate_hz: float = param(100.0, "rate of the measurement stream (Hz); h = 1 / rate",
                           lo=1.0, hi=2000.0)
    capture_rate_hz: float = param(20.0, "capture rate of the mocap behind the stream (Hz): "
                                   "20 (thesis), about 50 (2017 logs)", lo=0.1, hi=2000.0)
    freeze_threshold: int = param(0, "identical samples in a row that mean frozen; 0 = from the "
                                  "rates: samples per capture + 2 (7 at 20 Hz as in the thesis)",
                                  lo=0, hi=10000)
    identical_tol: float = param(1e-8, "two samples are identical below this in every DOF",
                                 lo=0.0, hi=1e-3)
    a: float = param(0.3, "position smoothing a of eq. (4.4)", lo=0.0, lo_open=True, hi=1.0)
    b: float = param(0.05, "derivative smoothing b of eq. (4.6)", lo=0.0, lo_open=True, hi=1.0)
    accel_limit: tuple = param((0.0011, 0.000454, 0.00071), "largest velocity change per "
                               "100 Hz sample, surge, sway, yaw (Table 4.3; scaled by dt)",
                               lo=0.0, lo_open=True)
    silence_s: float = param(0.2, "no message for this long is silence (s)", lo=0.001, hi=60.0)
    dead_reckoning_limit_s: float = param(5.0, "dead reckoning longer than this: estimate lost "
                                          "(s)", lo=0.01, hi=600.0)
    jump_test: bool = param(True, "refuse single samples that jump further than jump_m from the "
                            "prediction")
    jump_m: float = param(0.01, "jump test threshold on position (m)", lo=0.0, lo_open=True)
    jump_rad: float = param(math.radians(2.0), "jump test threshold on heading (rad)",
                            lo=0.0, lo_open=True)
    jump_accept_after: int = param(5, "a jump that persists this many samples is accepted as "
                                   "the new position", lo=1, hi=1000)
    variance_window: int = param(200, "samples in the variance test window", lo=10, hi=100000)
    variance_limit_m: float = param(0.005, "innovation std above this fails the variance test "
                                    "(m)", lo=0.0, lo_open=True)
    recovery_samples: int = param(20, "samples in 'recovering' after a freeze or silence "
                                  "(at least; it lasts until the pose has caught up)",
                                  lo=0, hi=10000)
    recovery_rate: tuple = param((0.05, 0.05, 0.05), "while recovering, the largest pose "
                                 "correction beyond the predicted motion (m/s, m/s, rad/s): the "
                                 "dead-reckoning error is absorbed gradually, not in a step that "
                                 "would kick the controller", lo=0.0, lo_open=True)
    recovery_accel_factor: float = param(0.1, "while recovering, the velocity may change by "
                                         "this fraction of accel_limit per sample (the "
                                         "dead-reckoned velocity is corrected gently)",
                                         lo=0.0, lo_open=True, hi=1.0)
    # observer gains (per DOF): a second-order complementary filter with a disturbance state
    obs_omega: tuple = param((1.5, 1.5, 1.5), "observer bandwidth per DOF (rad/s)", lo=0.0,
                             lo_open=True, hi=100.0)
    obs_zeta: tuple = param((1.0, 1.0, 1.0), "observer damping per DOF", lo=0.0, lo_open=True)
    obs_bias_gain: tuple = param((0.5, 0.5, 0.2), "disturbance (bias) gain per DOF (N/m per s)",
                                 lo=0.0)

    def freeze_run(self) -> int:
        """Identical samples in a row that mean frozen."""
        if self.freeze_threshold:
            return self.freeze_threshold
        per_capture = max(1, int(round(self.rate_hz / self.capture_rate_hz)))
        return per_capture + 2
