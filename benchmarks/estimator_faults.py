"""Simulated episodes with known truth (the plant's fault injection: freezes of 0.1 to 3 s during
motion, 2 cm jumps, drop-outs): worst velocity error and largest velocity step per sample for
each estimator beside the plain derivative filter (the lab's original); "thesis" is kind thesis
with its default derivative (tracking; the thesis' own, smoothing, is in estimator_rates.py).
Run: python benchmarks/estimator_faults.py"""
import numpy as np

from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_model.config import build
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

FAULTS = {"freeze_rate": 0.1, "freeze_min_s": 0.1, "freeze_max_s": 3.0, "jump_rate": 0.1,
          "jump_size_m": 0.02, "dropout_rate": 0.05}
tau = (2.0, 0.6, 0.3)
for capture in (20.0, 50.0):
    p = Plant(build(PlantConfig, {"seed": 3, "mocap": {"capture_rate_hz": capture,
                                                       "faults": FAULTS}}))
    data = []
    for _ in range(30000):
        m, _ = p.measure()
        data.append((p.t, None if m is None else m.eta_ned, p.nu))
        p.command(tau, p.t)
        p.advance()
    print(f"capture {capture:.0f} Hz, 300 s, freezes/jumps/drop-outs injected: "
          f"{p.mocap.counts}")
    print(f"  {'estimator':9s} {'worst |nu^ - nu| (u, v, r)':>34s} "
          f"{'largest change per 100 Hz sample (u, v, r)':>44s}")
    for kind in ("plain", "thesis", "observer"):
        est = make_estimator(build(EstimatorConfig, {"kind": kind, "capture_rate_hz": capture}))
        est.set_applied_force(tau)
        errs, steps, prev, t_prev = [], [], None, None
        for t, meas, nu in data:
            if meas is None:
                continue
            e = est.step(t, meas)
            if t > 10.0:
                errs.append(np.abs(np.array(e.nu_body) - nu))
                if prev is not None:     # per 100 Hz sample (a drop-out spans several)
                    steps.append(np.abs(np.array(e.nu_body) - prev) * 0.01 / (t - t_prev))
            prev, t_prev = np.array(e.nu_body), t
        we, ws = np.max(errs, axis=0), np.max(steps, axis=0)
        print(f"  {kind:9s} {we[0]:10.4f} {we[1]:10.4f} {we[2]:10.4f}  "
              f"{ws[0]:12.5f} {ws[1]:12.5f} {ws[2]:12.5f}")
