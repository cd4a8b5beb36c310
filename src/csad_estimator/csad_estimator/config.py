"""Estimator configuration (Section 4.3.1, Table 4.3, and the model-based option).

Kind ``thesis`` is the fault-tolerant estimator of Section 4.3.1; its derivative filter is
``derivative``: ``tracking`` (the default; a per-capture alpha-beta-gamma tracking filter, this
project's) or ``smoothing`` (the thesis' own eqs. 4.4-4.7). Kind ``plain`` is the lab's original
filter (eqs. 4.4-4.7 with no limits and no freeze handling)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from csad_model.config import ConfigError, param

KINDS = ("thesis", "observer", "plain")
#: the derivative filter of kind thesis (EstimatorConfig.derivative)
DERIVATIVES = ("tracking", "smoothing")


@dataclass(frozen=True)
class EstimatorConfig:
    kind: str = param("thesis", "thesis: the fault-tolerant estimator of Section 4.3.1 (freeze "
                      "test, Table 4.3 limits, dead reckoning (4.8)-(4.9), re-initialisation "
                      "(4.10)-(4.11)) around the derivative filter chosen by `derivative` "
                      "(default tracking, not the thesis' own; smoothing: the thesis' eqs. "
                      "4.4-4.7); observer: the model-based nonlinear observer; plain: the lab's "
                      "original derivative filter (eqs. 4.4-4.7 without limits or freeze "
                      "handling), for comparison", choices=KINDS)
    derivative: str = param("tracking", "kind thesis's derivative filter: tracking (the "
                            "default) = a per-capture alpha-beta-gamma tracking filter, this "
                            "project's, not in the thesis (bandwidth_rad_s, tracking_order); "
                            "smoothing = the thesis' own eqs. 4.4-4.7 (position smoothing a, "
                            "difference over the 100 Hz sample, derivative smoothing b, rotation "
                            "to body) at every sample, held repeats included, with Table 4.3's "
                            "limits. tracking is the default because it meets issue 11's aim "
                            "(worst velocity error at most 12 mm/s, 12 mrad/s at 20-200 Hz "
                            "capture with freezes, jumps and a drop-out, no flags) and smoothing "
                            "does not: benchmarks/estimator_rates.py --seeds 1 gives tracking "
                            "8.4, 9.4 mm/s, 5.0 mrad/s and smoothing 17.7, 19.7 mm/s, 10.8 "
                            "mrad/s (surge, sway, yaw; smoothing is worst at 20 Hz capture, "
                            "where it differentiates each hold as a step)",
                            choices=DERIVATIVES)
    vessel: str = param("lab2", "vessel model of the observer")
    rate_hz: float = param(100.0, "rate of the measurement stream (Hz); h = 1 / rate",
                           lo=1.0, hi=2000.0)
    capture_rate_hz: float = param("auto", "capture rate of the mocap behind the stream (Hz), or "
                                   "auto (the default): learned from the stream (the lengths of "
                                   "the runs of identical samples); 20 in the thesis' lab 1, "
                                   "about 50 in the 2017 logs. A number is used from the first "
                                   "sample and checked against the stream",
                                   lo=0.1, hi=2000.0, choices=("auto",))
    capture_rate_lock: bool = param(False, "use the configured capture_rate_hz even when the "
                                    "stream disagrees (the disagreement is still reported)")
    capture_rate_margin: float = param(0.2, "a configured capture rate that differs from the "
                                       "learned one by more than this fraction is reported "
                                       "(WARN) and, unless locked, replaced by the learned one",
                                       lo=0.0, lo_open=True, hi=10.0)
    learning_capture_rate_hz: float = param(20.0, "while the rate is still being learned, the "
                                            "freeze test assumes this (slow, so conservative) "
                                            "capture rate: a slow hold is not taken for a "
                                            "freeze", lo=0.1, hi=2000.0)
    capture_window_holds: int = param(48, "the capture rate is read off the last this many "
                                      "holds (runs of identical samples); a new rate is "
                                      "followed after half of them", lo=2, hi=100000)
    capture_min_holds: int = param(12, "the capture rate is known once this many holds are in "
                                   "the window", lo=1, hi=100000)
    capture_max_hold_samples: int = param(50, "a hold longer than this many samples is not a "
                                          "capture period (a freeze, a ship at rest): left out "
                                          "of the capture-rate learning", lo=1, hi=100000)
    capture_gap_samples: float = param(1.5, "no message for longer than this many samples is "
                                       "a gap in the stream: the hold across it is left out of "
                                       "the capture-rate learning", lo=1.0, lo_open=True,
                                       hi=1000.0)
    capture_change_fraction: float = param(0.1, "the learned capture rate moves (and the "
                                           "freeze threshold with it) when the stream's rate "
                                           "differs from it by more than this fraction",
                                           lo=0.0, hi=10.0)
    freeze_threshold: int = param(0, "identical samples in a row that mean frozen; 0 = from the "
                                  "rates: samples per capture + 2 (7 at 20 Hz as in the thesis)",
                                  lo=0, hi=10000)
    identical_tol: float = param(1e-8, "two samples are identical below this in every DOF",
                                 lo=0.0, hi=1e-3)
    bandwidth_rad_s: tuple = param((3.0, 1.5, 4.0), "derivative tracking: bandwidth omega "
                                   "of the per-capture tracking filter per DOF of the NED "
                                   "pose, x, y, psi (all poles at -omega; rad/s): the "
                                   "velocity noise grows as omega^1.5, the response to a "
                                   "change of acceleration takes "
                                   "about 1.5 / omega s; y is the noisiest axis of the 2017 logs",
                                   lo=0.05, hi=100.0)
    tracking_order: int = param(3, "derivative tracking: 2 = pose and velocity (alpha-beta), 3 = "
                                "with an acceleration state as well (alpha-beta-gamma: no "
                                "velocity lag under a constant acceleration, more noise)",
                                lo=2, hi=3)
    a: float = param(0.3, "derivative smoothing and kind plain: position smoothing a of eq. "
                     "(4.4) per 100 Hz sample (the thesis prints no value; 0.3 is this "
                     "project's)", lo=0.0, lo_open=True, hi=1.0)
    b: float = param(0.05, "derivative smoothing and kind plain: derivative smoothing b of eq. "
                     "(4.6) per 100 Hz sample (the thesis prints no value; 0.05 is this "
                     "project's)", lo=0.0, lo_open=True, hi=1.0)
    accel_limit: tuple = param((0.0011, 0.000454, 0.00071), "largest velocity change per "
                               "sample of accel_limit_rate_hz (100 Hz), surge, sway, yaw (m/s, "
                               "m/s, rad/s; Table 4.3; scaled by dt)", lo=0.0, lo_open=True)
    accel_limit_rate_hz: float = param(100.0, "the sample rate at which accel_limit is given "
                                       "(Table 4.3: per 100 Hz sample): a change over dt may be "
                                       "accel_limit x dt x this (derivative smoothing, the "
                                       "published velocity; derivative tracking scales by "
                                       "rate_hz), and the largest change per sample is reported "
                                       "per sample of this rate (Hz)", lo=1.0, hi=2000.0)
    silence_s: float = param(0.2, "no message for this long is silence (s)", lo=0.001, hi=60.0)
    max_stamp_jump_s: float = param(1.0, "a stamp more than this ahead of the last accepted "
                                    "one is taken provisionally (a stream resuming after a "
                                    "drop-out: used) and undone when the next sample is this "
                                    "much behind it (a single future stamp: refused); a stamp "
                                    "this much behind is a clock gone back when the next "
                                    "continues from it (s)", lo=0.01, hi=3600.0)
    dr_accel_fade_s: float = param(0.5, "derivative tracking (tracking_order 3): while "
                                   "dead reckoning, the velocity follows the last estimated "
                                   "acceleration, fading with this time constant (s)",
                                   lo=0.01, hi=60.0)
    dead_reckoning_limit_s: float = param(5.0, "dead reckoning longer than this: estimate lost "
                                          "(s)", lo=0.01, hi=600.0)
    jump_test: bool = param(True, "refuse single samples that jump further than jump_m from the "
                            "prediction")
    jump_m: float = param(0.01, "jump test threshold on position (m)", lo=0.0, lo_open=True)
    jump_rad: float = param(math.radians(2.0), "jump test threshold on heading (rad)",
                            lo=0.0, lo_open=True)
    jump_sigma: float = param(5.0, "the jump threshold on position is at least this many "
                              "innovation standard deviations (of the variance test)",
                              lo=0.0, lo_open=True, hi=100.0)
    jump_accept_after: int = param(5, "a jump that persists this many samples is accepted as "
                                   "the new position", lo=1, hi=1000)
    variance_window: int = param(200, "samples in the variance test window", lo=10, hi=100000)
    variance_limit_m: float = param(0.005, "innovation std above this fails the variance test "
                                    "(m)", lo=0.0, lo_open=True)
    recovery_samples: int = param(20, "samples in 'recovering' after a freeze or silence "
                                  "(at least; it lasts until the pose has caught up)",
                                  lo=0, hi=10000)
    recovery_caught_up_m: float = param(0.005, "recovering ends (after recovery_samples) "
                                        "when the published position is within this of the "
                                        "measured one in x and y (m)", lo=0.0, lo_open=True,
                                        hi=10.0)
    recovery_caught_up_rad: float = param(0.01, "... and the published heading within this "
                                          "of the measured one (rad)", lo=0.0, lo_open=True,
                                          hi=math.pi)
    recovery_rate: tuple = param((0.05, 0.05, 0.05), "while recovering, the largest pose "
                                 "correction beyond the predicted motion (m/s, m/s, rad/s): the "
                                 "dead-reckoning error is absorbed gradually, not in a step that "
                                 "would kick the controller", lo=0.0, lo_open=True)
    recovery_accel_factor: float = param(0.5, "while recovering, the velocity may change by "
                                         "this fraction of accel_limit per sample (the "
                                         "dead-reckoned velocity is corrected gently)",
                                         lo=0.0, lo_open=True, hi=1.0)
    # observer gains (per DOF): a second-order complementary filter with a disturbance state
    obs_omega: tuple = param((1.5, 1.5, 1.5), "observer bandwidth per DOF (rad/s)", lo=0.0,
                             lo_open=True, hi=100.0)
    obs_zeta: tuple = param((1.0, 1.0, 1.0), "observer damping per DOF", lo=0.0, lo_open=True)
    obs_bias_gain: tuple = param((0.5, 0.5, 0.2), "disturbance (bias) gain per DOF (N/m per s)",
                                 lo=0.0)
    obs_max_correction_s: float = param(0.2, "the observer's correction after a gap between "
                                        "captures is scaled by the gap, at most this long (s)",
                                        lo=0.001, hi=10.0)

    # how far to trust an estimate (the pose and twist variances of state/estimate; lost is
    # the contract's csad_common.msgs.LOST_VARIANCE, not a parameter)
    pose_variance_m2: float = param(1e-6, "pose variance (x, y) of an estimate from a "
                                    "measurement (m^2)", lo=0.0, lo_open=True, hi=1.0)
    dead_reckoning_drift_m_s: float = param(0.02, "while dead reckoning the pose standard "
                                            "deviation grows by this per second (m/s)",
                                            lo=0.0, hi=10.0)
    heading_variance_ratio: float = param(0.1, "the heading variance (rad^2) is this times the "
                                          "position variance (m^2)", lo=0.0, lo_open=True,
                                          hi=100.0)
    twist_variance: float = param(1e-6, "twist variance (u, v, r) of an estimate that is not "
                                  "lost ((m/s)^2, (rad/s)^2)", lo=0.0, lo_open=True, hi=1.0)

    # plausibility of the input (industrial DP: a position reference outside the basin is wrong)
    max_position_m: float = param(100.0, "a position with |x| or |y| above this is not in the "
                                  "basin (the MC lab's is 40 m x 6.45 m): refused (m)",
                                  lo=1.0, hi=1e6)
    max_tilt_rad: float = param(math.radians(20.0), "a pose quaternion tilted (roll/pitch) "
                                "more than this is not a ship on the water: refused (rad)",
                                lo=0.0, lo_open=True, hi=math.pi)
    quaternion_norm_range: tuple = param((0.5, 2.0), "a pose quaternion with its norm in this "
                                         "range is normalised (and counted when off by more "
                                         "than quaternion_count_tol); outside it (a zero "
                                         "quaternion) refused", lo=0.0, lo_open=True, hi=1e6)
    quaternion_normalise_tol: float = param(1e-6, "a quaternion whose norm is off 1 by more "
                                            "than this is normalised", lo=0.0, hi=0.5)
    quaternion_count_tol: float = param(1e-3, "... and counted (quaternion_normalised) when off "
                                        "by more than this", lo=0.0, hi=0.5)
    state_position_factor: float = param(1.1, "the estimator's own position beyond this times "
                                         "max_position_m is not plausible: the estimator "
                                         "starts again", lo=1.0, hi=100.0)
    max_speed: tuple = param((5.0, 5.0, 5.0), "an estimated velocity beyond this (m/s, m/s, "
                             "rad/s) is not the model ship's: the estimator starts again",
                             lo=0.0, lo_open=True, hi=1e3)
    max_force: tuple = param((50.0, 50.0, 50.0), "the observer takes an applied force beyond "
                             "this (N, N, N m) as clamped to it (and counts it): a wrong "
                             "force must not drive the estimate off", lo=0.0, lo_open=True,
                             hi=1e6)

    @property
    def capture_auto(self) -> bool:
        return self.capture_rate_hz == "auto"

    def freeze_run(self, capture_rate_hz: float | None = None) -> int:
        """Identical samples in a row that mean frozen, at ``capture_rate_hz`` (default: the
        configured rate, or the conservative learning rate when it is auto)."""
        if self.freeze_threshold:
            return self.freeze_threshold
        if capture_rate_hz is None:
            capture_rate_hz = (self.learning_capture_rate_hz if self.capture_auto
                               else self.capture_rate_hz)
        # a learned rate a little below a whole number of samples (49.5 Hz) is that number
        per_capture = max(1, math.ceil(self.rate_hz / capture_rate_hz - 0.25))
        return per_capture + 2

    def validate(self):
        lo, hi = self.quaternion_norm_range
        if not lo <= 1.0 <= hi:
            raise ConfigError(f"quaternion_norm_range {list(self.quaternion_norm_range)} must "
                              "contain 1")
        if self.capture_min_holds > self.capture_window_holds:
            raise ConfigError(f"capture_min_holds {self.capture_min_holds} must be at most "
                              f"capture_window_holds {self.capture_window_holds}")
        if self.quaternion_count_tol < self.quaternion_normalise_tol:
            raise ConfigError(f"quaternion_count_tol {self.quaternion_count_tol:g} must be at "
                              f"least quaternion_normalise_tol {self.quaternion_normalise_tol:g}")
