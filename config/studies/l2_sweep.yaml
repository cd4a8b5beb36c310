# Table 4.5 widened: the L1 law's predictor gain L2, unconstrained L1 on lab session 2 (lab2
# profile, estimator in the loop, lab-like mocap faults), as Table 4.5 (`--study l2` runs
# exactly its two values, 4.8 pi and 14.4 pi, from campaign.py). The thesis chose L2 = 14.4 pi
# (Table 4.6), the profile's own value: the run marked "thesis" on the figures.
name: l2_sweep
description: "Table 4.5 widened: the L1 predictor gain L2 from 1.2 pi to 28.8 pi (lab2, unconstrained L1)"
profile: lab2
fixed:
  controller.law: l1
  controller.handling: none
axes:
  controller.l1.l2:   # 1.2, 2.4, 4.8, 9.6, 14.4, 28.8 pi
    values: [3.7699111843077517, 7.5398223686155035, 15.079644737231007, 30.159289474462014, 45.23893421169302, 90.47786842338604]
sampling: grid
seeds: [1, 2, 3]
max_time_s: 900
metrics: [iae, iaew, iadc, energy, e_max, iae_truth, completed, sim_time_s]
reference: true
