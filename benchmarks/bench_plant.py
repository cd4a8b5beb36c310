"""One hour of plant time at 100 Hz with the Qualisys emulation (noise, hold, faults), pure
core. Run: python benchmarks/bench_plant.py"""
import time

from csad_model.config import build
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

p = Plant(build(PlantConfig, {"mocap": {"faults": {"freeze_rate": 0.05, "jump_rate": 0.05,
                                                   "dropout_rate": 0.01}}}))
n = 360000
t0 = time.perf_counter()
p.command((1.0, 0.3, 0.1), 0.0)
for _ in range(n):
    p.measure()
    p.command((1.0, 0.3, 0.1), p.t)
    p.advance()
wall = time.perf_counter() - t0
print(f"1 h of plant time (360000 steps) in {wall:.2f} s: {wall / n * 1e6:.1f} us per step, "
      f"real-time factor {3600 / wall:.0f}x")
