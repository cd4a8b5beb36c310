"""``ros2 run csad_metrics metrics``: live IAE / IAEW / IADC of the 4-corner test.

Subscribes ``state/estimate``, ``guidance/target``, ``control/tau`` and, when enabled,
``state/truth`` and ``guidance/reference``; joins them by stamp (csad_metrics.join) and
publishes ``metrics`` (std_msgs/Float64MultiArray, labels e, iae, iaew, iadc, energy, leg in
``layout.dim[0].label``). With ``node.thrusters`` (CSAD's six thrusters) it also subscribes the
allocator's ``thrusters/command`` (sensor_msgs/JointState, stamped with the force it answers),
joins it by stamp like the rest, and adds the per-thruster thrust and azimuth IADC and shaft
energy (csad_metrics.core; ours, not the thesis') to the topic (labels
csad_metrics.core.THRUSTER_LABELS after the six above) and to ``summary.json``
(``metrics.thrusters``). When the test completes (or ``max_time_s`` passes) it writes
``summary.json`` and ``metrics.csv`` into ``run_dir`` and publishes ``metrics/complete``.
A message stamped further ahead of the node's clock than ``node.max_future_s``
(csad_common.stamps; in lockstep the clock is the plant's ``/clock``) is refused, counted per
stream and reported at WARN on ``/diagnostics``; so is a ``thrusters/command`` that is not six
finite thrusts and azimuths.
"""
from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from csad_common import diagnostics as dg
from csad_common import fastsub
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, LATCHED
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, s_to_ns
from csad_model.config import param
from csad_model.timebase import join_ns
from csad_thrusters.msgs import command_from_msg

from .config import MetricsConfig
from .join import MetricsJoin, RowSpool

#: This many samples waiting with none complete is reported (2 s of a 100 Hz graph): an input
#: the join expects is not coming.
STUCK_SAMPLES = 200


@dataclass(frozen=True)
class MetricsNodeConfig:
    truth: bool = param(False, "also compute the metrics against the true pose (state/truth)")
    reference: bool = param(False, "also against the governed reference (guidance/reference)")
    max_future_s: float = param(DEFAULT_MAX_FUTURE_S, "a message stamped further ahead of the "
                                "node's clock than this is refused and counted (s)",
                                lo=0.0, hi=60.0)
    thrusters: bool = param(False, "also join the allocator's per-thruster command "
                            "(thrusters/command) and report per-thruster IADC and shaft energy "
                            "(set when the plant has six thrusters)")


class MetricsNode(Node):
    def __init__(self, **kwargs):
        super().__init__("metrics", **kwargs)
        self.params = ConfigParameters(self, MetricsConfig)
        self.node_params = ConfigParameters(self, MetricsNodeConfig, prefix="node.")
        npc = self.node_params.config
        self.join = MetricsJoin(expect_truth=npc.truth, expect_reference=npc.reference,
                                expect_thrusters=npc.thrusters,
                                max_future_ns=s_to_ns(npc.max_future_s),
                                propeller=self.params.config.propeller,
                                rows=RowSpool())     # flat memory over any length of run
        self._warned = 0
        self.pub = self.create_publisher(Float64MultiArray, "metrics", DATA)
        self.pub_done = self.create_publisher(Bool, "metrics/complete", LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        # raw: the callbacks take the CDR bytes and decode them (csad_common.fastsub); a
        # message that cannot be decoded is refused and counted (refused_invalid)
        required = [
            self.create_subscription(Odometry, "state/estimate", self._on_est, DATA, raw=True),
            self.create_subscription(MultiDOFJointTrajectory, "guidance/target", self._on_tgt,
                                     DATA, raw=True),
            self.create_subscription(WrenchStamped, "control/tau", self._on_tau, DATA,
                                     raw=True)]
        if npc.truth:
            required.append(self.create_subscription(Odometry, "state/truth", self._on_truth,
                                                     DATA, raw=True))
        if npc.reference:
            required.append(self.create_subscription(MultiDOFJointTrajectory,
                                                     "guidance/reference", self._on_ref, DATA,
                                                     raw=True))
        if npc.thrusters:
            required.append(self.create_subscription(JointState, "thrusters/command",
                                                     self._on_thrusters, DATA, raw=True))
        self.ready = ReadyAnnouncer(self, required)
        self.finished = False
        self.summary = None
        self.n = 0
        self.create_timer(1.0, self._diagnostics)

    def _after(self, processed):
        if not processed or self.finished:
            return
        self.n += len(processed)
        if self.n % self.params.config.publish_every < len(processed):
            self._publish()
        # elapsed test time (stamps are absolute wall time in real-time mode)
        t = self.join.rows[-1][0] - self.join.rows[0][0] if self.join.rows else 0.0
        if self.join.done or t >= self.params.config.max_time_s:
            self._finish()

    def _publish(self):
        # pre-serialized: a Float64MultiArray, one dimension labelled with the labels
        self.pub.publish(fastsub.multiarray_cdr(self.join.target.labels(),
                                                self.join.target.vector(self.join.leg)))

    def _while_up(self, publish, what: str):
        """``publish()`` unless the context is shutting down: a launcher that saw summary.json
        (written last) may already be stopping the graph, and a publish after the context's
        shutdown raises; the run's files are complete either way, so that is no failure."""
        try:
            publish()
        except Exception:  # noqa: BLE001 - re-raised unless the context is shutting down
            if self.context.ok():
                raise
            self.get_logger().info(f"shut down before {what} could be published")

    def _finish(self):
        self.finished = True
        self._while_up(self._publish, "the final metrics")
        run_dir = self.params.config.run_dir
        if run_dir:
            self.summary = self.join.write(run_dir)
        else:
            self.summary = self.join.summary()
        tot = self.summary["metrics"]["total"]
        self.get_logger().info(
            f"test {'complete' if self.join.done else 'stopped (time limit)'}: IAE "
            f"{tot['iae']:.2f}, IAEW {tot['iaew']:.2f}, IADC {tot['iadc']:.2f}")
        th = self.summary["metrics"].get("thrusters")
        if th is not None:
            d = th["total"]
            self.get_logger().info(
                f"per thruster: thrust IADC {d['thrust_iadc_n_total']:.2f} N, azimuth IADC "
                f"{d['azimuth_iadc_rad_total']:.2f} rad, shaft energy "
                f"{d['shaft_energy_j_total']:.2f} J")
        self._while_up(lambda: self.pub_done.publish(Bool(data=True)), "the completion flag")

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _checked(self, processed):
        n = self.join.refused_future_total + self.join.refused_invalid_total
        if n != self._warned and n in (1, 10, 100, 1000, 10000):
            self.get_logger().warning(f"refused: {self.join.last_refusal} ({n} so far)")
        self._warned = n
        self._after(processed)

    def _decoded(self, decode, m, stream: str):
        """``decode(m)`` (csad_common.fastsub), or None: refused and counted."""
        try:
            return decode(m)
        except fastsub.CdrError as exc:
            self.join.refuse_invalid(stream, f"undecodable: {exc}")
            self._checked([])
            return None

    def _target(self, m, stream: str):
        """(stamp ns, target_state) of a target or reference, or None: refused, counted."""
        f = self._decoded(fastsub.trajectory, m, stream)
        if f is None:
            return None
        try:
            return join_ns(f.sec, f.nanosec), fastsub.target_state(f)
        except IndexError:
            self.join.refuse_invalid(stream, "no point or no transform")
            self._checked([])
            return None

    def _on_est(self, m):
        f = self._decoded(fastsub.odometry, m, "estimate")
        if f is None:
            return
        eta, nu, _ = fastsub.odom_state(f)
        self._checked(self.join.add_estimate(join_ns(f.sec, f.nanosec), eta, nu,
                                             now_ns=self._now()))

    def _on_tgt(self, m):
        got = self._target(m, "target")
        if got is None:
            return
        ns, (eta, _d, _dd, leg, done) = got
        self._checked(self.join.add_target(ns, eta, leg, done, now_ns=self._now()))

    def _on_tau(self, m):
        w = self._decoded(fastsub.wrench_stamped, m, "tau")
        if w is None:
            return
        self._checked(self.join.add_tau(join_ns(w.sec, w.nanosec),
                                        (w.force[0], w.force[1], w.torque[2]),
                                        now_ns=self._now()))

    def _on_truth(self, m):
        f = self._decoded(fastsub.odometry, m, "truth")
        if f is None:
            return
        eta, nu, _ = fastsub.odom_state(f)
        self._checked(self.join.add_truth(join_ns(f.sec, f.nanosec), eta, nu,
                                          now_ns=self._now()))

    def _on_ref(self, m):
        got = self._target(m, "reference")
        if got is None:
            return
        ns, (eta, _d, _dd, _l, _done) = got
        self._checked(self.join.add_reference(ns, eta, now_ns=self._now()))

    def _on_thrusters(self, m):
        f = self._decoded(fastsub.joint_state, m, "thrusters")
        if f is None:
            return
        try:
            thrust, alpha = command_from_msg(f)   # reads .name, .position, .effort
        except ValueError as exc:
            self.join.refuse_invalid("thrusters", str(exc))
            self._checked([])
            return
        self._checked(self.join.add_thrusters(join_ns(f.sec, f.nanosec), thrust, alpha,
                                              now_ns=self._now()))

    def _diagnostics(self):
        t = self.join.target.total
        j = self.join
        vals = {"samples": j.target.samples, "leg": j.leg, "iae": t.iae,
                "iaew": t.iaew, "iadc": t.iadc, "unanswered": j.dropped,
                "refused_future": j.refused_future_total, "complete": self.finished}
        for stream, n in sorted(j.refused_future.items()):
            vals[f"refused_future_{stream}"] = n
        th = j.target.thrusters
        if th is not None:
            d = th.as_dict()
            vals.update({"thrust_iadc_n": d["thrust_iadc_n_total"],
                         "azimuth_iadc_rad": d["azimuth_iadc_rad_total"],
                         "shaft_energy_j": d["shaft_energy_j_total"]})
        if j.expect_thrusters or j.refused_invalid:
            vals["refused_invalid"] = j.refused_invalid_total
        text = "complete" if self.finished else "recording"
        level = dg.OK
        if j.refused_future_total:
            level = dg.WARN
            text += (f"; {j.refused_future_total} messages stamped ahead of the clock refused: "
                     f"{j.last_refusal}")
        if j.refused_invalid_total:
            level = dg.WARN
            text += f"; {j.refused_invalid_total} invalid messages refused: {j.last_refusal}"
        waiting = len(j.pending)
        if not self.finished and waiting >= STUCK_SAMPLES:
            # samples arrive but none completes: an input the join expects never comes (e.g.
            # node.thrusters on without an allocator): say so instead of "recording"
            level = dg.WARN
            missing = ", ".join(j.missing()) or "?"
            text += (f"; {waiting} samples waiting, none complete: no {missing} "
                     "(is its publisher running, and is the node's configuration right?)")
            vals["waiting"] = waiting
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(), dg.status(
            "csad/metrics", level, text, vals)))


def main(argv=None):
    return run_node(MetricsNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
