"""``ros2 run csad_plant plant``: the noisy CSAD plant on the graph.

Publishes ``/clock`` (lockstep), ``qualisys/pose``, ``state/truth``, ``sim/measurement`` (the
thesis' noisy pose and velocity, when enabled), ``/diagnostics``; subscribes ``control/tau``;
service ``~/reset`` (std_srvs/Trigger).

With CSAD's six thrusters (``thrusters.model: six``, csad_thrusters) it takes
``thrusters/command`` (sensor_msgs/JointState stamped with the force it answers: position =
azimuth, effort = thrust per thruster; the allocator node publishes it) instead of
``control/tau``, in the same handshake, and publishes ``state/thrusters`` (JointState stamped
t_k: azimuth, shaft speed in rad/s, effective thrust) and a ``csad/thrusters`` status on
``/diagnostics`` (``failed``: the thrusters an allocator should leave out) when a thruster
failure starts or ends, before the sample's pose, and with every health report.

Lockstep handshake (docs/LOCKSTEP.md): for sample k the plant publishes ``/clock`` = t_k, then
the truth and the measurement stamped t_k, then spins until a ``control/tau`` stamped exactly t_k
arrives (the answer to that measurement) or ``lockstep_timeout_s`` of wall time passes (a
diagnostic error, the thrust is held). In a drop-out (no measurement) it waits for nothing and
holds the thrust. Then it integrates to t_{k+1}. Every message carries the stamp of the sample it
answers, so a run is reproducible and runs as fast as the graph answers.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import Trigger
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import JointState

from csad_common import diagnostics as dg
from csad_common.msgs import (BODY, finite, ns_to_stamp, odom_msg, pose_msg, stamp_to_ns,
                              wrench_to_tau)
from csad_common.params import ConfigParameters
from csad_common.qos import CLOCK, DATA, DIAG, LATCHED, REALTIME_INPUT
from csad_common.ready import (RECORDER_SKIP, RECORDER_TOPICS, ReadyListener, links_matched,
                               parse_recorder_topics)
from csad_common.spin import run as run_node
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, FUTURE, check_stamp
from csad_common.stats import RollingStats
from csad_model.config import param

from csad_thrusters.dynamics import status_values as thruster_status_values
from csad_thrusters.msgs import command_from_msg, state_msg

from .config import PlantConfig
from .core import Plant


@dataclass(frozen=True)
class PlantNodeConfig:
    mode: str = param("lockstep", "lockstep (simulated time, waits for the graph) or realtime "
                      "(wall clock)", choices=("lockstep", "realtime"))
    lockstep_timeout_s: float = param(2.0, "wall time to wait for the answer to a sample (s)",
                                      lo=0.001, hi=600.0)
    lockstep_wait: str = param("on_pose", "wait for an answer to every sample with a "
                               "measurement (on_pose) or to every sample (every_step, when the "
                               "truth is the feedback)", choices=("on_pose", "every_step"))
    startup_timeout_s: float = param(30.0, "wait this long for a control/tau publisher before "
                                     "starting (s)", lo=0.0, hi=600.0)
    run_time_s: float = param(0.0, "stop after this much simulated time; 0 = run until shut "
                              "down (s)", lo=0.0, hi=1e7)
    diagnostics_period_s: float = param(1.0, "period of the health status (s, simulated)",
                                        lo=0.01, hi=60.0)
    wait_ready: str = param("", "before step 0, wait for these nodes (comma-separated names) "
                            "to announce on /csad/ready that their inputs are connected; empty "
                            "= every announcer discovered")
    max_future_s: float = param(DEFAULT_MAX_FUTURE_S, "a control/tau stamped further ahead "
                                "of the plant's clock than this is refused and counted (s; "
                                "csad_common.stamps); in lockstep the plant's clock is the "
                                "sample time", lo=0.0, hi=60.0)
    max_recorder_lag_s: float = param(2.0, "in lockstep, wait while a recorder "
                                      "(/recorder/progress) is further behind than this (s, "
                                      "simulated); 0 = never wait", lo=0.0, hi=3600.0)


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        self.params = ConfigParameters(self, PlantConfig, on_change=self._on_change,
                                       read_only=("dynamics.rate_hz",))
        self.node_params = ConfigParameters(self, PlantNodeConfig, prefix="node.")
        self.plant = Plant(self.params.config)
        self.ns = self.plant.dt_ns
        self.lockstep = self.node_params.config.mode == "lockstep"
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK) if self.lockstep else None
        self.pub_pose = self.create_publisher(PoseStamped, "qualisys/pose", DATA)
        self.pub_truth = self.create_publisher(Odometry, "state/truth", DATA)
        self.pub_meas = self.create_publisher(Odometry, "sim/measurement", DATA)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        self.six = self.plant.six
        # lockstep: deep reliable queues; real time: best effort, small depth (see qos.py)
        qos_in = DATA if self.lockstep else REALTIME_INPUT
        if self.six:
            self.cmd_topic = "thrusters/command"
            self.sub_tau = self.create_subscription(JointState, self.cmd_topic,
                                                    self._on_thrusters, qos_in)
            self.pub_thr = self.create_publisher(JointState, "state/thrusters", DATA)
        else:
            self.cmd_topic = "control/tau"
            self.sub_tau = self.create_subscription(WrenchStamped, self.cmd_topic, self._on_tau,
                                                    qos_in)
        self.srv_reset = self.create_service(Trigger, "~/reset", self._on_reset)
        self.recorder_ns = None
        self.sub_rec = self.create_subscription(Clock, "/recorder/progress",
                                                self._on_recorder, 10)
        self.recorder_topics = None
        self.recorder_failed: set[str] = set()
        self.sub_rec_topics = self.create_subscription(String, RECORDER_TOPICS,
                                                       self._on_recorder_topics, LATCHED)
        self.ready = ReadyListener(self)
        self.latency = RollingStats()       # realtime: sample published -> its force applied
        self.period = RollingStats()        # realtime: interval between loop ticks
        self._t_tick: float | None = None
        self.awaited_ns: int | None = None
        self.answered = False
        self.counts = {"samples": 0, "answers": 0, "late_answers": 0, "timeouts": 0,
                       "refused_nonfinite": 0, "refused_frame": 0, "refused_future": 0,
                       "faults": 0, "recorder_waits": 0}
        self.stopped = False          # the state diverged: nothing more is published
        self.last_refusal = ""
        self._next_diag_ns = 0
        self._t_wall0 = time.perf_counter()
        self._reset_requested = False
        self.timer = None
        if not self.lockstep:
            self._t0_ns = self.get_clock().now().nanoseconds
            self.timer = self.create_timer(self.plant.dt, self._realtime_step)
        self.get_logger().info(
            f"plant ready: {self.node_params.config.mode}, {1.0 / self.plant.dt:.0f} Hz, vessel "
            f"{self.params.config.dynamics.vessel}, capture "
            f"{self.params.config.mocap.capture_rate_hz:g} Hz, seed {self.params.config.seed}")

    # ------------------------------------------------------------------ inputs
    def _on_change(self, new, old):
        if new.dynamics.rate_hz != old.dynamics.rate_hz:
            raise ValueError("dynamics.rate_hz cannot change while running")

    def _on_tau(self, msg: WrenchStamped):
        tau = wrench_to_tau(msg)
        if not finite(tau):
            self.counts["refused_nonfinite"] += 1
            self.last_refusal = f"non-finite thrust {tau}"
            return
        if msg.header.frame_id not in (BODY, ""):
            self.counts["refused_frame"] += 1
            self.last_refusal = f"thrust in frame '{msg.header.frame_id}', expected '{BODY}'"
            return
        self._take(stamp_to_ns(msg.header.stamp), lambda: self.plant.command(tau, self.plant.t))

    def _on_thrusters(self, msg: JointState):
        try:
            thrust, alpha = command_from_msg(msg)
        except ValueError as exc:
            self.counts["refused_nonfinite"] += 1
            self.last_refusal = str(exc)
            return
        self._take(stamp_to_ns(msg.header.stamp),
                   lambda: self.plant.command_thrusters(thrust, alpha, self.plant.t))

    def _take(self, stamp: int, apply):
        """The stamp policy and the lockstep answer, for either kind of command."""
        # in lockstep the plant's clock is the sample time, known from t = 0 on (max(.., 1):
        # check_stamp treats 0 as "no clock yet")
        now_ns = max(self.plant.k * self.ns, 1) if self.lockstep else \
            self.get_clock().now().nanoseconds
        if check_stamp(stamp, now_ns,
                       max_future_ns=int(self.node_params.config.max_future_s * 1e9)) == FUTURE:
            # a command from the future would become "the newest" and mask every true one
            self.counts["refused_future"] += 1
            self.last_refusal = (f"thrust stamped {(stamp - now_ns) * 1e-9:.3f} s ahead of the "
                                 "plant's clock")
            return
        if self.lockstep:
            if self.awaited_ns is not None and stamp == self.awaited_ns and not self.answered:
                self.answered = True
                self.counts["answers"] += 1
                apply()
            elif self.awaited_ns is None or stamp != self.awaited_ns:
                # an answer to another sample: too late (or early); the thrust it carries is
                # taken only if it is the newest command we have
                self.counts["late_answers"] += 1
                if self.awaited_ns is None or stamp > self._last_cmd_ns:
                    apply()
                    self._last_cmd_ns = stamp
        else:
            apply()
            self.counts["answers"] += 1
            # from the sample the answer was computed on (its stamp) to the force applied now
            if self.counts["samples"] >= 100:
                self.latency.add((self.get_clock().now().nanoseconds - stamp) * 1e-9)

    _last_cmd_ns = -1

    def _on_recorder(self, msg):
        self.recorder_ns = stamp_to_ns(msg.clock)

    def _wait_for_recorder(self, ex, t_ns):
        lag_ns = int(self.node_params.config.max_recorder_lag_s * 1e9)
        if not lag_ns or self.recorder_ns is None:
            return
        deadline = time.monotonic() + 10.0
        while rclpy.ok() and t_ns - self.recorder_ns > lag_ns and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            self.counts["recorder_waits"] += 1

    def _on_recorder_topics(self, msg):
        self.recorder_topics, self.recorder_failed = parse_recorder_topics(msg.data)

    def _unrecorded(self):
        """Topics with a publisher that the recorder records but has not subscribed yet."""
        out = []
        for topic, _ in self.get_topic_names_and_types():
            if topic in RECORDER_SKIP:
                continue
            if self.recorder_topics != "*" and topic not in self.recorder_topics:
                continue
            if topic in self.recorder_failed:
                continue
            if self.count_publishers(topic) == 0:
                continue
            if "recorder" not in {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}:
                out.append(topic)
        return out

    def _on_reset(self, _req, resp):
        self._reset_requested = True
        resp.success = True
        resp.message = "plant reset to the initial pose at t = 0"
        return resp

    # ------------------------------------------------------------------ outputs
    def _publish_sample(self, stamp):
        p = self.plant
        meas, started = p.measure()
        self.pub_truth.publish(odom_msg(p.eta, p.nu, stamp))
        if self.six and p.thruster_out is not None:
            out = p.thruster_out
            self.pub_thr.publish(state_msg(out.alpha_rad, out.n_rps, out.thrust_n, stamp))
            if out.started or out.ended:
                # before the pose: the allocator reconfigures before it answers this sample
                self._thruster_status(stamp)
        for f in started:
            self.counts["faults"] += 1
            self.pub_diag.publish(dg.array(stamp, dg.status(
                "csad/plant/fault", dg.WARN, f"{f.kind} injected", {
                    "type": f.kind, "start_s": f.start_s, "duration_s": f.duration_s,
                    "size_m": f.size_m, "scripted": f.scripted})))
        if meas is not None:
            pose = pose_msg(meas.eta_ned, stamp)
            if meas.quat is not None:         # a quaternion fault: the raw (bad) quaternion
                o = pose.pose.orientation
                o.x, o.y, o.z, o.w = (float(v) for v in meas.quat)
            self.pub_pose.publish(pose)
            if meas.nu_body is not None:
                self.pub_meas.publish(odom_msg(meas.eta_ned, meas.nu_body, stamp))
        self.counts["samples"] += 1
        return meas

    def _health(self, stamp, t_ns):
        if t_ns < self._next_diag_ns:
            return
        self._next_diag_ns = t_ns + int(self.node_params.config.diagnostics_period_s * 1e9)
        c = self.counts
        level, msg = dg.OK, "running"
        if c["timeouts"]:
            level, msg = dg.ERROR, f"{c['timeouts']} lockstep answers missing (timed out)"
        elif self.plant.timed_out:
            level, msg = dg.WARN, "no thrust command: thrust set to zero"
        elif c["refused_nonfinite"] or c["refused_frame"] or c["refused_future"]:
            level, msg = dg.WARN, f"commands refused: {self.last_refusal}"
        elif self.plant.clamped:
            level, msg = dg.WARN, (f"{self.plant.clamped} commands beyond the physical bound "
                                   f"{self.plant.config.thrusters.max_force} clamped")
        wall = time.perf_counter() - self._t_wall0
        if self.lockstep and t_ns and t_ns % int(10e9) < self.ns:
            self.get_logger().info(f"progress: t = {self.plant.t:.0f} s simulated, real-time "
                                   f"factor {self.plant.t / wall if wall > 0 else 0.0:.1f}x")
        vals = dict(c, clamped_max_force=self.plant.clamped, t_s=self.plant.t, rtf=self.plant.t / wall if wall > 0 else 0.0,
                    thrust_timed_out=self.plant.timed_out, thrust=self.plant.tau_thrust,
                    mode=self.node_params.config.mode)
        if not self.lockstep:
            vals.update(self.latency.summary_ms("latency"))
            vals.update(self.period.summary_ms("period"))
        self.pub_diag.publish(dg.array(stamp, dg.status("csad/plant", level, msg, vals)))
        if self.six and self.plant.thruster_out is not None:
            self._thruster_status(stamp)

    def _thruster_status(self, stamp):
        out = self.plant.thruster_out
        vals = thruster_status_values(out)
        level = dg.WARN if out.active else dg.OK
        msg = (", ".join(f"thruster {f.thruster + 1} {f.kind}" for f in out.active)
               or "all thrusters well")
        self.pub_diag.publish(dg.array(stamp, dg.status("csad/thrusters", level, msg, vals)))

    # ------------------------------------------------------------------ realtime
    def _realtime_step(self):
        now = self.get_clock().now()
        # the loop's timing: the interval between two ticks against the nominal period
        t_wall = time.monotonic()
        if self._t_tick is not None and self.counts["samples"] >= 100:   # after the first 1 s
            self.period.add(t_wall - self._t_tick)
        self._t_tick = t_wall
        if self.stopped:
            return
        stamp = now.to_msg()
        self._publish_sample(stamp)
        self._health(stamp, now.nanoseconds - self._t0_ns)
        self.plant.advance()
        self._check_diverged(stamp)

    def _check_diverged(self, stamp) -> bool:
        """The integration left the physical state: say so at ERROR, publish nothing more."""
        why = self.plant.diverged
        if why is None or self.stopped:
            return self.stopped
        self.stopped = True
        if self.timer is not None:
            self.timer.cancel()
        msg = f"plant state diverged {why}; stopped publishing (last good state kept)"
        self.get_logger().error(msg)
        self.pub_diag.publish(dg.array(stamp, dg.status(
            "csad/plant", dg.ERROR, msg, dict(self.counts, clamped_max_force=self.plant.clamped,
                                               t_s=self.plant.t, diverged=why))))
        return True

    # ------------------------------------------------------------------ lockstep
    def _wait_for_graph(self, ex):
        """Deprecated alias of :meth:`wait_for_graph` (kept until every caller moved)."""
        return self.wait_for_graph(ex)

    def wait_for_graph(self, ex):
        """The start barrier (csad_common.ready): an answerer, the recorder's subscriptions, the
        announcements of the nodes that must not miss step 0, and the plant's own links."""
        cfg = self.node_params.config
        t_end = time.monotonic() + cfg.startup_timeout_s
        expected = [n.strip() for n in cfg.wait_ready.split(",") if n.strip()]

        def wait(cond):
            while time.monotonic() < t_end and rclpy.ok():
                if cond():
                    return True
                ex.spin_once(timeout_sec=0.02)
            return False

        wait(lambda: self.count_publishers(self.cmd_topic) > 0 and
             self.count_subscribers("qualisys/pose") + self.count_subscribers("sim/measurement")
             + self.count_subscribers("state/truth") > 0)
        # a recorder on the graph must have subscribed every topic of the run that it records
        # (it says which on /recorder/topics) before the first sample
        if self.count_publishers("/recorder/progress") > 0:
            wait(lambda: self.recorder_topics is not None)
            wait(lambda: not self._unrecorded())
        if not wait(lambda: not self.ready.missing(expected) and links_matched(self)):
            self.get_logger().warning(
                f"starting after {cfg.startup_timeout_s:g} s without the whole graph: not ready: "
                f"{', '.join(sorted(self.ready.missing(expected))) or '-'}")
        else:
            self.get_logger().info(f"graph ready: {', '.join(sorted(self.ready.names)) or '-'}")
        # a moment for the links the plant cannot see (e.g. controller -> recorder, whose
        # subscription the controller may not have discovered when it announced)
        t_settle = time.monotonic() + 0.3
        while time.monotonic() < t_settle and rclpy.ok():
            ex.spin_once(timeout_sec=0.02)

    def lockstep_step(self, ex):
        """One lockstep sample: clock, truth, measurement, wait for the answer, integrate."""
        cfg = self.node_params.config
        if self.stopped:
            return self.plant.k * self.ns
        if self._reset_requested:
            self._reset_requested = False
            self.plant.reset()
            self._next_diag_ns = 0
            self._last_cmd_ns = -1
        t_ns = self.plant.k * self.ns
        self._wait_for_recorder(ex, t_ns)
        stamp = ns_to_stamp(t_ns)
        clk = Clock()
        clk.clock = stamp
        self.pub_clock.publish(clk)
        self.awaited_ns, self.answered = t_ns, False
        meas = self._publish_sample(stamp)
        expect = meas is not None or cfg.lockstep_wait == "every_step"
        if expect:
            deadline = time.monotonic() + cfg.lockstep_timeout_s
            while not self.answered and rclpy.ok():
                left = deadline - time.monotonic()
                if left <= 0.0:
                    self.counts["timeouts"] += 1
                    if self.counts["timeouts"] in (1, 10, 100, 1000):
                        self.get_logger().error(
                            f"no control/tau for t = {t_ns * 1e-9:.2f} s within "
                            f"{cfg.lockstep_timeout_s} s ({self.counts['timeouts']} so far): "
                            "thrust held")
                    break
                ex.spin_once(timeout_sec=min(left, 0.1))
        else:
            ex.spin_once(timeout_sec=0.0)
        self._last_cmd_ns = max(self._last_cmd_ns, t_ns)
        self.awaited_ns = None
        self._health(stamp, t_ns)
        self.plant.advance()
        self._check_diverged(stamp)
        return t_ns

    def run(self, ex):
        """The lockstep loop (realtime mode just spins)."""
        if not self.lockstep:
            while rclpy.ok() and not self.stopped:
                ex.spin_once(timeout_sec=0.1)
            return 1 if self.stopped else 0
        self.wait_for_graph(ex)
        self._t_wall0 = time.perf_counter()
        run_ns = int(self.node_params.config.run_time_s * 1e9)
        while rclpy.ok():
            if run_ns and self.plant.k * self.ns > run_ns:
                break
            self.lockstep_step(ex)
            if self.stopped:
                return 1
        return 0


def main(argv=None):
    return run_node(PlantNode, argv)


if __name__ == "__main__":
    raise SystemExit(main())
