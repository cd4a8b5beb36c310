"""Cost of one thrust allocation (csad_thrusters.allocation) and one thruster-model step, and
the same fixed-angle QP through OSQP and Clarabel where they are installed (they are not
dependencies of csad-dp; install them in a scratch venv to compare).

Forces: a random walk like a controller's output (steps of N(0, 0.05) per 10 ms sample, within
+-4 N), so warm starts meet what they meet in a run; 'saturated' forces are drawn beyond the
thrusters' reach. Prints the median and the 99th percentile per call.

Run: python benchmarks/bench_allocation.py [--n 5000]
"""
import argparse
import time
from dataclasses import replace

import numpy as np

from csad_thrusters.allocation import Allocator, b_matrix, solve_box_qp
from csad_thrusters.config import AllocatorConfig, ThrusterModelConfig
from csad_thrusters.dynamics import ThrusterModel


def walk(n, seed=1, scale=0.05, bound=4.0):
    rng = np.random.default_rng(seed)
    x = np.zeros(3)
    out = []
    for _ in range(n):
        x = np.clip(x + rng.normal(0.0, scale, 3), -bound, bound)
        out.append(x.copy())
    return out


def timed(fn, inputs):
    ts = []
    for x in inputs:
        t0 = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t0)
    ts = np.array(ts) * 1e6
    return float(np.median(ts)), float(np.percentile(ts, 99))


def report(label, med_p99):
    med, p99 = med_p99
    print(f"{label:52s} {med:8.1f} us  (p99 {p99:8.1f} us)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5000)
    n = ap.parse_args().n
    taus = walk(n)
    small = [t * 0.2 for t in taus]
    big = list(np.random.default_rng(2).normal(0.0, 6.0, (n, 3)))
    base = AllocatorConfig()
    print(f"{n} allocations each; this machine")
    al = Allocator(base)
    report("pinv, within limits (fixed angles)", timed(al.allocate, small))
    report("pinv + redistribute, random walk to +-4 N", timed(al.allocate, taus))
    report("pinv + redistribute, beyond reach", timed(al.allocate, big))
    al = Allocator(replace(base, saturation="clip"))
    report("pinv + clip, beyond reach", timed(al.allocate, big))
    al = Allocator(replace(base, method="qp"))
    report("qp (own active set, warm), random walk", timed(al.allocate, taus))
    report("qp (own active set, warm), beyond reach", timed(al.allocate, big))
    al = Allocator(replace(base, method="qp_azimuth"))
    report("qp_azimuth (angles + 6-variable QP), random walk", timed(al.allocate, taus))
    al = Allocator(replace(base, method="pinv", failed=(1,)))
    report("pinv, thruster 1 failed, random walk", timed(al.allocate, taus))

    m = ThrusterModel(ThrusterModelConfig())
    m.command([0.5, -0.3, 1.0, 0.2, -0.8, 1.5])
    report("thruster model step (6 thrusters)", timed(lambda _: m.step(0.01), taus[:n]))

    # the same fixed-angle QP: 0.5 f^T H f + c^T f, lo <= f <= hi
    q = Allocator(replace(base, method="qp"))
    H, lo, hi = q._H_fixed, q.lo, q.hi
    Q = np.array(base.residual_weights)
    B = b_matrix(q.lx, q.ly, q.delta)
    cs = [-(B.T @ (Q * t)) for t in taus]
    report("box QP alone, cold start (own active set)",
           timed(lambda c: solve_box_qp(H, c, lo, hi), cs))
    try:
        import osqp
        import scipy.sparse as sp
        prob = osqp.OSQP()
        prob.setup(P=sp.csc_matrix(np.triu(H)), q=cs[0], A=sp.identity(6, format="csc"),
                   l=lo, u=hi, verbose=False, eps_abs=1e-9, eps_rel=1e-9, polish=True)

        def run_osqp(c):
            prob.update(q=c)
            return prob.solve()

        report(f"box QP alone, OSQP {osqp.__version__} (warm, eps 1e-9)", timed(run_osqp, cs))
        err = max(np.abs(run_osqp(c).x - solve_box_qp(H, c, lo, hi)[0]).max() for c in cs[:200])
        print(f"{'  OSQP vs own active set, largest |df| (N)':52s} {err:.2e}")
    except ImportError:
        print("OSQP not installed: skipped")
    try:
        import clarabel
        import scipy.sparse as sp
        P = sp.csc_matrix(np.triu(H))
        A = sp.vstack([sp.identity(6), -sp.identity(6)], format="csc")
        b = np.concatenate([hi, -lo])
        st = clarabel.DefaultSettings()
        st.verbose = False

        def run_clarabel(c):
            s = clarabel.DefaultSolver(P, c, A, b, [clarabel.NonnegativeConeT(12)], st)
            return s.solve()

        report("box QP alone, Clarabel (new solver per call)", timed(run_clarabel, cs[:1000]))
        err = max(np.abs(np.array(run_clarabel(c).x) - solve_box_qp(H, c, lo, hi)[0]).max()
                  for c in cs[:200])
        print(f"{'  Clarabel vs own active set, largest |df| (N)':52s} {err:.2e}")
    except ImportError:
        print("Clarabel not installed: skipped")


if __name__ == "__main__":
    main()
