# Lab session 2 (May 2018): lab-2 model and Table 4.6 gains, estimator in the loop,
# lab-like Qualisys faults (50 Hz capture, fitted to the 2017 logs with `ros2 run csad_plant
# calibrate`, which prints the two side by side), and CSAD's six azimuth thrusters as the basin
# ran them (issue 17, docs/THRUSTERS.md).
# The plant is Appendix A.3 as printed (lab2_asym: Y_rd != N_vd); the controller's model is
# Table 4.4 (lab2_table44, symmetrised), the model the thesis printed for session 2: a real
# model mismatch in the cross terms.
/**/plant:
  ros__parameters:
    seed: 1
    dynamics: {vessel: lab2_asym, delta: 1.0, sigma: 1.0, rho: 1.0, rate_hz: 100.0}
    # CSAD's six azimuths (csad_thrusters) instead of the generalized force: fixed at
    # delta = [pi, pi/4, -pi/4, 0, 5pi/4, 3pi/4] (the CCTA 2018 paper, Section II.A: the angles
    # of the thesis' experiments), positions, K_T, limits +1.5 / -0.8 N and rates from the lab's
    # cRIO initfile.m and MCSimPython; one thrust-loss factor 0.625 fitted to the measured top
    # speeds of Section 4.3.2 (`ros2 run csad_thrusters topspeed --fit`). Failures:
    # azimuths.failures.scripted (e.g. [1, 2, 80.0, 0, 0]: thruster 2 lost at 80 s for good).
    thrusters: {model: six, timeout_s: 1.0}
    mocap:
      capture_rate_hz: 50.0
      noise_enabled: true
      # noise, freezes and jumps from `ros2 run csad_bringup calibrate` against the 2017 logs:
      # real noise std about 0.5 mm (x) and 1.4 mm (y); 4.8 freezes a minute, median 4 and
      # longest 26 identical samples (emulated: 5.0 a minute, median 6, longest 24)
      noise:
        pos_filtered: [1.0e-10, 4.0e-10, 1.0e-10]
        pos_added: [2.0e-9, 1.5e-8, 1.0e-9]
      faults:
        freeze_rate: 0.07
        freeze_min_s: 0.02
        freeze_max_s: 0.3
        freeze_distribution: pareto
        jump_rate: 0.02
        jump_size_m: 0.01
        dropout_rate: 0.0
/**/estimator:
  ros__parameters:
    kind: thesis
    vessel: lab2_table44
    capture_rate_hz: 50.0
/**/controller:
  ros__parameters:
    # the forces the measured top speeds need (Section 4.3.2); with six thrusters the
    # allocator's attained force stays below them (loss factor x the linear program's maxima)
    actuator_limit: [3.436, 1.979, 1.728]
    law: l1
    handling: mrs
    # L1's predictor, I&I's adaptation and the MRS integrate what the thrusters attained
    # (control/tau_attained, the allocator's B(alpha) f after the limits and failures), not
    # the controller's own output: a saturated or lost thruster does not wind them up
    attained: {source: topic}
    vessel: lab2_table44
    control_period_s: 0.1
    l1: {l2: 45.23893421169302}
    mrs:
      sat_m: [2.88, 1.60, 1.36]
      sat_r: [2.88, 1.60, 1.36]
      K: [5.0, 2.78, 2.36]
    cg:
      K_a: [0.01, 0.01, 0.05]
      K_b: [0.05, 0.05, 0.01]
/**/guidance:
  ros__parameters:
    size_m: 2.0
    origin: [0.0, 0.0, 0.0]
/**/metrics:
  ros__parameters:
    max_time_s: 900.0
/**/pipeline:
  ros__parameters:
    feedback: estimator   # estimator | measured (the plant's noisy pose and velocity) | truth
# the allocator (csad_thrusters allocator; the twin runs the same): the lab's fixed-angle
# weighted pseudo-inverse, a saturated thruster's share redistributed to the others
/**/allocator:
  ros__parameters:
    method: pinv
    saturation: redistribute
