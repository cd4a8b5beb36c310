"""Bad samples of every kind of issue 10 in lab-style bags, replayed with no flags
(``replay_offline`` with the default configuration): are the estimates finite, how long is the
longest gap between answered stamps on the true timeline, and how far from the truth is the
estimate 10 s after the last bad sample (aim: 3 mm, 3 mrad, no gap over 0.5 s)?

    python benchmarks/estimator_bad_samples.py [--burst]

Without --burst one bad sample every 0.1 s for 1 s (ten single bad samples); with --burst
every sample of that second is bad.
"""
import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from csad_common.bag import BagWriter, qos_dict
from csad_common.msgs import ns_to_stamp, pose_msg
from csad_estimator.config import EstimatorConfig
from csad_estimator.replay import replay_offline

KINDS = ("nan", "huge", "zero_quat", "norm_3_quat", "tilted_quat", "heading_0.1",
         "heading_pi", "jump_5cm", "future_10s", "past_5s")
TOPIC = "/csad/qualisys/pose"


def truth(t):
    return (0.5 * math.sin(0.05 * t), 0.3 * (1 - math.cos(0.04 * t)),
            0.2 * math.sin(0.03 * t) + 0.5)


def spoil(msg, held, kind, stamp_ns):
    o = msg.pose.orientation
    if kind == "nan":
        msg.pose.position.x = float("nan")
    elif kind == "huge":
        msg.pose.position.x = 1e300
    elif kind == "zero_quat":
        o.x = o.y = o.z = o.w = 0.0
    elif kind == "norm_3_quat":
        o.z *= 3.0
        o.w *= 3.0
    elif kind == "tilted_quat":
        o.x = 0.5
        n = math.sqrt(o.x ** 2 + o.z ** 2 + o.w ** 2)
        o.x, o.z, o.w = o.x / n, o.z / n, o.w / n
    elif kind in ("heading_0.1", "heading_pi"):
        yaw = held[2] + (0.1 if kind == "heading_0.1" else math.pi)
        q = pose_msg((held[0], held[1], yaw), msg.header.stamp).pose.orientation
        o.z, o.w = q.z, q.w
    elif kind == "jump_5cm":
        msg.pose.position.x += 0.05
    elif kind == "future_10s":
        stamp_ns += 10_000_000_000
    elif kind == "past_5s":
        stamp_ns -= 5_000_000_000
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return stamp_ns


def make_bag(path, capture_hz, kind, burst, seed=0):
    rng = np.random.default_rng(seed)
    w = BagWriter(path)
    w.add_topic(TOPIC, "geometry_msgs/msg/PoseStamped", [qos_dict()])
    per = max(1, int(round(100 / capture_hz)))
    held, last_bad = None, 0.0
    for k in range(6000):                                   # 60 s at 100 Hz
        t = k * 0.01
        if k % per == 0:
            e = truth(t)
            held = tuple(v + rng.normal(0.0, 3e-4) for v in e)
        ns = k * 10_000_000
        msg = pose_msg(held, ns_to_stamp(ns))
        if 2000 <= k < 2100 and (burst or k % 10 == 0):
            ns = spoil(msg, held, kind, ns)
            last_bad = t
        w.write(TOPIC, max(ns, 0), serialize_message(msg))  # log time: the stamp
    w.close()
    return last_bad


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--burst", action="store_true", help="every sample of the bad second")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    print("| capture (Hz) | bad samples | finite | longest gap on the true timeline (s) | "
          "error 10 s after: x, y (mm), psi (mrad) |")
    print("|---|---|---|---|---|")
    try:
        for capture in (20, 50, 100):
            for kind in KINDS:
                bag = tmp / f"{capture}_{kind}"
                last = make_bag(bag, capture, kind, args.burst)
                r = replay_offline(bag, EstimatorConfig())
                ts = np.array([e[0] for e in r.estimates])
                etas = np.array([e[1] for e in r.estimates])
                nus = np.array([e[2] for e in r.estimates])
                finite = bool(np.isfinite(etas).all() and np.isfinite(nus).all())
                on_time = np.sort(ts[(ts >= 0.0) & (ts <= 60.0)])
                # estimates stamped where the samples truly are (a future stamp is elsewhere)
                gap = float(np.max(np.diff(on_time)))
                sel = np.where(ts >= last + 10.0)[0]
                err = np.max([[abs(etas[i][0] - truth(ts[i])[0]),
                               abs(etas[i][1] - truth(ts[i])[1]),
                               abs(math.remainder(etas[i][2] - truth(ts[i])[2], 2 * math.pi))]
                              for i in sel], axis=0)
                print(f"| {capture} | {kind} | {finite} | {gap:.2f} | {err[0] * 1e3:.2f}, "
                      f"{err[1] * 1e3:.2f}, {err[2] * 1e3:.2f} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
