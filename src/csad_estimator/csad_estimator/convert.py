"""``ros2 run csad_estimator convert_logs <log.tsv> [more] [-o DIR] [--start S] [--duration S]``

Converts the real CSAD logs (shared/data/mclab_2017) into rosbag2 bags with MCAP storage:
``/csad/qualisys/pose`` (geometry_msgs/PoseStamped, map_ned, m and rad, stamped with the log's
time) and, where the log has it, ``/csad/control/tau`` (geometry_msgs/WrenchStamped, the applied
generalized force in the log's normalized units).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from csad_common.bag import BagError, BagWriter, qos_dict
from csad_common.cli import user_args
from csad_common.msgs import ns_to_stamp, pose_msg, wrench_msg

from csad_common.mclab import LogError, read_log
from csad_model.timebase import s_to_ns


def convert(log_path, out_dir, *, start_s=0.0, duration_s=None, namespace="/csad"):
    from rclpy.serialization import serialize_message
    log = read_log(log_path)
    t0 = log.t_unix_s[0]
    keep = (log.t_unix_s - t0 >= start_s)
    if duration_s is not None:
        keep &= (log.t_unix_s - t0 < start_s + duration_s)
    pose_topic = f"{namespace}/qualisys/pose"
    tau_topic = f"{namespace}/control/tau"
    n = 0
    with BagWriter(out_dir) as bag:
        bag.add_topic(pose_topic, "geometry_msgs/msg/PoseStamped", [qos_dict()])
        if log.tau is not None:
            bag.add_topic(tau_topic, "geometry_msgs/msg/WrenchStamped", [qos_dict()])
        for i in range(len(log.t_unix_s)):
            if not keep[i]:
                continue
            ns = s_to_ns(float(log.t_unix_s[i]))
            stamp = ns_to_stamp(ns)
            bag.write(pose_topic, ns, serialize_message(pose_msg(log.eta_ned[i], stamp)))
            if log.tau is not None:
                bag.write(tau_topic, ns, serialize_message(wrench_msg(log.tau[i], stamp)))
            n += 1
    return n


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="convert_logs", description=__doc__.split("\n\n")[1])
    ap.add_argument("logs", nargs="+")
    ap.add_argument("-o", "--out", default="bags", help="directory for the bags (default bags/)")
    ap.add_argument("--start", type=float, default=0.0, help="skip the first S seconds")
    ap.add_argument("--duration", type=float, default=None, help="keep S seconds")
    args = ap.parse_args(argv)
    for p in args.logs:
        out = Path(args.out) / f"mclab_{Path(p).stem}"
        try:
            n = convert(p, out, start_s=args.start, duration_s=args.duration)
        except (LogError, BagError) as exc:
            print(f"convert_logs: {exc}", file=sys.stderr)
            return 1
        print(f"{p} -> {out} ({n} samples)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
