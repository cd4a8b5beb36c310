# Nominal plant: the controller's own model, no noise, no faults, no limits (for proofs).
/**/plant:
  ros__parameters:
    seed: 1
    dynamics: {vessel: lab2}
    thrusters: {limit: [0.0, 0.0, 0.0]}
    mocap: {capture_rate_hz: 100.0, noise_enabled: false}
/**/estimator:
  ros__parameters:
    kind: thesis
/**/controller:
  ros__parameters:
    vessel: lab2
    handling: none
/**/guidance:
  ros__parameters: {size_m: 2.0}
/**/metrics:
  ros__parameters: {max_time_s: 900.0}
/**/pipeline:
  ros__parameters:
    feedback: truth   # estimator | measured (the plant's noisy pose and velocity) | truth
