"""``ros2 run csad_estimator estimator``: pose stream in, state/estimate out.

Subscribes ``qualisys/pose`` (remap it to a real driver's topic) and ``control/tau`` (for the
model-based observer); publishes ``state/estimate`` (nav_msgs/Odometry, twist in the body frame)
for every answered input (``Estimate.answered``: accepted, or refused for its content and
answered dead-reckoned), stamped with the input's stamp, and ``/diagnostics`` with the mode and
the counters. The pose covariance says how much to trust the estimate (the core's
``variances``): small in normal mode, growing while dead reckoning, ``LOST_VARIANCE`` (1e4) when
lost. All the mathematics and every policy are the core's (:mod:`.core`, :mod:`.checks`); this
file converts messages, keeps the node's clock checks and publishes.

A watchdog publishes flagged dead-reckoned estimates during silence: always on wall time; on
simulated time only with ``node.watchdog_in_sim`` (in lockstep a drop-out answers nothing and the
estimator dead-reckons across the gap when the stream resumes, which keeps runs reproducible).
Non-finite values, positions outside the basin, impossible quaternions, old and duplicate stamps
are refused and counted; a stamp more than ``node.max_future_s`` ahead of the node's clock is
refused (``csad_common.stamps``, in lockstep the plant's stamp is the clock); a stamp more than
``node.clock_jump_s`` older than the last one is a backward clock jump and resets the estimator.

Real-time mode (wall time): ``qualisys/pose`` and ``control/tau`` are subscribed best effort with
a depth of 10 (``qos.REALTIME_INPUT``), so a driver publishing best effort (the sensor-data
profile) or reliable connects alike, and a pose older than ``node.max_age_s`` on arrival is
dropped and counted (a flood or a stalled executor is reported as overload, WARN). In lockstep
(simulated time) the inputs are reliable and deep: every message counts.

The capture rate is learned from the stream (``capture_rate_hz: auto``): until it is known the
mode is ``learning`` (WARN); a configured rate that the stream contradicts is reported (WARN,
both rates).
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from csad_common import diagnostics as dg
from csad_common import fastsub
from csad_common.msgs import LOST_VARIANCE, WORLD
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, REALTIME_INPUT
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, FUTURE, OLD, check_stamp, ns_to_s, s_to_ns
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_model.config import param
from csad_model.timebase import join_ns, split_ns

from .config import EstimatorConfig
from .core import SEVERITY, make_estimator

#: the diagnostic level of each severity of the core's mode table
LEVELS = {"ok": dg.OK, "warn": dg.WARN, "error": dg.ERROR, "stale": dg.STALE}


@dataclass(frozen=True)
class EstimatorNodeConfig:
    watchdog_in_sim: bool = param(False, "run the silence watchdog on simulated time too")
    clock_jump_s: float = param(1.0, "a stamp this much older than the last one is a clock "
                                "jump backwards: reset (s)", lo=0.0, lo_open=True, hi=1e6)
    diagnostics_period_s: float = param(1.0, "period of /diagnostics (s)", lo=0.01, hi=60.0)
    max_future_s: float = param(DEFAULT_MAX_FUTURE_S, "a pose stamped more than this ahead of "
                                "the node's clock is refused (s)", lo=0.0, hi=60.0)
    max_age_s: float = param(0.5, "real-time mode: a pose older than this on arrival (on the "
                             "node's clock) is dropped and counted as overload (s)",
                             lo=0.001, hi=3600.0)


def msg_ns(pose) -> int:
    """The stamp (ns) of a decoded pose (``csad_common.cdr.PoseStampedFields``)."""
    return join_ns(pose.sec, pose.nanosec)


class EstimatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("estimator", **kwargs)
        self.params = ConfigParameters(self, EstimatorConfig, on_change=self._on_change)
        self.node_params = ConfigParameters(self, EstimatorNodeConfig, prefix="node.")
        self.core = make_estimator(self.params.config)
        self.sim = bool(self.get_parameter("use_sim_time").value)
        qos_in = DATA if self.sim else REALTIME_INPUT
        self.pub_est = self.create_publisher(Odometry, "state/estimate", DATA)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        # raw: the callbacks take the CDR bytes and decode them (csad_common.fastsub)
        self.sub_pose = self.create_subscription(PoseStamped, "qualisys/pose", self._on_pose,
                                                 qos_in, raw=True)
        self.sub_tau = self.create_subscription(WrenchStamped, "control/tau", self._on_tau,
                                                qos_in, raw=True)
        # the observer uses the applied force from the first sample on; the thesis filter not
        self.ready = ReadyAnnouncer(self, [self.sub_pose] + (
            [self.sub_tau] if self.params.config.kind == "observer" else []))
        self.refused_frame = 0
        self.refused_future = 0
        self.refused_undecodable = 0
        self.dropped_old = 0
        self._dropped_reported = 0
        self.clock_jumps = 0
        self.published = 0
        self._warned_rate = ""
        self._tau_gated = self.sim and self.params.config.kind == "observer"
        self._taus: OrderedDict = OrderedDict()      # stamp (ns) -> force, lockstep observer
        self._pending = None                           # a decoded pose (PoseStampedFields)
        self._last_pub_ns: int | None = None
        #: the stamp of the last estimate of a settled sample (not a far-ahead one the core
        #: holds provisionally: no force answers that one, the controller refuses it)
        self._settled_pub_ns: int | None = None
        sim = self.sim
        period = min(self.params.config.silence_s / 2.0, 0.1)
        self.watchdog = None
        if not sim or self.node_params.config.watchdog_in_sim:
            self.watchdog = self.create_timer(period, self._on_watchdog)
        self.diag_timer = self.create_timer(self.node_params.config.diagnostics_period_s,
                                            self._publish_diagnostics)
        cfg = self.params.config
        rate = "learned from the stream" if cfg.capture_auto else f"{cfg.capture_rate_hz:g} Hz"
        kind = f"{cfg.kind} ({cfg.derivative})" if cfg.kind == "thesis" else cfg.kind
        self.get_logger().info(f"estimator ready: {kind}, capture rate {rate}, freeze after "
                               f"{self.core.freeze_run} identical samples")

    def _on_change(self, new, old):
        # a new configuration starts a new estimator (the old state is not valid under it)
        self.core = make_estimator(new)
        self._tau_gated = self.sim and new.kind == "observer"

    # ------------------------------------------------------------------ the observer's force
    # One input rule, here and in the twin: a pose is estimated with the force that answers the
    # last estimate published (the controller stamps its force with the estimate's stamp; it
    # is what the thrusters applied since). In lockstep a pose whose force has not arrived yet
    # waits for it (DDS does not order the samples of two writers); a newer pose, or the force
    # of a later stamp, releases it with the force known then. In real time the latest force is
    # used: the stream does not wait.
    def _on_tau(self, msg):
        try:
            w = fastsub.wrench_stamped(msg)      # CDR bytes (raw) or a WrenchStamped
        except fastsub.CdrError:
            self.refused_undecodable += 1
            return
        tau = (w.force[0], w.force[1], w.torque[2])
        if not self._tau_gated:
            self.core.set_applied_force(tau)     # refuses non-finite, clamps
            return
        ns = join_ns(w.sec, w.nanosec)
        self._taus[ns] = tau
        while len(self._taus) > 64:
            self._taus.popitem(last=False)
        if self._pending is not None and ns >= (self._gate_ns() or 0):
            self._release()

    def _gate_ns(self):
        """The estimate whose force the next pose waits for: the last one published, or while
        the core holds a far-ahead sample provisionally, the last settled one."""
        if self.core.pending_horizon_s() is not None:
            return self._settled_pub_ns
        return self._last_pub_ns

    def _release(self):
        msg, self._pending = self._pending, None
        tau = self._taus.get(self._gate_ns())
        if tau is None and self._taus:
            older = [k for k in self._taus if k <= msg_ns(msg)]
            tau = self._taus[max(older)] if older else None
        if tau is not None:
            self.core.set_applied_force(tau)
        self._estimate_pose(msg)

    def _on_pose(self, data):
        try:
            msg = fastsub.pose_stamped(data)     # CDR bytes (raw) or a PoseStamped
        except fastsub.CdrError:
            self.refused_undecodable += 1
            return
        if msg.frame_id not in (WORLD, ""):
            self.refused_frame += 1
            return
        ns = msg_ns(msg)
        cfg = self.node_params.config
        verdict = check_stamp(ns, self.get_clock().now().nanoseconds,
                              max_future_ns=s_to_ns(cfg.max_future_s),
                              max_age_ns=None if self.sim else s_to_ns(cfg.max_age_s))
        if verdict == FUTURE:
            self.refused_future += 1
            return
        if verdict == OLD:
            self.dropped_old += 1
            return
        if self._tau_gated:
            if self._pending is not None:
                self._release()
            gate = self._gate_ns()
            if gate is not None and gate not in self._taus:
                self._pending = msg                 # waits for the force of the last estimate
                return
            tau = self._taus.get(gate)
            if tau is not None:
                self.core.set_applied_force(tau)
        self._estimate_pose(msg)

    def _estimate_pose(self, msg):
        cfg = self.node_params.config
        ns = msg_ns(msg)
        t = ns_to_s(ns)
        last = self._last_pub_ns                  # the stamp of the last estimate published
        pending = self.core.pending_horizon_s()
        if last is not None and pending is not None:
            # that estimate was of a sample far ahead taken provisionally: the settled timeline
            # is the one before it (the core undoes the sample when this one continues it)
            last = min(last, s_to_ns(pending))
        if last is not None and ns < last - s_to_ns(cfg.clock_jump_s):
            self.get_logger().warning(f"clock jumped back from {ns_to_s(last):.3f} s to {t:.3f} s: "
                                      "estimator reset")
            self.clock_jumps += 1
            self.core.reset()
            self.core.counters.resets += 1
        (x, y, _z), (qx, qy, qz, qw) = msg.position, msg.orientation
        est = self.core.step_pose(t, x, y, qx, qy, qz, qw)
        if self.core.rate_warning != self._warned_rate:
            self._warned_rate = self.core.rate_warning
            if self._warned_rate:
                self.get_logger().warning(self._warned_rate)
        if not est.answered:
            return
        self._last_pub_ns = ns
        if self.core.pending_horizon_s() is None:
            self._settled_pub_ns = ns
        self._publish(est, msg.sec, msg.nanosec)     # the input's stamp as it came

    def _publish(self, est, sec: int, nanosec: int):
        pv, tv = self.core.variances(est, LOST_VARIANCE)
        # pre-serialized: the bytes of msgs.odom_msg (csad_common.fastsub)
        self.pub_est.publish(fastsub.odom_cdr(est.eta_ned, est.nu_body, sec, nanosec, pv, tv))
        self.published += 1

    def _on_watchdog(self):
        now = self.get_clock().now()
        est = self.core.tick(ns_to_s(now.nanoseconds))
        if est is not None:
            self._publish(est, *split_ns(s_to_ns(est.t_s)))

    def _publish_diagnostics(self):
        d = self.core.diagnostics()
        d.update(refused_frame=self.refused_frame, refused_future_stamp=self.refused_future,
                 refused_undecodable=self.refused_undecodable,
                 dropped_old=self.dropped_old, clock_jumps=self.clock_jumps,
                 published=self.published)
        mode = d["mode"]
        level = LEVELS[SEVERITY.get(mode, "warn")]
        refused = self.core.counters.refused() + self.refused_frame + self.refused_future \
            + self.refused_undecodable
        msg = f"mode {mode}; {d['freezes']} freezes, {d['jumps_refused']} jumps refused, " \
              f"{refused} samples refused"
        if mode == "learning":
            msg += "; learning the capture rate"
        if d["capture_rate_warning"]:
            level = max(level, dg.WARN)
            msg += "; " + d["capture_rate_warning"]
        new_drops = self.dropped_old - self._dropped_reported
        self._dropped_reported = self.dropped_old
        if new_drops:
            level = max(level, dg.WARN)
            msg += (f"; overload: {new_drops} poses older than "
                    f"{self.node_params.config.max_age_s:g} s dropped")
        if d["state_resets"]:
            level = max(level, dg.WARN)
        if d["variance_test_failed"]:
            # the innovation is noisier than the filter is tuned for: the estimate is published
            # but it is not what the tuning promises
            level = max(level, dg.WARN)
            msg += (f"; variance test failed: innovation std above "
                    f"{self.core.config.variance_limit_m:g} m")
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(),
                                       dg.status("csad/estimator", level, msg, d)))


def main(argv=None):
    return run_node(EstimatorNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
