"""Cost of one estimator step per kind (the core alone, no bag, no rclpy): a 60 s, 100 Hz
stream with a 20 Hz capture (holds), noise, freezes and single-sample jumps, through
``make_estimator(kind).step``. Prints the mean microseconds per step, the best of ``--repeat``
runs of the process CPU time (the machine is shared: the best run is the least disturbed).

    python benchmarks/estimator_step_cost.py [--repeat 5]
"""
import argparse
import math
import random
import time

from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_model.config import build


def stream(n=6000, seed=1):
    rnd = random.Random(seed)
    out, held = [], None
    for k in range(n):
        t = k * 0.01
        if k % 5 == 0 or held is None:
            held = (0.5 * math.sin(0.05 * t) + rnd.gauss(0, 0.001),
                    0.3 * (1 - math.cos(0.04 * t)) + rnd.gauss(0, 0.001),
                    0.2 * math.sin(0.03 * t) + rnd.gauss(0, 0.002))
        eta = held
        if 1000 <= k < 1150:
            eta = out[999][1]                              # frozen 1.5 s
        if rnd.random() < 0.003:
            eta = (eta[0] + 0.05, eta[1], eta[2])          # a jump
        out.append((t, eta))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    s = stream()
    kinds = (("thesis", {}), ("thesis/smoothing", {"derivative": "smoothing"}),
             ("observer", {"kind": "observer"}), ("plain", {"kind": "plain"}))
    for name, ov in kinds:
        cfg = build(EstimatorConfig, ov)
        best = math.inf
        for _ in range(args.repeat):
            est = make_estimator(cfg)
            t0 = time.process_time()
            for t, eta in s:
                est.step(t, eta)
            best = min(best, time.process_time() - t0)
        print(f"{name:17s} {1e6 * best / len(s):6.1f} us per step ({len(s)} steps, best of "
              f"{args.repeat})")


if __name__ == "__main__":
    main()
