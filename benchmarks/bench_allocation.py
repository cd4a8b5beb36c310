"""Cost of one thrust allocation (csad_thrusters.allocation) and one thruster-model step, and
the same fixed-angle QP through OSQP and Clarabel where they are installed (they are not
dependencies of csad-dp; install them in a scratch venv to compare).

Forces: a random walk like a controller's output (steps of N(0, 0.05) per 10 ms sample, within
+-4 N), so warm starts meet what they meet in a run; 'saturated' forces are drawn beyond the
thrusters' reach. Prints the median and the 99th percentile per call.

The per-step figures the twin pays (``--twin``): the default pinv + redistribute allocation
and the fixed-azimuth thruster step on the forces and commands of the lab2 twin run itself
(recorded once from ``csad_bringup.twin.run``), median and 99th percentile of the process
CPU time per call (robust to a loaded machine), and their sum.

``--digest`` prints a SHA-256 of every output of many allocations (every method and
saturation mode, failures, forces within and far beyond reach) and thruster steps (fixed and
rotatable, every failure kind scripted and random, the interaction loss acting) and the lab2
twin's summary numbers with the hash of its log: run it before and after a change to the
cores; the same digests mean bit-identical outputs on this machine.

``--node``: the allocator node's own CPU time per force answered (its ``_on_tau`` called
directly, a listener process subscribed to every topic it publishes), with the per-thruster
Wrench topics on and off.

Run: python benchmarks/bench_allocation.py [--n 5000] [--twin] [--digest] [--node]
"""
import argparse
import hashlib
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


def _h(x):
    """Exact text of an output: floats by repr (round-trips), failures by their fields."""
    if isinstance(x, float):
        return repr(x)
    if isinstance(x, (tuple, list)):
        return "[" + ",".join(_h(v) for v in x) + "]"
    if hasattr(x, "as_dict"):
        return repr(sorted(x.as_dict().items()))
    return repr(x)


def allocation_cases():
    """(label, AllocatorConfig) for the digest: every method and saturation, failures."""
    base = AllocatorConfig()
    w = (1.0, 2.0, 0.5, 1.0, 3.0, 1.0)
    return [("pinv-redistribute", base), ("pinv-scale", replace(base, saturation="scale")),
            ("pinv-clip", replace(base, saturation="clip")),
            ("pinv-weights", replace(base, weights=w)),
            ("pinv-no-losses", replace(base, compensate_losses=False)),
            ("pinv-failed-1", replace(base, failed=(1,))),
            ("pinv-failed-2-5", replace(base, failed=(2, 5))),
            ("pinv-failed-all", replace(base, failed=(1, 2, 3, 4, 5, 6))),
            ("pinv-scale-failed-4", replace(base, saturation="scale", failed=(4,))),
            ("qp", replace(base, method="qp")), ("qp-failed-3", replace(base, method="qp",
                                                                       failed=(3,))),
            ("qp_azimuth", replace(base, method="qp_azimuth")),
            ("qp_azimuth-no-zones", replace(base, method="qp_azimuth", forbidden_zones=False)),
            ("qp_azimuth-failed-6", replace(base, method="qp_azimuth", failed=(6,)))]


def allocation_inputs(n):
    """Forces: a random walk to +-4 N, far beyond reach, tiny, zero, exactly repeated."""
    rng = np.random.default_rng(11)
    out = [t.tolist() for t in walk(n, seed=3)]
    out += rng.normal(0.0, 6.0, (n, 3)).tolist()
    out += (rng.normal(0.0, 1e-3, (n // 10, 3))).tolist()
    out += [[0.0, 0.0, 0.0]] * 3 + [[1.0, 0.0, 0.0]] * 3 + [[0.0, -3.0, 0.0]] * 3
    return out


def model_cases():
    """(label, ThrusterModelConfig) for the digest: fixed and rotatable azimuths, every failure
    kind scripted (for good and for a while), random failures, the interaction loss."""
    from csad_thrusters.config import FailureConfig
    base = ThrusterModelConfig()
    scripted = (1, 1, 0.5, 0.0, 0.0, 2, 2, 0.3, 0.6, 0.0, 3, 3, 0.2, 1.0, 0.4,
                4, 4, 0.4, 0.5, 0.0, 3, 5, 1.0, 0.0, 0.7, 4, 6, 1.5, 0.0, 0.0)
    return [("fixed", base), ("rotatable", replace(base, azimuth="rotatable")),
            ("fixed-scripted", replace(base, failures=FailureConfig(scripted=scripted))),
            ("rotatable-scripted", replace(base, azimuth="rotatable",
                                           failures=FailureConfig(scripted=scripted))),
            ("rotatable-random", replace(base, azimuth="rotatable", seed=4,
                                         failures=FailureConfig(rate_per_s=0.5, min_s=0.05,
                                                                max_s=0.4)))]


def model_commands(n):
    """Per step (thrust commands beyond both limits, angles all round) with holds between."""
    rng = np.random.default_rng(12)
    out = []
    cmd = None
    for k in range(n):
        if k % 7 == 0:
            cmd = (rng.uniform(-1.2, 2.0, 6).tolist(), rng.uniform(-4.0, 4.0, 6).tolist())
        out.append(cmd)
    return out


def digest(n=3000):
    """{case: sha256 of every output}, allocation cases then thruster-model cases."""
    res = {}
    taus = allocation_inputs(n)
    for label, cfg in allocation_cases():
        al = Allocator(cfg)
        h = hashlib.sha256()
        for t in taus:
            a = al.allocate(t)
            h.update(_h((a.f_n, a.command_n, a.alpha_rad, a.tau_attained, a.residual,
                         a.saturated, a.iterations)).encode())
        res["allocate " + label] = h.hexdigest()
    cmds = model_commands(n)
    for label, cfg in model_cases():
        m = ThrusterModel(cfg)
        h = hashlib.sha256()
        for thrust, alpha in cmds:
            m.command(thrust, alpha)
            o = m.step(0.01)
            h.update(_h((o.tau_body, o.thrust_n, o.n_rps, o.alpha_rad, o.power_w, o.active,
                         o.started, o.ended)).encode())
        res["thrusters " + label] = h.hexdigest()
    return res


def twin_digest():
    """{case: (IAE, IAEW, IADC, energy, sha256 of the log)} of lab2 twin runs: the default, and
    thruster 2 lost at 20 s (the allocator reconfigured)."""
    from csad_bringup import twin
    res = {}
    for label, ov in (("lab2 l1 mrs", None),
                      ("lab2 l1 mrs, thruster 2 lost at 20 s",
                       {"plant": {"azimuths.failures.scripted": [1, 2, 20.0, 0, 0]}})):
        r = twin.run("lab2", overrides=ov)
        t = r.metrics["total"]
        res["twin " + label] = (f"IAE {t['iae']!r} IAEW {t['iaew']!r} IADC {t['iadc']!r} "
                                f"energy {t['energy']!r} log "
                                f"{hashlib.sha256(r.log.tobytes()).hexdigest()[:16]}")
    return res


def twin_inputs():
    """The forces the lab2 twin's allocator meets and the commands its thrusters get, in
    order (one run of csad_bringup.twin.run, recorded by wrapping the two cores)."""
    from csad_bringup import twin
    from csad_thrusters import allocation as al_mod
    from csad_thrusters import dynamics as dy_mod
    taus, cmds, steps = [], [], [0]
    orig_alloc, orig_cmd, orig_step = (al_mod.Allocator.allocate, dy_mod.ThrusterModel.command,
                                       dy_mod.ThrusterModel.step)

    def alloc(self, tau):
        taus.append(tuple(float(v) for v in tau))
        return orig_alloc(self, tau)

    def command(self, thrust, alpha=None):
        cmds.append((steps[0], list(thrust), None if alpha is None else list(alpha)))
        return orig_cmd(self, thrust, alpha)

    def step(self, dt):
        steps[0] += 1
        return orig_step(self, dt)

    al_mod.Allocator.allocate, dy_mod.ThrusterModel.command = alloc, command
    dy_mod.ThrusterModel.step = step
    try:
        r = twin.run("lab2", log=False)
    finally:
        al_mod.Allocator.allocate, dy_mod.ThrusterModel.command = orig_alloc, orig_cmd
        dy_mod.ThrusterModel.step = orig_step
    return taus, cmds, steps[0], r


def cpu_timed(fn, inputs, repeat=5):
    """(median, p99) of the wall time per call and the mean process CPU time per call (the
    whole loop's CPU time over its calls: robust to load), best of ``repeat`` loops (us)."""
    pc, pt = time.perf_counter, time.process_time
    best = None
    for _ in range(repeat):
        ts = []
        c0 = pt()
        for x in inputs:
            t0 = pc()
            fn(x)
            ts.append(pc() - t0)
        cpu = (pt() - c0) / len(inputs) * 1e6
        ts = np.array(ts) * 1e6
        fig = (float(np.median(ts)), float(np.percentile(ts, 99)), cpu)
        best = fig if best is None or fig[2] < best[2] else best
    return best


def twin_figures():
    """Per-step CPU cost of the twin's allocation and thruster step on the twin's own inputs."""
    from csad_bringup.twin import allocator_config
    from csad_bringup.profiles import load_profile
    taus, cmds, n_steps, r = twin_inputs()
    prof = load_profile("lab2")
    cfg = allocator_config(prof.path)
    a_med, a_p99, a_mean = cpu_timed(Allocator(cfg).allocate, taus)
    m = ThrusterModel(prof.plant.azimuths)
    by_step = {}
    for k, thrust, alpha in cmds:
        by_step[k] = (thrust, alpha)
    seq = [by_step.get(k) for k in range(n_steps)]

    def one(c):
        if c is not None:
            m.command(c[0], c[1])
        m.step(0.01)
    s_med, s_p99, s_mean = cpu_timed(one, seq)
    per_step = a_mean * len(taus) / n_steps + s_mean
    print(f"lab2 twin ({r.law} {r.handling}): {len(taus)} allocations over {n_steps} steps; "
          "per call: wall median, p99, and CPU mean (best of 5 loops)")
    print(f"{'  allocate (' + cfg.method + ' + ' + cfg.saturation + ')':44s} median "
          f"{a_med:6.2f} us  p99 {a_p99:6.2f}  CPU {a_mean:6.2f}")
    print(f"{'  thruster model command + step':44s} median {s_med:6.2f} us  p99 "
          f"{s_p99:6.2f}  CPU {s_mean:6.2f}")
    print(f"{'  allocator + thrusters per simulated step (CPU)':52s} {per_step:6.2f} us")


def node_figures(n=3000):
    """CPU time of the allocator node's answer to one force (``_on_tau`` called directly: the
    stamp check, the allocation, the messages and their publication, with one subscriber per
    topic in a second process so that every publish goes out), with and without the
    per-thruster topics."""
    import subprocess
    import sys
    import rclpy
    from rclpy.parameter import Parameter

    from csad_common.msgs import ns_to_stamp, wrench_msg
    from csad_thrusters.node import AllocatorNode
    listener = subprocess.Popen([sys.executable, "-c", LISTENER])
    rclpy.init()
    try:
        taus = walk(n)
        for on in (True, False):
            node = AllocatorNode(namespace="/bench", parameter_overrides=[
                Parameter("node.per_thruster_topics", value=on)])
            if not on and not node.has_parameter("node.per_thruster_topics"):
                node.destroy_node()                   # a node without it: always on
                break
            t_end = time.monotonic() + 10.0
            while time.monotonic() < t_end and node.pub_att.get_subscription_count() == 0:
                time.sleep(0.1)
            time.sleep(1.0)
            now = node.get_clock().now().nanoseconds
            msgs = [wrench_msg(t.tolist(), ns_to_stamp(now - 10**9 + k)) for k, t in
                    enumerate(taus)]
            for m in msgs[:200]:
                node._on_tau(m)
            best = None
            for _ in range(3):
                c0 = time.process_time()
                for m in msgs:
                    node._on_tau(m)
                cpu = (time.process_time() - c0) / len(msgs) * 1e6
                best = cpu if best is None else min(best, cpu)
            subs = node.pub_att.get_subscription_count()
            print(f"{'  allocator node, one force answered, per-thruster topics ' + ('on' if on else 'off'):60s} CPU {best:7.1f} us  ({len(node.pub_cmd)} Wrench publishers, {subs} subscriber(s))")
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
        listener.terminate()
        listener.wait()


#: a second process subscribing every topic of the allocator (so its publishes are delivered)
LISTENER = """
import rclpy
from geometry_msgs.msg import Wrench, WrenchStamped
from sensor_msgs.msg import JointState
from csad_common.qos import DATA
from csad_thrusters.config import NAMES
rclpy.init()
n = rclpy.create_node('bench_listener', namespace='/bench')
subs = [n.create_subscription(Wrench, f'thruster/{k}/command', lambda m: None, DATA)
        for k in NAMES]
subs.append(n.create_subscription(JointState, 'thrusters/command', lambda m: None, DATA))
subs.append(n.create_subscription(WrenchStamped, 'control/tau_attained', lambda m: None, DATA))
try:
    rclpy.spin(n)
except BaseException:
    pass
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--twin", action="store_true", help="only the twin's per-step figures")
    ap.add_argument("--digest", action="store_true", help="only the outputs' digests")
    ap.add_argument("--node", action="store_true", help="only the allocator node's CPU per "
                    "force")
    args = ap.parse_args()
    if args.node:
        node_figures()
        return
    if args.digest:
        for k, v in {**digest(), **twin_digest()}.items():
            print(f"{k:40s} {v}")
        return
    if args.twin:
        twin_figures()
        return
    n = args.n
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
