"""``ros2 run csad_estimator replay <bag> [--out <bag>] [--live [--rate R]] [options]``

Offline (default): the bag's ``qualisys/pose`` (and ``control/tau``, for the observer) go
through the estimator core in stamp order, deterministically; ``--out`` writes a bag with the
input, ``state/estimate`` and ``/diagnostics`` (one a second). Live (``--live``): the bag's
messages are published on the graph at the recorded pace, or R times faster, to drive the
estimator node (the stamps of poses, forces and odometry are moved to the wall clock of the
replay, spacing kept, so that a real-time estimator does not take them for old; ``--keep-stamps``
leaves them). Both print a summary: the capture rate learned from the stream with its evidence
(the histogram of hold lengths) and, with ``--capture-rate``, whether the configured rate agrees;
samples, freezes detected, jumps refused, time in dead reckoning, the largest velocity change per
sample. A corrupt or truncated bag is replayed as far as it is readable, with a clear error; a
bag without the pose topic, or with a pose topic of the wrong type, is refused in one line.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from csad_common.bag import BagError, BagReader, BagWriter, qos_dict
from csad_common.cli import user_args
from csad_model.config import ConfigError, build
from csad_model.timebase import join_ns, ns_to_s, split_ns

from .config import EstimatorConfig
from .core import make_estimator

POSE = "qualisys/pose"
TAU = "control/tau"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
TAU_TYPE = "geometry_msgs/msg/WrenchStamped"
#: Types whose CDR starts with a std_msgs/Header (their stamp is moved in a live replay).
HEADER_FIRST = ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/WrenchStamped",
                "nav_msgs/msg/Odometry")


@dataclass
class ReplayResult:
    samples: int = 0
    estimates: list = field(default_factory=list)      # (t_s, eta, nu, mode)
    diagnostics: dict = field(default_factory=dict)
    error: str | None = None
    wall_s: float = 0.0
    capture: dict = field(default_factory=dict)

    def summary(self) -> str:
        d = self.diagnostics
        dn = d.get("max_dnu_per_sample", [0, 0, 0])
        cap = self.capture
        learned = cap.get("learned_hz")
        if learned is None:
            rate = "capture rate: not learned (too few holds; the stream never changed value?)"
        elif learned >= cap.get("fs_hz", 100.0) - 1e-9:
            rate = (f"capture rate: {learned:.1f} Hz learned from the stream (every sample new: "
                    "the capture is at the publication rate or faster)")
        else:
            rate = f"capture rate: {learned:.1f} Hz learned from the stream"
        if cap.get("configured_hz") is not None:
            rate += f"; configured {cap['configured_hz']:g} Hz"
        kind = d.get("kind", "")
        if d.get("derivative", "-") != "-":
            kind += f", derivative {d['derivative']}"
        lines = [f"estimator: {kind}"] if kind else []
        lines += [rate, f"  evidence: {cap.get('evidence', '')}"]
        if cap.get("known_after_s") is not None:
            used = cap.get("used_hz")
            lines.append(f"  learned after {cap['known_after_s']:.2f} s of stream; in use at the "
                         f"end: {used:.1f} Hz, freeze after {d.get('freeze_threshold')} "
                         "identical samples" if used is not None else "")
        if cap.get("warning"):
            lines.append(f"WARNING: {cap['warning']}")
        lines += [f"samples: {d.get('samples', 0)} ({self.samples} pose messages read)",
                 f"freezes detected: {d.get('freezes', 0)}",
                 f"jumps refused: {d.get('jumps_refused', 0)} (accepted after persisting: "
                 f"{d.get('jumps_accepted', 0)})",
                 f"silences: {d.get('silences', 0)} ({d.get('resumed_after_gap', 0)} after "
                 "a gap longer than max_stamp_jump_s), lost: "
                 f"{d.get('lost', 0)}",
                 f"time in dead reckoning: {d.get('dead_reckoning_s', 0.0):.2f} s",
                 f"largest velocity change per sample: surge {dn[0]:.5f} m/s, sway "
                 f"{dn[1]:.5f} m/s, yaw {dn[2]:.5f} rad/s",
                 f"refused: {d.get('refused_nonfinite', 0)} non-finite, "
                 f"{d.get('refused_implausible', 0)} outside the basin, "
                 f"{d.get('refused_quaternion', 0)} bad quaternions "
                 f"({d.get('quaternion_normalised', 0)} normalised), "
                 f"{d.get('refused_old_stamp', 0)} old stamps, "
                 f"{d.get('refused_stamp_jump', 0)} single future stamps, "
                 f"{d.get('refused_duplicate_stamp', 0)} duplicate stamps",
                 f"replayed in {self.wall_s:.2f} s"]
        if self.error:
            lines.append(f"ERROR: {self.error}")
        return "\n".join(lines)


def _find(topics, rel):
    for t in topics:
        if t == "/" + rel or t.endswith("/" + rel):
            return t
    return None


def replay_offline(bag, config: EstimatorConfig, out=None) -> ReplayResult:
    """The bag through the estimator core (no rclpy unless ``out`` is written or a message is
    not in the plain CDR layout): the same calls in the same order as the node, the same
    publish rule (``Estimate.answered``) and the same variances (the core's)."""
    from csad_common import cdr

    reader = BagReader(bag)
    t0 = time.perf_counter()
    msgs = list(reader.messages())
    topics = {m.topic for m in msgs}
    pose_topic = _find(topics, POSE)
    if pose_topic is None:
        raise BagError(f"{bag}: no {POSE} topic (topics: {', '.join(sorted(topics)) or 'none'})"
                       + (f"; {reader.error}" if reader.error else ""))
    types = {m.topic: m.type for m in msgs if m.type}
    if types.get(pose_topic, POSE_TYPE) != POSE_TYPE:
        raise BagError(f"{bag}: {pose_topic} is {types[pose_topic]}, expected {POSE_TYPE}")
    tau_topic = _find(topics, TAU)
    if tau_topic is not None and types.get(tau_topic, TAU_TYPE) != TAU_TYPE:
        raise BagError(f"{bag}: {tau_topic} is {types[tau_topic]}, expected {TAU_TYPE}")
    ns_prefix = pose_topic[: -len(POSE)].rstrip("/")
    est_topic = f"{ns_prefix}/state/estimate"
    core = make_estimator(config)
    res = ReplayResult(error=reader.error)
    writer = None
    if out is not None:
        from rclpy.serialization import serialize_message

        from csad_common import diagnostics as dg
        from csad_common.msgs import LOST_VARIANCE, ns_to_stamp, odom_msg, s_to_stamp
        writer = BagWriter(out)
        writer.add_topic(pose_topic, "geometry_msgs/msg/PoseStamped", [qos_dict()])
        writer.add_topic(est_topic, "nav_msgs/msg/Odometry", [qos_dict()])
        writer.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", [qos_dict()])
        if tau_topic:
            writer.add_topic(tau_topic, "geometry_msgs/msg/WrenchStamped", [qos_dict()])
    next_diag = None
    t_first = known_after = None

    def pose_of(data):
        """(t_s, (x, y, qx, qy, qz, qw), t_ns) of a PoseStamped."""
        try:
            sec, nsec, x, y, _z, qx, qy, qz, qw = cdr.pose_stamped(data)
        except ValueError:
            from geometry_msgs.msg import PoseStamped
            from rclpy.serialization import deserialize_message

            from csad_common.msgs import stamp_to_ns
            p = deserialize_message(data, PoseStamped)
            o = p.pose.orientation
            t_ns = stamp_to_ns(p.header.stamp)
            return (ns_to_s(t_ns), (p.pose.position.x, p.pose.position.y, o.x, o.y, o.z, o.w),
                    t_ns)
        t_ns = join_ns(sec, nsec)
        return ns_to_s(t_ns), (x, y, qx, qy, qz, qw), t_ns

    def tau_of(data):
        try:
            _s, _n, fx, fy, _fz, _tx, _ty, tz = cdr.wrench_stamped(data)
            return (fx, fy, tz)
        except ValueError:
            from geometry_msgs.msg import WrenchStamped
            from rclpy.serialization import deserialize_message

            from csad_common.msgs import wrench_to_tau
            return wrench_to_tau(deserialize_message(data, WrenchStamped))

    for m in msgs:
        if m.topic == tau_topic:
            core.set_applied_force(tau_of(m.data))
            if writer:
                writer.write(m.topic, m.t_ns, m.data)
            continue
        if m.topic != pose_topic:
            continue
        t, pose, t_ns = pose_of(m.data)
        res.samples += 1
        est = core.step_pose(t, *pose)
        if t_first is None:
            t_first = t
        if known_after is None and core.learner.rate_hz is not None:
            known_after = t - t_first
        if writer:
            writer.write(m.topic, m.t_ns, m.data)
        if not est.answered:
            continue
        res.estimates.append((t, est.eta_ned, est.nu_body, est.mode))
        if writer:
            pv, tv = core.variances(est, LOST_VARIANCE)
            writer.write(est_topic, m.t_ns, serialize_message(
                odom_msg(est.eta_ned, est.nu_body, ns_to_stamp(t_ns), pv, tv)))
            if next_diag is None or t >= next_diag:
                next_diag = t + 1.0
                d = core.diagnostics()
                writer.write("/diagnostics", m.t_ns, serialize_message(dg.array(
                    s_to_stamp(t), dg.status("csad/estimator", dg.OK, f"mode {d['mode']}", d))))
    if writer:
        writer.close()
    res.diagnostics = core.diagnostics()
    res.capture = {"learned_hz": core.learner.stream_rate_hz, "used_hz": core.capture_hz,
                   "configured_hz": core.capture_configured, "warning": core.rate_warning,
                   "evidence": core.learner.evidence(), "known_after_s": known_after,
                   "fs_hz": config.rate_hz}
    res.wall_s = time.perf_counter() - t0
    return res


def _restamp(data: bytes, offset_ns: int) -> bytes:
    """A CDR message whose first field is a std_msgs/Header with its stamp moved by offset_ns."""
    import struct
    sec, nsec = struct.unpack_from("<iI", data, 4)
    ns = join_ns(sec, nsec) + offset_ns
    return data[:4] + struct.pack("<iI", *split_ns(ns)) + data[12:]


def replay_live(bag, rate: float = 1.0, namespace: str | None = None,
                keep_stamps: bool = False) -> int:
    """Publish the bag's messages on the graph at the recorded pace times ``rate``."""
    import rclpy

    from csad_common.msgtypes import MessageTypeError, message_class

    from csad_common.qos import DATA
    reader = BagReader(bag)
    msgs = list(reader.messages())
    if reader.error:
        print(f"replay: warning: {reader.error}", file=sys.stderr)
    if not msgs:
        raise BagError(f"{bag}: no messages")
    rclpy.init()
    node = rclpy.create_node("replay")
    pubs = {}
    skipped = set()
    for m in msgs:
        if m.topic not in pubs and m.type and m.topic not in skipped:
            try:
                cls = message_class(m.type)
            except MessageTypeError as exc:
                print(f"replay: {m.topic} skipped: {exc}", file=sys.stderr)
                skipped.add(m.topic)
                continue
            topic = m.topic if namespace is None else f"{namespace}/{m.topic.split('/')[-2]}/" \
                f"{m.topic.split('/')[-1]}"
            pubs[m.topic] = node.create_publisher(cls, topic, DATA)
    # discovery: wait (up to 10 s) until the topics have subscribers, then a moment more
    t_wait = time.monotonic()
    while time.monotonic() - t_wait < 10.0 and not any(
            p.get_subscription_count() for p in pubs.values()):
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)
    t_bag0, t_wall0 = msgs[0].t_ns, time.monotonic()
    now0 = node.get_clock().now().nanoseconds
    stamp0 = None
    n = 0
    try:
        for m in msgs:
            if m.topic not in pubs:
                continue
            due = t_wall0 + ns_to_s(m.t_ns - t_bag0) / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            data = m.data
            if not keep_stamps and m.type in HEADER_FIRST and len(data) >= 12:
                # the stamp on the replay's wall clock: now0 + (stamp - first) / rate
                import struct
                sec, nsec = struct.unpack_from("<iI", data, 4)
                ns = join_ns(sec, nsec)
                if stamp0 is None:
                    stamp0 = ns
                target = now0 + int((ns - stamp0) / rate)
                data = _restamp(data, target - ns)
            pubs[m.topic].publish(data)
            n += 1
    except KeyboardInterrupt:
        pass
    finally:
        # reliable delivery: stay until every subscriber has acknowledged what was sent
        from rclpy.duration import Duration
        for p in pubs.values():
            p.wait_for_all_acked(Duration(seconds=10))
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"published {n} messages on {len(pubs)} topics in "
          f"{time.monotonic() - t_wall0:.1f} s (rate {rate:g}x)")
    return 0


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="replay", description=__doc__.split("\n\n")[1])
    ap.add_argument("bag")
    ap.add_argument("--out", default=None, help="output bag (offline)")
    ap.add_argument("--live", action="store_true", help="publish on the graph instead")
    ap.add_argument("--rate", type=float, default=1.0, help="live: R times the recorded pace")
    ap.add_argument("--kind", default="thesis", help="estimator: thesis (Section 4.3.1's "
                    "fault handling), observer or plain (the lab's original filter)")
    ap.add_argument("--derivative", default="tracking", help="kind thesis: tracking (default; "
                    "the per-capture tracking filter) or smoothing (the thesis' eqs. 4.4-4.7)")
    ap.add_argument("--capture-rate", default="auto",
                    help="capture rate behind the stream (Hz), or auto (default): learned from "
                         "the stream; a number is checked against it")
    ap.add_argument("--capture-rate-lock", action="store_true",
                    help="use --capture-rate even when the stream disagrees")
    ap.add_argument("--keep-stamps", action="store_true",
                    help="live: publish the recorded stamps (default: moved to the wall clock)")
    args = ap.parse_args(argv)
    rate_arg = args.capture_rate
    if rate_arg != "auto":
        try:
            rate_arg = float(rate_arg)
        except ValueError:
            print(f"replay: --capture-rate: expected a number or auto, got {rate_arg!r}",
                  file=sys.stderr)
            return 2
    try:
        if args.live:
            if args.rate <= 0:
                print("replay: --rate must be positive", file=sys.stderr)
                return 2
            return replay_live(args.bag, args.rate, keep_stamps=args.keep_stamps)
        cfg = build(EstimatorConfig, {"kind": args.kind, "derivative": args.derivative,
                                      "capture_rate_hz": rate_arg,
                                      "capture_rate_lock": args.capture_rate_lock})
        res = replay_offline(Path(args.bag), cfg, Path(args.out) if args.out else None)
    except (BagError, ConfigError) as exc:
        print(f"replay: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(res.summary())
    return 1 if res.error else 0


if __name__ == "__main__":
    raise SystemExit(main())
