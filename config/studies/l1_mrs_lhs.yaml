# L1 with MRS on lab2: the adaptation gain, the predictor gain and the MRS magnitude limits
# together, 24 Latin-hypercube points x 2 seeds (48 runs, about a minute on 2 cores).
name: l1_mrs_lhs
description: "L1 + MRS on lab2: gamma_w, L2 and the MRS limits, Latin hypercube"
profile: lab2
fixed:
  controller.law: l1
  controller.handling: mrs
axes:
  controller.l1.gamma_w: {lo: 100.0, hi: 2000.0, log: true}
  controller.l1.l2: {lo: 11.3, hi: 90.5, log: true}
  controller.mrs.sat_m: {lo: [2.0, 1.2, 1.0], hi: [3.436, 1.979, 1.728]}
sampling: lhs
samples: 24
sampling_seed: 7
seeds: [1, 2]
max_time_s: 900
reference: true
