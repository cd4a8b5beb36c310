"""``ros2 run csad_control controller``: estimate + target in, applied force out.

Subscribes ``state/estimate`` and ``guidance/target``; answers every estimate exactly once, when
the target with the same stamp is there, with ``control/tau`` (after actuator handling),
``control/tau_desired`` and, with the governor, ``guidance/reference``, all with the estimate's
stamp. ``law`` and ``handling`` (and every gain) can be changed while it runs through the
standard parameter services; the switch is bumpless and an unknown name is refused with a reason.

Safety: an estimate older than ``node.max_estimate_age_s`` (checked on the node's clock) or
flagged lost (pose variance >= 1e4) makes the force ramp to zero, with a diagnostic error;
non-finite inputs are refused and counted. Stamps follow the one policy of
``csad_common.stamps``: an estimate or target stamped more than ``node.max_future_s`` ahead of
the node's clock is refused and counted (``refused_future``, WARN) and never becomes the latest
answered stamp; the watchdog counts an estimate ahead of the clock (a negative age) as stale.
An applied force above ``actuator_limit`` (what the thrusters give) is reported at WARN with
the peak and the share of ticks.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

from csad_common import diagnostics as dg
from csad_common import stamps
from csad_common.msgs import (LOST_VARIANCE, finite, odom_to_state, stamp_to_ns, stamp_to_s,
                              target_from_msg, target_msg, wrench_msg, ns_to_stamp)
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, REALTIME_INPUT
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_model.config import param

from .config import ControlConfig
from .core import Controller, ControllerError, Target


@dataclass(frozen=True)
class ControllerNodeConfig:
    max_estimate_age_s: float = param(0.5, "an estimate older than this makes the force ramp to "
                                      "zero (s)", lo=0.01, hi=60.0)
    watchdog_period_s: float = param(0.05, "period of the staleness check (s)", lo=0.001,
                                     hi=10.0)
    diagnostics_period_s: float = param(1.0, "period of /diagnostics (s)", lo=0.01, hi=60.0)
    max_pending: int = param(200, "estimates or targets kept while waiting for their pair",
                             lo=1, hi=100000)
    max_future_s: float = param(stamps.DEFAULT_MAX_FUTURE_S, "a stamp more than this ahead of "
                                "the node's clock is refused (s; csad_common.stamps)", lo=0.0,
                                hi=10.0)


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("controller", **kwargs)
        self.params = ConfigParameters(self, ControlConfig, on_change=self._on_change)
        self.node_params = ConfigParameters(self, ControllerNodeConfig, prefix="node.")
        self.core = Controller(self.params.config)
        self.pub_tau = self.create_publisher(WrenchStamped, "control/tau", DATA)
        self.pub_taud = self.create_publisher(WrenchStamped, "control/tau_desired", DATA)
        self.pub_ref = self.create_publisher(MultiDOFJointTrajectory, "guidance/reference", DATA)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        # lockstep: deep reliable queues (every message counts); real time: best effort with a
        # small depth, so best-effort and reliable publishers both connect and nothing waits
        qos_in = DATA if self.get_parameter("use_sim_time").value else REALTIME_INPUT
        self.sub_est = self.create_subscription(Odometry, "state/estimate", self._on_estimate,
                                                qos_in)
        self.sub_tgt = self.create_subscription(MultiDOFJointTrajectory, "guidance/target",
                                                self._on_target, qos_in)
        self.ready = ReadyAnnouncer(self, [self.sub_est, self.sub_tgt])
        self.estimates: OrderedDict[int, tuple] = OrderedDict()
        self.targets: OrderedDict[int, tuple] = OrderedDict()
        self.last_eta = self.last_nu = None
        self.last_est_ns: int | None = None
        self.answered_ns = -1
        self.counts = {"answers": 0, "refused_nonfinite": 0, "refused_old": 0,
                       "refused_future": 0, "safe_steps": 0, "lost": 0, "law_errors": 0}
        self._future_reported = 0
        self.safe_reason = ""
        self.last_future = ""
        self.create_timer(self.node_params.config.watchdog_period_s, self._on_watchdog)
        self.create_timer(self.node_params.config.diagnostics_period_s, self._diagnostics)
        c = self.params.config
        self.get_logger().info(f"controller ready: {c.law} with {c.handling}, model {c.vessel}")

    def _on_change(self, new, old):
        try:
            self.core.reconfigure(new, self.last_eta, self.last_nu)
        except ControllerError as exc:
            raise ValueError(str(exc)) from None
        self.get_logger().info(f"now {new.law} with {new.handling}")

    # ------------------------------------------------------------------ inputs
    def _on_estimate(self, msg: Odometry):
        eta, nu, var = odom_to_state(msg)
        ns = stamp_to_ns(msg.header.stamp)
        if not finite(eta, nu):
            self.counts["refused_nonfinite"] += 1
            return
        if self._from_future(ns):
            return
        if ns <= self.answered_ns:
            self.counts["refused_old"] += 1
            return
        self.estimates[ns] = (eta, nu, var)
        self._trim(self.estimates)
        self._try(ns)

    def _on_target(self, msg: MultiDOFJointTrajectory):
        try:
            eta, deta, ddeta, _leg, _done = target_from_msg(msg)
        except (IndexError, AttributeError):
            self.counts["refused_nonfinite"] += 1
            return
        if not finite(eta, deta, ddeta):
            self.counts["refused_nonfinite"] += 1
            return
        ns = stamp_to_ns(msg.header.stamp)
        if self._from_future(ns):
            return
        self.targets[ns] = Target(eta, deta, ddeta)
        self._trim(self.targets)
        self._try(ns)

    def _from_future(self, ns: int) -> bool:
        """Refuse (and count) a stamp too far ahead of the node's clock."""
        now = self.get_clock().now().nanoseconds
        tol = stamps.s_to_ns(self.node_params.config.max_future_s)
        if stamps.check_stamp(ns, now, max_future_ns=tol) == stamps.FUTURE:
            self.counts["refused_future"] += 1
            self.last_future = f"stamp {(ns - now) * 1e-9:.3f} s ahead of the clock refused"
            return True
        return False

    def _trim(self, d):
        while len(d) > self.node_params.config.max_pending:
            d.popitem(last=False)

    # ------------------------------------------------------------------ the answer
    def _try(self, ns):
        if ns not in self.estimates or ns not in self.targets:
            return
        eta, nu, var = self.estimates.pop(ns)
        target = self.targets.pop(ns)
        for d in (self.estimates, self.targets):
            for old in [k for k in d if k < ns]:
                del d[old]
        stamp = ns_to_stamp(ns)
        t = stamp_to_s(stamp)
        self.last_eta, self.last_nu, self.last_est_ns = eta, nu, ns
        if var >= LOST_VARIANCE:
            self.counts["lost"] += 1
            self.safe_reason = "estimator reports the estimate lost"
            out = self.core.safe_step(t)
        else:
            try:
                out = self.core.step(t, eta, nu, target)
                self.safe_reason = ""
            except ControllerError as exc:
                self.counts["law_errors"] += 1
                self.safe_reason = str(exc)
                out = self.core.safe_step(t)
        self.answered_ns = ns
        self.counts["answers"] += 1
        if out.safe:
            self.counts["safe_steps"] += 1
        self.pub_tau.publish(wrench_msg(out.tau_applied, stamp))
        self.pub_taud.publish(wrench_msg(out.tau_desired, stamp))
        if out.reference is not None:
            self.pub_ref.publish(target_msg(out.reference, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                            stamp, "reference"))

    def _on_watchdog(self):
        now = self.get_clock().now()
        if self.last_est_ns is None or now.nanoseconds <= 0:
            return                                # no estimate yet, or the clock is unknown
        tol = stamps.s_to_ns(self.node_params.config.max_future_s)
        age = stamps.age_s(now.nanoseconds, self.last_est_ns, max_future_ns=tol)
        if age > self.node_params.config.max_estimate_age_s:
            if age == float("inf"):
                self.safe_reason = (f"last estimate stamped "
                                    f"{(self.last_est_ns - now.nanoseconds) * 1e-9:.2f} s ahead "
                                    "of the clock: stale")
            else:
                self.safe_reason = f"estimate is {age:.2f} s old"
            out = self.core.safe_step(now.nanoseconds * 1e-9)
            self.counts["safe_steps"] += 1
            self.pub_tau.publish(wrench_msg(out.tau_applied, now.to_msg()))

    def _diagnostics(self):
        d = self.core.diagnostics()
        d.update(self.counts)
        d["parameter_rejections"] = self.params.rejections
        if self.params.last_rejection:
            d["last_rejection"] = self.params.last_rejection
        level = dg.ERROR if self.safe_reason else dg.OK
        bounds = (d.get("w_hat_at_bound") or d.get("theta_at_bound")
                  or d.get("phi_hat_at_bound"))
        notes = []
        if bounds:
            notes.append("adaptive estimate at its bound")
        ticks, over, peak = self.core.take_demand()
        lim = self.core.config.actuator_limit
        if over:
            notes.append(f"applied force above the actuator limit in {over} of {ticks} ticks: "
                         f"peak [{peak[0]:.2f}, {peak[1]:.2f}, {peak[2]:.2f}] against "
                         f"[{lim[0]:.2f}, {lim[1]:.2f}, {lim[2]:.2f}] (N, N, N m)")
        d["demand_peak"] = peak
        fut = self.counts["refused_future"] - self._future_reported
        self._future_reported = self.counts["refused_future"]
        if fut:
            notes.append(f"{fut} stamp(s) ahead of the clock refused ({self.last_future})")
        if notes and level == dg.OK:
            level = dg.WARN
        msg = "; ".join([self.safe_reason or f"{d['law']} with {d['handling']}"] + notes)
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(),
                                       dg.status("csad/controller", level, msg, d)))


def main(argv=None):
    return run_node(ControllerNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
