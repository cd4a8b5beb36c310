# Lab session 1 (March 2018): the controller uses the lab-1 model (Table 2.1) it used in that
# session; the plant, the "real" ship, is the model identified after it (Section 4.3.2: lab2,
# Appendix A.3 as printed, lab2_asym). Table 4.1 gains (L2 = 4.8 pi), the original estimator's
# setting (20 Hz capture), lab-like faults.
/**/plant:
  ros__parameters:
    seed: 1
    dynamics: {vessel: lab2_asym, delta: 1.0, sigma: 1.0, rho: 1.0, rate_hz: 100.0}
    thrusters: {limit: [3.436, 1.979, 1.728], lag_s: 0.1}
    mocap:
      capture_rate_hz: 20.0
      faults: {freeze_rate: 0.05, freeze_max_s: 3.0, jump_rate: 0.05, jump_size_m: 0.02}
/**/estimator:
  ros__parameters:
    kind: thesis
    capture_rate_hz: 20.0
/**/controller:
  ros__parameters:
    actuator_limit: [3.436, 1.979, 1.728]   # the plant's thrusters.limit: above it, WARN
    law: l1
    handling: none
    vessel: lab1
    l1: {l2: 15.079644737231007}
    mrs: {sat_m: [2.0, 1.5, 1.0], sat_r: [1.9, 1.1, 0.8], K: [4.0, 3.0, 2.0]}
/**/guidance:
  ros__parameters:
    size_m: 2.0
/**/metrics:
  ros__parameters:
    max_time_s: 900.0
/**/pipeline:
  ros__parameters:
    feedback: estimator   # estimator | measured (the plant's noisy pose and velocity) | truth
