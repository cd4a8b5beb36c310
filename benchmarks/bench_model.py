"""Cost of one nu_dot and one RK4 step of the CSAD model (closed form on floats, and the
public array API). Run: python benchmarks/bench_model.py"""
import timeit

import csad_model

m = csad_model.load("lab2")
n = 200000
t = timeit.timeit(lambda: m.nu_dot_xyz(0.2, 0.05, 0.02, 1.0, 0.5, 0.2), number=n) / n
print(f"nu_dot (floats, hot path):      {t * 1e6:6.2f} us")
t = timeit.timeit(lambda: m.nu_dot((0.2, 0.05, 0.02), (1.0, 0.5, 0.2)), number=n // 4) / (n // 4)
print(f"nu_dot (array API):             {t * 1e6:6.2f} us")
s = (0.0, 0.0, 0.1, 0.2, 0.05, 0.02)
t = timeit.timeit(lambda: csad_model.rk4_step(m, s, (1.0, 0.5, 0.2), 0.01), number=n // 4) / (n // 4)
print(f"RK4 step (floats):              {t * 1e6:6.2f} us")
