"""``ros2 run csad_thrusters allocator``: generalized force in, one command per thruster out.

Subscribes ``control/tau`` (geometry_msgs/WrenchStamped, ``base_link_frd``); answers every
force with

- ``thruster/<name>/command`` (geometry_msgs/Wrench), one per thruster, ``<name>`` in
  ``bow_center``, ``bow_starboard``, ``bow_port``, ``stern_center``, ``stern_port``,
  ``stern_starboard`` (thrusters 1..6): the topic names and the message of the lab's
  ``cybership_thrusters`` drivers (cybership_software_suite, ``drillship`` configuration).
  ``force.x, force.y`` is the thrust vector to command in the thruster's mount frame (origin
  at the thruster, axes of ``base_link_frd``): f (cos alpha, sin alpha), the open-water thrust
  to ask for (the effective thrust over the loss factor); torque is zero. The lab's azimuth
  driver reads atan2(force.y, force.x) as the angle and the magnitude as the thrust. To drive
  the lab's drivers in their own namespace, remap, e.g.
  ``-r thruster/bow_center/command:=/drillship/thruster/bow_center/command`` (one per
  thruster) or run the allocator in that namespace (``-r __ns:=/drillship``) and remap
  ``control/tau``. Only with ``node.per_thruster_topics`` (default true: the lab's drivers
  listen there); off, these six publishers are not created. The pipeline turns it off
  wherever the plant is the simulator (every profile it runs): the simulated plant reads
  ``thrusters/command`` only, which carries the same numbers (the Wrench is
  command (cos alpha, sin alpha) of its joint).
- ``thrusters/command`` (sensor_msgs/JointState, same stamp as the force): all six commands in
  one stamped message (``csad_thrusters.msgs``: position = azimuth, effort = thrust), for a
  lockstep plant and the bags; published after the six Wrenches;
- ``control/tau_attained`` (WrenchStamped, same stamp): B(alpha) f, what the thrusters can give
  after their limits (and without the failed ones);
- ``/diagnostics`` (``csad/allocator``): method, failed thrusters, saturation per thruster (the
  share of allocations at a bound), the allocation residual (last and largest), refusals.

Parameters: every field of ``AllocatorConfig`` (``method``, ``saturation``, ``weights``,
``failed``, ...), changeable while it runs; a bad value is refused with the reason. A
thruster is also taken out when a ``csad/thrusters`` status on ``/diagnostics`` (the plant's)
lists it under ``failed`` (``node.follow_diagnostics``), and put back when it no longer does.
The messages are built once and refilled for every answer (the stamp, the values).
Stamps: ``csad_common.stamps`` (a force stamped more than ``node.max_future_s`` ahead of the
node's clock is refused and counted); non-finite forces are refused and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Wrench, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from csad_common import diagnostics as dg
from csad_common import stamps
from csad_common.msgs import BODY, stamp_to_ns, wrench_to_tau
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, REALTIME_INPUT
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_model.config import param

from .allocation import Allocator
from .config import NAMES, N_THRUSTERS, AllocatorConfig
from .msgs import command_msg

#: The plant's thruster status on /diagnostics, and its key listing failed thrusters (1..6).
THRUSTER_STATUS = "csad/thrusters"
FAILED_KEY = "failed"


def command_topic(name: str) -> str:
    return f"thruster/{name}/command"


def parse_failed(text: str) -> tuple:
    """'[2, 5]', '2,5' or '' -> (2, 5); numbers outside 1..6 are dropped."""
    out = []
    for part in text.replace("[", " ").replace("]", " ").replace(",", " ").split():
        try:
            v = int(float(part))
        except ValueError:
            continue
        if 1 <= v <= N_THRUSTERS and v not in out:
            out.append(v)
    return tuple(sorted(out))


@dataclass(frozen=True)
class AllocatorNodeConfig:
    diagnostics_period_s: float = param(1.0, "period of /diagnostics (s)", lo=0.01, hi=60.0)
    max_future_s: float = param(stamps.DEFAULT_MAX_FUTURE_S, "a stamp more than this ahead of "
                                "the node's clock is refused (s; csad_common.stamps)", lo=0.0,
                                hi=10.0)
    follow_diagnostics: bool = param(True, "take out the thrusters a csad/thrusters status on "
                                     "/diagnostics lists as failed")
    per_thruster_topics: bool = param(True, "publish one geometry_msgs/Wrench per thruster on "
                                      "thruster/<name>/command (the lab's drivers listen "
                                      "there); off, only thrusters/command carries the "
                                      "commands (a simulated plant reads nothing else); fixed "
                                      "at start")


class AllocatorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("allocator", **kwargs)
        self.params = ConfigParameters(self, AllocatorConfig, on_change=self._on_change)
        self.node_params = ConfigParameters(self, AllocatorNodeConfig, prefix="node.",
                                            on_change=self._on_node_change,
                                            read_only=("per_thruster_topics",))
        self._max_future_ns = stamps.s_to_ns(self.node_params.config.max_future_s)
        self.reported_failed: tuple = ()
        self.core = Allocator(self._effective(self.params.config))
        self.pub_cmd = ([self.create_publisher(Wrench, command_topic(n), DATA) for n in NAMES]
                        if self.node_params.config.per_thruster_topics else [])
        self.pub_js = self.create_publisher(JointState, "thrusters/command", DATA)
        self.pub_att = self.create_publisher(WrenchStamped, "control/tau_attained", DATA)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        # real time: the newest forces, not a backlog (as the estimator's and controller's
        # inputs); lockstep keeps the deep reliable queue (there every message counts)
        qos_in = DATA if self.get_parameter("use_sim_time").value else REALTIME_INPUT
        self.sub = self.create_subscription(WrenchStamped, "control/tau", self._on_tau, qos_in)
        self.sub_diag = self.create_subscription(DiagnosticArray, "/diagnostics",
                                                 self._on_diagnostics, DIAG)
        self.ready = ReadyAnnouncer(self, [self.sub])
        self.counts = {"allocations": 0, "refused_nonfinite": 0, "refused_future": 0,
                       "reconfigurations": 0}
        self.saturated = [0] * N_THRUSTERS
        self.last_residual = (0.0, 0.0, 0.0)
        self.max_residual = 0.0
        self.last_refusal = ""
        self.create_timer(self.node_params.config.diagnostics_period_s, self._diagnostics)
        self._clock = self.get_clock()
        # the answers, built once (frames and joint names never change), refilled per force
        self._msg_w = Wrench()
        self._msg_js = command_msg((0.0,) * N_THRUSTERS, (0.0,) * N_THRUSTERS,
                                   self._clock.now().to_msg())
        self._msg_att = WrenchStamped()
        self._msg_att.header.frame_id = BODY
        c = self.core.config
        self.get_logger().info(f"allocator ready: {c.method}, failed {list(c.failed)}"
                               + ("" if self.pub_cmd else "; no per-thruster topics"))

    # ---------------------------------------------------------------- configuration
    def _effective(self, cfg: AllocatorConfig) -> AllocatorConfig:
        failed = tuple(sorted(set(int(i) for i in cfg.failed) | set(self.reported_failed)))
        return replace(cfg, failed=failed)

    def _rebuild(self, cfg: AllocatorConfig):
        alpha = self.core.alpha if hasattr(self, "core") else None
        self.core = Allocator(self._effective(cfg), alpha)
        self.counts["reconfigurations"] += 1
        self.get_logger().info(f"allocation now {cfg.method}, failed "
                               f"{list(self.core.config.failed)}")

    def _on_change(self, new, old):
        self._rebuild(new)

    def _on_node_change(self, new, old):
        self._max_future_ns = stamps.s_to_ns(new.max_future_s)

    def _on_diagnostics(self, msg: DiagnosticArray):
        if not self.node_params.config.follow_diagnostics:
            return
        for s in msg.status:
            if s.name != THRUSTER_STATUS:
                continue
            failed = parse_failed(dg.values_of(s).get(FAILED_KEY, ""))
            if failed != self.reported_failed:
                self.reported_failed = failed
                self._rebuild(self.params.config)

    # ---------------------------------------------------------------- the answer
    def _on_tau(self, msg: WrenchStamped):
        stamp = msg.header.stamp
        ns = stamp_to_ns(stamp)
        now = self._clock.now().nanoseconds
        if stamps.check_stamp(ns, now, max_future_ns=self._max_future_ns) == stamps.FUTURE:
            self.counts["refused_future"] += 1
            self.last_refusal = f"force stamped {stamps.ns_to_s(ns - now):.3f} s ahead of the clock"
            return
        tau = wrench_to_tau(msg)
        if not all(map(math.isfinite, tau)):
            self.counts["refused_nonfinite"] += 1
            self.last_refusal = f"non-finite force {tau} refused"
            return
        a = self.core.allocate(tau)
        if self.pub_cmd:
            w, cos, sin = self._msg_w, math.cos, math.sin
            for pub, f, al in zip(self.pub_cmd, a.command_n, a.alpha_rad):
                w.force.x = f * cos(al)
                w.force.y = f * sin(al)
                pub.publish(w)
        self.pub_js.publish(command_msg(a.alpha_rad, a.command_n, stamp, into=self._msg_js))
        att = self._msg_att
        att.header.stamp = stamp
        f = att.wrench.force
        f.x, f.y = a.tau_attained[0], a.tau_attained[1]
        att.wrench.torque.z = a.tau_attained[2]
        self.pub_att.publish(att)
        self.counts["allocations"] += 1
        if True in a.saturated:
            for i, s in enumerate(a.saturated):
                self.saturated[i] += int(s)
        r0, r1, r2 = self.last_residual = a.residual
        self.max_residual = max(self.max_residual, math.sqrt(r0 * r0 + r1 * r1 + r2 * r2))

    def _diagnostics(self):
        n = max(self.counts["allocations"], 1)
        c = self.core.config
        vals = {"method": c.method, "saturation": c.saturation, "failed": list(c.failed),
                "failed_by_parameter": list(self.params.config.failed),
                "failed_reported": list(self.reported_failed),
                "residual_last": list(self.last_residual), "residual_max": self.max_residual}
        for i, name in enumerate(NAMES):
            vals[f"saturated_share.{i + 1}.{name}"] = self.saturated[i] / n
        vals.update(self.counts)
        vals["parameter_rejections"] = self.params.rejections
        if self.params.last_rejection:
            vals["last_rejection"] = self.params.last_rejection
        if self.last_refusal:
            vals["last_refusal"] = self.last_refusal
        level, message = dg.OK, f"{c.method}"
        if c.failed:
            level, message = dg.WARN, f"{c.method}, thrusters {list(c.failed)} out"
        if self.counts["refused_future"] or self.counts["refused_nonfinite"]:
            level = dg.WARN
            message += f"; {self.counts['refused_future'] + self.counts['refused_nonfinite']} " \
                       "forces refused"
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(), dg.status(
            "csad/allocator", level, message, vals)))


def main(argv=None):
    return run_node(AllocatorNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
