"""``ros2 run csad_guidance four_corner``: the 4-corner target generator.

Subscribes ``state/estimate``; answers every estimate with ``guidance/target`` stamped with the
estimate's stamp (``joint_names[0]`` = ``leg:<k>``, ``leg:<k>:done`` when complete); publishes
``guidance/leg`` (std_msgs/Int32) when the leg changes and ``guidance/complete``
(std_msgs/Bool, latched). Services ``~/start``, ``~/stop``, ``~/reset`` (std_srvs/Trigger).
The switching tolerance is evaluated on the estimated pose. An estimate stamped further ahead of
the node's clock than ``node.max_future_s`` (csad_common.stamps; in lockstep the clock is the
plant's ``/clock``) is refused and counted on ``/diagnostics``: it would otherwise be answered
and its stamp become the controller's latest.
"""
from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import Bool, Int32
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from csad_common import diagnostics as dg
from csad_common import fastsub
from csad_common.msgs import finite
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, LATCHED, REALTIME_INPUT
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, FUTURE, check_stamp, ns_to_s, s_to_ns
from csad_model.config import param
from csad_model.timebase import join_ns

from .core import Guidance, GuidanceConfig


@dataclass(frozen=True)
class GuidanceNodeConfig:
    max_future_s: float = param(DEFAULT_MAX_FUTURE_S, "an estimate stamped further ahead of "
                                "the node's clock than this is refused and counted (s)",
                                lo=0.0, hi=60.0)


class GuidanceNode(Node):
    def __init__(self, **kwargs):
        super().__init__("guidance", **kwargs)
        self.params = ConfigParameters(self, GuidanceConfig, on_change=self._on_change)
        self.node_params = ConfigParameters(self, GuidanceNodeConfig, prefix="node.")
        self.core = Guidance(self.params.config)
        self.pub_target = self.create_publisher(MultiDOFJointTrajectory, "guidance/target", DATA)
        self.pub_leg = self.create_publisher(Int32, "guidance/leg", LATCHED)
        self.pub_done = self.create_publisher(Bool, "guidance/complete", LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        # raw: the callback takes the CDR bytes and decodes them (csad_common.fastsub)
        # real time: the newest estimates, not a backlog (as the estimator's and controller's
        # inputs); lockstep keeps the deep reliable queue (there every message counts)
        qos_in = DATA if self.get_parameter("use_sim_time").value else REALTIME_INPUT
        self.sub = self.create_subscription(Odometry, "state/estimate", self._on_estimate, qos_in,
                                            raw=True)
        self.ready = ReadyAnnouncer(self, [self.sub])
        self.create_service(Trigger, "~/start", self._start)
        self.create_service(Trigger, "~/stop", self._stop)
        self.create_service(Trigger, "~/reset", self._reset)
        self.refused = 0
        self.refused_future = 0
        self.refused_undecodable = 0
        self.last_refusal = ""
        self._leg = None
        self._done = False
        self.pub_done.publish(Bool(data=False))
        self.create_timer(1.0, self._diagnostics)

    def _on_change(self, new, old):
        self.core = Guidance(new)

    def _start(self, _req, resp):
        self.core.start()
        resp.success, resp.message = True, "4-corner test started"
        return resp

    def _stop(self, _req, resp):
        self.core.stop()
        resp.success, resp.message = True, "stopped: the target holds"
        return resp

    def _reset(self, _req, resp):
        self.core.reset()
        self._done = False
        self.pub_done.publish(Bool(data=False))
        resp.success, resp.message = True, "reset to the first leg"
        return resp

    def _on_estimate(self, msg):
        try:
            f = fastsub.odometry(msg)            # CDR bytes (raw) or an Odometry
        except fastsub.CdrError as exc:
            self.refused_undecodable += 1
            self.last_refusal = f"undecodable estimate: {exc}"
            return
        eta, _nu, _var = fastsub.odom_state(f)
        if not finite(eta):
            self.refused += 1
            self.last_refusal = f"non-finite pose {eta}"
            return
        stamp_ns = join_ns(f.sec, f.nanosec)
        now_ns = self.get_clock().now().nanoseconds
        max_future_ns = s_to_ns(self.node_params.config.max_future_s)
        if check_stamp(stamp_ns, now_ns, max_future_ns=max_future_ns) == FUTURE:
            self.refused_future += 1
            self.last_refusal = (f"estimate stamped {ns_to_s(stamp_ns - now_ns):.3f} s ahead "
                                 "of the clock")
            if self.refused_future in (1, 10, 100, 1000):
                self.get_logger().warning(f"refused: {self.last_refusal} "
                                          f"({self.refused_future} so far)")
            return
        out = self.core.step(ns_to_s(stamp_ns), eta)
        label = f"leg:{out.leg}" + (":done" if out.done else "")
        # pre-serialized: the bytes of msgs.target_msg, the estimate's stamp as it came
        self.pub_target.publish(fastsub.target_cdr(out.eta, out.deta, out.ddeta, f.sec,
                                                   f.nanosec, label))
        if out.leg != self._leg:
            self._leg = out.leg
            self.get_logger().info(f"leg {out.leg + 1} of {self.core.n_legs} at t = "
                                   f"{ns_to_s(stamp_ns):.2f} s")
            self.pub_leg.publish(Int32(data=int(out.leg)))
        if out.done and not self._done:
            self._done = True
            self.pub_done.publish(Bool(data=True))
            self.get_logger().info("4-corner test complete")

    def _diagnostics(self):
        c = self.core
        vals = {"leg": c.leg, "legs": c.n_legs, "done": c.done, "started": c.started,
                "refused_nonfinite": self.refused, "refused_future": self.refused_future,
                "refused_undecodable": self.refused_undecodable, "goal": c.goal()}
        text = "complete" if c.done else f"leg {c.leg + 1} of {c.n_legs}"
        level = dg.OK
        refused = self.refused + self.refused_future + self.refused_undecodable
        if refused:
            level = dg.WARN
            text += f"; {refused} estimates refused: {self.last_refusal}"
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(), dg.status(
            "csad/guidance", level, text, vals)))


def main(argv=None):
    return run_node(GuidanceNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
