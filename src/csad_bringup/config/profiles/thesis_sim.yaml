# Chapter 3 simulation (Table 3.3): the lab-1 model (Table 2.1) with the uncertainty and noise of
# Table 3.1 (delta 1.5, sigma 2, rho 0.8) and the gains of Table 3.2. As in the thesis simulator,
# the controller is fed the noisy pose and a noisy velocity measurement directly (no estimator,
# no sample-and-hold), and the thrust is not limited by the plant.
/**/plant:
  ros__parameters:
    seed: 1
    # lab1_asym: Table 2.1 as printed (Y_rd != N_vd), as the thesis' simulator ran it
    dynamics: {vessel: lab1_asym, delta: 1.5, sigma: 2.0, rho: 0.8, rate_hz: 100.0}
    thrusters: {limit: [0.0, 0.0, 0.0], lag_s: 0.0, timeout_s: 1.0}
    mocap:
      capture_rate_hz: 100.0
      noise_enabled: true
      velocity_measurement: true
/**/estimator:
  ros__parameters:
    capture_rate_hz: 100.0
/**/controller:
  ros__parameters:
    law: l1
    handling: none
    vessel: lab1
    control_period_s: 0.1
    l1: {l2: 15.079644737231007}
    mrs:
      sat_m: [2.0, 1.5, 1.0]
      sat_r: [1.9, 1.1, 0.8]
      K: [4.0, 3.0, 2.0]
/**/guidance:
  ros__parameters:
    size_m: 2.0
/**/metrics:
  ros__parameters:
    max_time_s: 900.0
/**/pipeline:
  ros__parameters:
    feedback: measured   # estimator | measured (the plant's noisy pose and velocity) | truth
