"""Pure-core time of one control step for every law and handling (the average tick at 100 Hz,
law output at 10 Hz, and a tick that evaluates the law). Run: python benchmarks/bench_control.py"""
import math
import time

import csad_model
from csad_control.config import HANDLINGS, LAWS, ControlConfig
from csad_control.core import Controller, Target
from csad_model.config import build

model = csad_model.load("lab2")
target = Target((2.0, 1.0, math.radians(30)))
print(f"{'law':5s} {'handling':7s} {'mean tick':>10s} {'law tick':>10s}")
for law in LAWS:
    for h in HANDLINGS:
        ctl = Controller(build(ControlConfig, {"law": law, "handling": h}), model)
        n = 5000
        ticks, law_ticks = [], []
        for k in range(n):
            t0 = time.perf_counter()
            out = ctl.step(k * 0.01, (0.01 * k / n, 0.0, 0.0), (0.1, 0.01, 0.005), target)
            dt = time.perf_counter() - t0
            ticks.append(dt)
            if out.law_updated:
                law_ticks.append(dt)
        print(f"{law:5s} {h:7s} {sum(ticks) / n * 1e6:8.1f} us {sum(law_ticks) / len(law_ticks) * 1e6:8.1f} us")
