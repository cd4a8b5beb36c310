"""``ros2 run csad_estimator estimator``: pose stream in, state/estimate out.

Subscribes ``qualisys/pose`` (remap it to a real driver's topic) and ``control/tau`` (for the
model-based observer); publishes ``state/estimate`` (nav_msgs/Odometry, twist in the body frame)
for every accepted input, stamped with the input's stamp, and ``/diagnostics`` with the mode and
the counters. The pose covariance says how much to trust the estimate: small in normal mode,
growing while dead reckoning, ``LOST_VARIANCE`` (1e4) when lost.

A watchdog publishes flagged dead-reckoned estimates during silence: always on wall time; on
simulated time only with ``node.watchdog_in_sim`` (in lockstep a drop-out answers nothing and the
estimator dead-reckons across the gap when the stream resumes, which keeps runs reproducible).
Non-finite values, old and duplicate stamps are refused and counted; a stamp more than
``node.clock_jump_s`` older than the last one is a backward clock jump and resets the estimator.
"""
from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from csad_common import diagnostics as dg
from csad_common.msgs import (LOST_VARIANCE, WORLD, finite, odom_msg, pose_to_eta, s_to_stamp,
                              stamp_to_s, wrench_to_tau)
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_model.config import param

from .config import EstimatorConfig
from .core import LOST, make_estimator


@dataclass(frozen=True)
class EstimatorNodeConfig:
    watchdog_in_sim: bool = param(False, "run the silence watchdog on simulated time too")
    clock_jump_s: float = param(1.0, "a stamp this much older than the last one is a clock "
                                "jump backwards: reset (s)", lo=0.0, lo_open=True, hi=1e6)
    diagnostics_period_s: float = param(1.0, "period of /diagnostics (s)", lo=0.01, hi=60.0)


def variances(est):
    """Pose and twist variances that say how far to trust an estimate."""
    if est.mode == LOST:
        return (LOST_VARIANCE,) * 3, (LOST_VARIANCE,) * 3
    base = 1e-6 + (0.02 * est.dead_reckoning_s) ** 2
    return (base, base, base * 0.1), (1e-6, 1e-6, 1e-6)


class EstimatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("estimator", **kwargs)
        self.params = ConfigParameters(self, EstimatorConfig, on_change=self._on_change)
        self.node_params = ConfigParameters(self, EstimatorNodeConfig, prefix="node.")
        self.core = make_estimator(self.params.config)
        self.pub_est = self.create_publisher(Odometry, "state/estimate", DATA)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        self.sub_pose = self.create_subscription(PoseStamped, "qualisys/pose", self._on_pose,
                                                 DATA)
        self.sub_tau = self.create_subscription(WrenchStamped, "control/tau", self._on_tau, DATA)
        # the observer uses the applied force from the first sample on; the thesis filter not
        self.ready = ReadyAnnouncer(self, [self.sub_pose] + (
            [self.sub_tau] if self.params.config.kind == "observer" else []))
        self.refused_frame = 0
        self.clock_jumps = 0
        self.published = 0
        self.last_t: float | None = None
        sim = self.get_parameter("use_sim_time").value
        period = min(self.params.config.silence_s / 2.0, 0.1)
        self.watchdog = None
        if not sim or self.node_params.config.watchdog_in_sim:
            self.watchdog = self.create_timer(period, self._on_watchdog)
        self.diag_timer = self.create_timer(self.node_params.config.diagnostics_period_s,
                                            self._publish_diagnostics)
        self.get_logger().info(f"estimator ready: {self.params.config.kind}, freeze after "
                               f"{self.core.freeze_run} identical samples")

    def _on_change(self, new, old):
        # a new configuration starts a new estimator (the old state is not valid under it)
        self.core = make_estimator(new)

    def _on_tau(self, msg):
        tau = wrench_to_tau(msg)
        if finite(tau):
            self.core.set_applied_force(tau)

    def _on_pose(self, msg: PoseStamped):
        if msg.header.frame_id not in (WORLD, ""):
            self.refused_frame += 1
            return
        t = stamp_to_s(msg.header.stamp)
        if self.last_t is not None and t < self.last_t - self.node_params.config.clock_jump_s:
            self.get_logger().warning(f"clock jumped back from {self.last_t:.3f} s to {t:.3f} s: "
                                      "estimator reset")
            self.clock_jumps += 1
            self.core.reset()
            self.core.counters.resets += 1
        eta = pose_to_eta(msg.pose)
        est = self.core.step(t, eta)
        if not (est.accepted or est.reason == "jump"):
            return
        self.last_t = t
        self._publish(est, msg.header.stamp)

    def _publish(self, est, stamp):
        pv, tv = variances(est)
        self.pub_est.publish(odom_msg(est.eta_ned, est.nu_body, stamp, pv, tv))
        self.published += 1

    def _on_watchdog(self):
        now = self.get_clock().now()
        est = self.core.tick(now.nanoseconds * 1e-9)
        if est is not None:
            self._publish(est, s_to_stamp(est.t_s))

    def _publish_diagnostics(self):
        d = self.core.diagnostics()
        d.update(refused_frame=self.refused_frame, clock_jumps=self.clock_jumps,
                 published=self.published)
        mode = d["mode"]
        level = {"normal": dg.OK, "recovering": dg.OK, "init": dg.STALE, "frozen": dg.WARN,
                 "dead_reckoning": dg.WARN, "lost": dg.ERROR}.get(mode, dg.WARN)
        refused = (d["refused_nonfinite"] + d["refused_old_stamp"] + d["refused_duplicate_stamp"]
                   + self.refused_frame)
        msg = f"mode {mode}; {d['freezes']} freezes, {d['jumps_refused']} jumps refused, " \
              f"{refused} samples refused"
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(),
                                       dg.status("csad/estimator", level, msg, d)))


def main(argv=None):
    return run_node(EstimatorNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
