"""``ros2 run csad_control controller``: estimate + target in, applied force out.

Subscribes ``state/estimate`` and ``guidance/target``; answers every estimate exactly once with
``control/tau`` (after actuator handling), ``control/tau_desired`` and, with the governor,
``guidance/reference``, all with the estimate's stamp. In lockstep (``use_sim_time``) the answer
waits for the target with the same stamp (the twin's pairing). In real time guidance is off the
critical path (:func:`pick_target`): an estimate is answered on arrival with the newest target
stamped at or before it and at most ``node.max_target_age_s`` older (its own, when it came
first; else usually the previous sample's, ``answers_older_target``); with none that fresh it
waits for its own target as in lockstep (``target_waits``, WARN in the report after it; the
start, before the first target, is not counted). An estimate that never gets its answer is
counted ``estimates_dropped`` (WARN in the report after it, with the reason of the last one):
a waiting estimate deleted when a newer one is answered first (its target came late or never,
or a newer pair went first), or the oldest of more than ``node.max_pending`` waiting ones; a
target pushed out of a full pending queue before any estimate used it is counted
``targets_dropped`` (WARN likewise). ``law`` and ``handling`` (and every gain) can
be changed while it runs through the standard parameter services; the switch is bumpless and an
unknown name is refused with a reason (by the parameter's choices, the one place they are
checked).

Attained force (issue 17): ``control/tau_attained`` (WrenchStamped, the allocator's answer to
``control/tau`` with the same stamp) is passed to the core (``Controller.set_attained``); with
``attained.source: topic`` the adaptive laws and the MRS integrate it instead of the applied
force. In lockstep (``use_sim_time``) an answer waits for the attained force of the previous
tick, at most ``node.attained_wait_s`` of wall time, so that the DDS run computes what the twin
computes; in real time it does not wait (a late one is counted by the core as
``attained_missing`` and the applied force is used).

Safety: the incoming Odometry is decoded once into the estimate's named state
(:func:`estimate_state`: pose variance >= ``csad_common.msgs.LOST_VARIANCE`` is LOST, the wire
contract); the core's ``command`` turns a lost estimate or a refused input into a safe step (the
force ramps to zero) and keeps the reason, reported on /diagnostics at ERROR. An estimate older
than ``node.max_estimate_age_s`` (checked on the node's clock) does the same from the watchdog,
in real time (on simulated time only with ``node.watchdog_in_sim``: in lockstep a drop-out
answers nothing, the plant holds the thrust and the twin does the same).
Non-finite inputs are refused and counted. Stamps follow the one policy of
``csad_common.stamps``: an estimate or target stamped more than ``node.max_future_s`` ahead of
the node's clock is refused and counted (``refused_future``, WARN) and never becomes the latest
answered stamp; the watchdog counts an estimate ahead of the clock (a negative age) as stale.
An applied force above ``actuator_limit`` (what the thrusters give) is reported at WARN with
the peak and the share of ticks.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory

from csad_common import diagnostics as dg
from csad_common import fastsub
from csad_common import stamps
from csad_common.msgs import LOST_VARIANCE, finite, wrench_msg
from csad_common.params import ConfigParameters
from csad_common.qos import DATA, DIAG, REALTIME_INPUT
from csad_common.ready import ReadyAnnouncer
from csad_common.spin import run as run_node
from csad_model.config import param
from csad_model.timebase import join_ns, split_ns

from .config import ControlConfig
from .core import Controller, ControllerError, EstimateState, Target


@dataclass(frozen=True)
class ControllerNodeConfig:
    max_estimate_age_s: float = param(0.5, "an estimate older than this makes the force ramp to "
                                      "zero (s)", lo=0.01, hi=60.0)
    watchdog_period_s: float = param(0.05, "period of the staleness check (s)", lo=0.001,
                                     hi=10.0)
    watchdog_in_sim: bool = param(False, "run the staleness check on simulated time too (in "
                                  "lockstep a drop-out answers nothing and the plant holds the "
                                  "thrust, as the offline twin does; a safe step published by "
                                  "the watchdog would be taken as the sample's answer)")
    diagnostics_period_s: float = param(1.0, "period of /diagnostics (s)", lo=0.01, hi=60.0)
    max_pending: int = param(200, "estimates or targets kept while waiting for their pair",
                             lo=1, hi=100000)
    max_future_s: float = param(stamps.DEFAULT_MAX_FUTURE_S, "a stamp more than this ahead of "
                                "the node's clock is refused (s; csad_common.stamps)", lo=0.0,
                                hi=10.0)
    max_target_age_s: float = param(0.05, "real time: the oldest target (s before the "
                                    "estimate's stamp) an estimate is answered with when its "
                                    "own has not arrived; none that fresh: the estimate waits "
                                    "for its own (counted, target_waits). 0 = always its own. "
                                    "Lockstep always pairs the same stamp", lo=0.0, hi=1.0)
    attained_wait_s: float = param(1.0, "lockstep with attained.source topic: longest wait "
                                   "(wall time, s) for the attained force of the previous tick "
                                   "before answering with the applied one", lo=0.001, hi=60.0)


class Estimate(NamedTuple):
    """One decoded estimate: the pose and velocity and the estimator's named state."""

    eta_ned: tuple
    nu_body: tuple
    state: EstimateState


def pick_target(target_stamps, estimate_ns: int, max_age_ns: int) -> int | None:
    """The stamp of the target a real-time estimate stamped ``estimate_ns`` is answered with:
    the newest of ``target_stamps`` not after the estimate and at most ``max_age_ns`` before
    it; None when there is none."""
    best = None
    for t in target_stamps:
        if t <= estimate_ns and estimate_ns - t <= max_age_ns and (best is None or t > best):
            best = t
    return best


def estimate_state(pose_variance: float) -> EstimateState:
    """The wire contract (docs/CONTRACT.md): a pose variance >= LOST_VARIANCE means lost."""
    return EstimateState.LOST if pose_variance >= LOST_VARIANCE else EstimateState.TRACKED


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
        self.lockstep = bool(self.get_parameter("use_sim_time").value)
        qos_in = DATA if self.lockstep else REALTIME_INPUT
        # raw: the callbacks take the CDR bytes and decode them (csad_common.fastsub)
        self.sub_est = self.create_subscription(Odometry, "state/estimate", self._on_estimate,
                                                qos_in, raw=True)
        self.sub_tgt = self.create_subscription(MultiDOFJointTrajectory, "guidance/target",
                                                self._on_target, qos_in, raw=True)
        self.sub_att = self.create_subscription(WrenchStamped, "control/tau_attained",
                                                self._on_attained, qos_in, raw=True)
        # the attained force too when the laws integrate it: its first answers must not be lost
        # to a link the allocator's writer has matched and this reader not yet
        self.ready = ReadyAnnouncer(self, [self.sub_est, self.sub_tgt] + (
            [self.sub_att] if self.params.config.attained.source == "topic" else []))
        self.estimates: OrderedDict[int, Estimate] = OrderedDict()
        self.targets: OrderedDict[int, Target] = OrderedDict()
        self.last_eta = self.last_nu = None
        self.last_est_ns: int | None = None
        self.answered_ns = -1
        self.targets_seen = False
        self.held_ns: int | None = None           # a pair waiting for the attained force
        self._node_counts = {"answers": 0, "refused_nonfinite": 0, "refused_old": 0,
                             "refused_future": 0, "attained_timeouts": 0,
                             "refused_undecodable": 0, "answers_older_target": 0,
                             "target_waits": 0, "estimates_dropped": 0, "targets_dropped": 0}
        self._target_waits_reported = 0
        self._dropped_reported = (0, 0)           # estimates_dropped, targets_dropped
        self.last_drop = ""
        self.target_used_ns: int | None = None    # the target the last answer used
        self.target_age_max_s = 0.0               # real time: the oldest target answered with
        self._undecodable_reported = 0
        self.last_undecodable = ""
        self._future_reported = 0
        self.last_future = ""
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._wait_timer = None
        if not self.lockstep or self.node_params.config.watchdog_in_sim:
            self.create_timer(self.node_params.config.watchdog_period_s, self._on_watchdog)
        self.create_timer(self.node_params.config.diagnostics_period_s, self._diagnostics)
        c = self.params.config
        self.get_logger().info(f"controller ready: {c.law} with {c.handling}, model {c.vessel}, "
                               f"attained force from {c.attained.source}")

    @property
    def counts(self) -> dict:
        """The node's counters and the core's (safe_steps, lost, law_errors), one dict."""
        c = self.core
        return {**self._node_counts, "safe_steps": c.safe_steps, "lost": c.lost,
                "law_errors": c.law_errors}

    @property
    def safe_reason(self) -> str:
        return self.core.safe_reason

    def _on_change(self, new, old):
        try:
            self.core.reconfigure(new, self.last_eta, self.last_nu)
        except ControllerError as exc:
            raise ValueError(str(exc)) from None
        self.get_logger().info(f"now {new.law} with {new.handling}")

    # ------------------------------------------------------------------ inputs
    def _undecodable(self, what: str, exc) -> None:
        self._node_counts["refused_undecodable"] += 1
        self.last_undecodable = f"{what}: {exc}"

    def _on_estimate(self, msg):
        try:
            f = fastsub.odometry(msg)            # CDR bytes (raw) or an Odometry
        except fastsub.CdrError as exc:
            self._undecodable("estimate", exc)
            return
        eta, nu, var = fastsub.odom_state(f)
        ns = join_ns(f.sec, f.nanosec)
        if not finite(eta, nu):
            self._node_counts["refused_nonfinite"] += 1
            return
        if self._from_future(ns):
            return
        if ns <= self.answered_ns:
            self._node_counts["refused_old"] += 1
            return
        self.estimates[ns] = Estimate(eta, nu, estimate_state(var))
        self._trim(self.estimates, "estimates")
        self._try(ns)

    def _on_target(self, msg):
        try:
            f = fastsub.trajectory(msg)
        except fastsub.CdrError as exc:
            self._undecodable("target", exc)
            return
        try:
            eta, deta, ddeta, _leg, _done = fastsub.target_state(f)
        except (IndexError, AttributeError):
            self._node_counts["refused_nonfinite"] += 1
            return
        if not finite(eta, deta, ddeta):
            self._node_counts["refused_nonfinite"] += 1
            return
        ns = join_ns(f.sec, f.nanosec)
        if self._from_future(ns):
            return
        self.targets[ns] = Target(eta, deta, ddeta)
        self.targets_seen = True
        self._trim(self.targets, "targets")
        if ns in self.estimates:
            self._try(ns)

    def _on_attained(self, msg):
        try:
            w = fastsub.wrench_stamped(msg)
        except fastsub.CdrError as exc:
            self._undecodable("attained force", exc)
            return
        tau = (w.force[0], w.force[1], w.torque[2])
        if not finite(tau):
            self._node_counts["refused_nonfinite"] += 1
            return
        self.core.set_attained(tau, stamps.ns_to_s(join_ns(w.sec, w.nanosec)))
        if self.held_ns is not None and not self.core.attained_pending():
            self._release()

    def _from_future(self, ns: int) -> bool:
        """Refuse (and count) a stamp too far ahead of the node's clock."""
        now = self.get_clock().now().nanoseconds
        tol = stamps.s_to_ns(self.node_params.config.max_future_s)
        if stamps.check_stamp(ns, now, max_future_ns=tol) == stamps.FUTURE:
            self._node_counts["refused_future"] += 1
            self.last_future = (f"stamp {stamps.ns_to_s(ns - now):.3f} s ahead of the clock "
                                "refused")
            return True
        return False

    def _trim(self, d, what: str):
        """Keep at most node.max_pending entries of ``d``; count each one dropped unused (an
        estimate is never answered then; a target that answered one is not counted)."""
        limit = self.node_params.config.max_pending
        while len(d) > limit:
            ns, _ = d.popitem(last=False)
            if what == "targets" and ns == self.target_used_ns:
                continue
            self._node_counts[f"{what}_dropped"] += 1
            self.last_drop = (f"{what[:-1]} stamped {stamps.ns_to_s(ns):.3f} s dropped "
                              f"unused: more than node.max_pending ({limit}) waiting")

    # ------------------------------------------------------------------ the answer
    def _target_for(self, ns) -> int | None:
        """The target stamp the estimate ``ns`` is answered with (None: it waits)."""
        if ns in self.targets:
            return ns
        if self.lockstep:
            return None
        return pick_target(self.targets, ns,
                           stamps.s_to_ns(self.node_params.config.max_target_age_s))

    def _try(self, ns):
        if ns not in self.estimates:
            return
        if self._target_for(ns) is None:
            # (only an estimate's arrival gets here: a target's arrival pairs exactly)
            if not self.lockstep and self.targets_seen:
                self._node_counts["target_waits"] += 1
            return
        if self.held_ns is not None:
            if ns <= self.held_ns:
                return
            self._release()                       # a newer pair: the held one goes first
        if self.lockstep and self.core.attained_pending():
            self.held_ns = ns                     # wait for the previous tick's attained force
            self._wait_timer = self.create_timer(self.node_params.config.attained_wait_s,
                                                 self._on_attained_timeout, clock=self._wall)
            return
        self._answer(ns)

    def _release(self):
        ns, self.held_ns = self.held_ns, None
        if self._wait_timer is not None:
            self.destroy_timer(self._wait_timer)
            self._wait_timer = None
        if ns in self.estimates and self._target_for(ns) is not None:
            self._answer(ns)

    def _on_attained_timeout(self):
        if self.held_ns is not None:
            self._node_counts["attained_timeouts"] += 1
            self._release()

    def _answer(self, ns):
        tgt_ns = self._target_for(ns)
        est = self.estimates.pop(ns)
        if self.lockstep:
            target = self.targets.pop(tgt_ns)
        else:
            # real time: the target stays, it may answer the next estimate too
            target = self.targets[tgt_ns]
            if tgt_ns != ns:
                self._node_counts["answers_older_target"] += 1
                self.target_age_max_s = max(self.target_age_max_s,
                                            stamps.ns_to_s(ns - tgt_ns))
        dropped = [k for k in self.estimates if k < ns]
        for old in dropped:                       # never answered now: counted
            del self.estimates[old]
        if dropped:
            self._node_counts["estimates_dropped"] += len(dropped)
            self.last_drop = (f"estimate stamped {stamps.ns_to_s(max(dropped)):.3f} s "
                              f"dropped unanswered: the newer one of {stamps.ns_to_s(ns):.3f} s "
                              "was answered first")
        self.target_used_ns = tgt_ns
        for old in [k for k in self.targets if k < tgt_ns]:
            del self.targets[old]
        sec, nsec = split_ns(ns)
        self.last_eta, self.last_nu, self.last_est_ns = est.eta_ned, est.nu_body, ns
        out = self.core.command(stamps.ns_to_s(ns), est.eta_ned, est.nu_body, target,
                                estimate=est.state)
        self.answered_ns = ns
        self._node_counts["answers"] += 1
        # pre-serialized (csad_common.fastsub: the bytes of msgs.wrench_msg / target_msg)
        self.pub_tau.publish(fastsub.wrench_cdr(out.tau_applied, sec, nsec))
        self.pub_taud.publish(fastsub.wrench_cdr(out.tau_desired, sec, nsec))
        if out.reference is not None:
            self.pub_ref.publish(fastsub.target_cdr(out.reference, (0.0, 0.0, 0.0),
                                                    (0.0, 0.0, 0.0), sec, nsec, "reference"))

    def _on_watchdog(self):
        now = self.get_clock().now()
        if self.last_est_ns is None or now.nanoseconds <= 0:
            return                                # no estimate yet, or the clock is unknown
        tol = stamps.s_to_ns(self.node_params.config.max_future_s)
        age = stamps.age_s(now.nanoseconds, self.last_est_ns, max_future_ns=tol)
        if age > self.node_params.config.max_estimate_age_s:
            if age == float("inf"):
                reason = (f"last estimate stamped "
                          f"{stamps.ns_to_s(self.last_est_ns - now.nanoseconds):.2f} s ahead "
                          "of the clock: stale")
            else:
                reason = f"estimate is {age:.2f} s old"
            out = self.core.safe_step(stamps.ns_to_s(now.nanoseconds), reason)
            self.pub_tau.publish(wrench_msg(out.tau_applied, now.to_msg()))

    def _diagnostics(self):
        d = self.core.diagnostics()
        d.update(self.counts)
        d["parameter_rejections"] = self.params.rejections
        if self.params.last_rejection:
            d["last_rejection"] = self.params.last_rejection
        reason = self.core.safe_reason
        level = dg.ERROR if reason else dg.OK
        bounds = (d.get("w_hat_at_bound") or d.get("theta_at_bound")
                  or d.get("phi_hat_at_bound"))
        notes = []
        if bounds:
            notes.append("adaptive estimate at its bound")
        demand = self.core.take_demand()
        lim = self.core.config.actuator_limit
        peak = demand.peak
        if demand.ticks_over:
            notes.append(f"applied force above the actuator limit in {demand.ticks_over} of "
                         f"{demand.ticks} ticks: peak [{peak[0]:.2f}, {peak[1]:.2f}, "
                         f"{peak[2]:.2f}] against [{lim[0]:.2f}, {lim[1]:.2f}, {lim[2]:.2f}] "
                         "(N, N, N m)")
        d["demand_peak"] = peak
        if d.get("attained_missing"):
            notes.append(f"attained force missing for {d['attained_missing']} tick(s): the "
                         "applied force was integrated instead")
        fut = self._node_counts["refused_future"] - self._future_reported
        self._future_reported = self._node_counts["refused_future"]
        if fut:
            notes.append(f"{fut} stamp(s) ahead of the clock refused ({self.last_future})")
        bad = self._node_counts["refused_undecodable"] - self._undecodable_reported
        self._undecodable_reported = self._node_counts["refused_undecodable"]
        if bad:
            notes.append(f"{bad} undecodable message(s) refused ({self.last_undecodable})")
        waits = self._node_counts["target_waits"] - self._target_waits_reported
        self._target_waits_reported = self._node_counts["target_waits"]
        if waits:
            notes.append(f"{waits} estimate(s) found no target within node.max_target_age_s "
                         f"({self.node_params.config.max_target_age_s:g} s): each waited for "
                         "its own")
        dropped = (self._node_counts["estimates_dropped"], self._node_counts["targets_dropped"])
        new_est, new_tgt = (a - b for a, b in zip(dropped, self._dropped_reported))
        self._dropped_reported = dropped
        what = ([f"{new_est} estimate(s) unanswered"] if new_est else []) + \
            ([f"{new_tgt} target(s) unused"] if new_tgt else [])
        if what:
            notes.append(f"dropped {' and '.join(what)} (last: {self.last_drop})")
        d["target_age_max_ms"] = round(1e3 * self.target_age_max_s, 3)
        if notes and level == dg.OK:
            level = dg.WARN
        msg = "; ".join([reason or f"{d['law']} with {d['handling']}"] + notes)
        self.pub_diag.publish(dg.array(self.get_clock().now().to_msg(),
                                       dg.status("csad/controller", level, msg, d)))


def main(argv=None):
    return run_node(ControllerNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
