# Table 4.5's study: the L1 law's predictor gain L2 on lab session 2 (lab2 profile, estimator in
# the loop, lab-like mocap faults, MRS with the Table 4.6 limits). The thesis chose
# L2 = 14.4 pi (Table 4.6), the profile's own value: the run marked "thesis" on the figures.
# The values are halvings and a doubling of 14.4 pi.
name: l2
description: "Table 4.5: the L1 predictor gain L2 (lab2, L1 with MRS), Monte Carlo over seeds"
profile: lab2
fixed:
  controller.law: l1
  controller.handling: mrs
axes:
  controller.l1.l2:
    values: [5.654866776461628, 11.309733552923255, 22.61946710584651, 45.23893421169302, 90.47786842338604]   # 1.8, 3.6, 7.2, 14.4, 28.8 pi
sampling: grid
seeds: [1, 2, 3]
max_time_s: 900
metrics: [iae, iaew, iadc, energy, e_max, iae_truth, completed, sim_time_s]
reference: true
