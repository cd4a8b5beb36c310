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

Lockstep (docs/LOCKSTEP.md; the rules are csad_plant.lockstep, this node only spins and
publishes): before step 0 the start barrier (:meth:`PlantNode.wait_for_graph`); for sample k the
plant waits while a recorder lags more than ``node.max_recorder_lag_s``, publishes ``/clock`` =
t_k, the truth and the measurement stamped t_k, then spins until a command stamped exactly t_k
arrives (the answer to that measurement) or ``node.lockstep_timeout_s`` of wall time passes (a
diagnostic error, the thrust is held). In a drop-out (no measurement) it waits for nothing and
holds the thrust. Then it integrates to t_{k+1}. Every message carries the stamp of the sample it
answers, so a run is reproducible and runs as fast as the graph answers.

Real time (``node.mode: realtime``): ``run()`` passes the same start barrier first (the answerer,
the recorder's subscriptions, ``node.wait_ready``, the plant's own links; at most
``node.startup_timeout_s``), then starts the 100 Hz loop (:meth:`PlantNode.start_realtime`; a
node spun in process calls it itself). Each sample publishes the pose first (and the thesis'
measurement), then the truth, the thrusters' state and the fault reports; a force answering a
sample older than ``node.max_force_age_s`` is refused and counted.
"""
from __future__ import annotations

import threading
import time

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
from csad_common import fastsub
from csad_common import realtime as rt
from csad_common.msgs import BODY, finite, ns_to_stamp, stamp_to_ns, wrench_to_tau
from csad_common.params import ConfigParameters
from csad_common.qos import CLOCK, DATA, DIAG, LATCHED, REALTIME_INPUT
from csad_common.ready import (RECORDER_MATCHED, RECORDER_SKIP, RECORDER_TOPICS, ReadyListener,
                               links_matched, parse_recorder_matched, parse_recorder_topics,
                               qos_compatible)
from csad_common.spin import run as run_node
from csad_common.stamps import FUTURE, check_stamp, ns_to_s, s_to_ns

from csad_thrusters.dynamics import status_values as thruster_status_values
from csad_thrusters.msgs import command_from_msg, state_msg

from . import lockstep as ls
from .config import PlantConfig, PlantNodeConfig
from .core import Plant

__all__ = ["PlantNode", "PlantNodeConfig", "main"]


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("plant", **kwargs)
        self.params = ConfigParameters(self, PlantConfig, on_change=self._on_change,
                                       read_only=("dynamics.rate_hz",))
        # mode and realtime_warmup_s are read once, here: read-only (a change at run time
        # would be accepted and do nothing)
        self.node_params = ConfigParameters(self, PlantNodeConfig, prefix="node.",
                                            read_only=("mode", "realtime_warmup_s",
                                                      "realtime_loop"))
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
        # our recorder says how many publishers each of its readers has matched (None: not
        # said, e.g. another recorder: then its subscriptions are all the plant can check)
        self.recorder_matched: dict[str, int] | None = None
        self.sub_rec_matched = self.create_subscription(String, RECORDER_MATCHED,
                                                        self._on_recorder_matched, LATCHED)
        self.ready = ReadyListener(self)
        # realtime: sample published -> its force received; the interval between loop ticks
        # (the last 6000-12000 of each: csad_common.realtime.WindowStats, cheap to report)
        self.latency = rt.WindowStats()
        self.period = rt.WindowStats()
        self._t_tick: float | None = None
        npc = self.node_params.config
        self.handshake = ls.SampleHandshake()           # lockstep: the answer to each sample
        self.clock_ns: int | None = None                # lockstep: the newest /clock published
        # realtime: the statistics start after the warm-up (1 s = 100 samples at 100 Hz)
        self.warmup_samples = ls.samples_in(s_to_ns(npc.realtime_warmup_s), self.ns)
        self.counts = {"samples": 0, "answers": 0, "late_answers": 0, "timeouts": 0,
                       "refused_nonfinite": 0, "refused_frame": 0, "refused_future": 0,
                       "faults": 0, "recorder_waits": 0, "recorder_give_ups": 0}
        self.stopped = False          # the state diverged: nothing more is published
        self.last_refusal = ""
        self._next_diag_ns = 0
        self._t_wall0 = time.perf_counter()
        self._reset_requested = False
        self.timer = None
        self.loop = None                # realtime: the loop thread (node.realtime_loop thread)
        if not self.lockstep:
            self._realtime_setup(npc)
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
                       max_future_ns=s_to_ns(self.node_params.config.max_future_s)) == FUTURE:
            # a command from the future would become "the newest" and mask every true one
            self.counts["refused_future"] += 1
            self.last_refusal = (f"thrust stamped {ns_to_s(stamp - now_ns):.3f} s ahead of the "
                                 "plant's clock")
            return
        if self.lockstep:
            decision = self.handshake.offer(stamp)
            if decision == ls.ANSWER:
                self.counts["answers"] += 1
                apply()
            elif decision != ls.REPEAT:
                # an answer to another sample: too late (or early); the thrust it carries is
                # taken only if it is the newest command we have
                self.counts["late_answers"] += 1
                if decision == ls.LATE_TAKEN:
                    apply()
        else:
            self._realtime_take(stamp, now_ns, apply)

    def _on_recorder(self, msg):
        self.recorder_ns = stamp_to_ns(msg.clock)

    def _wait_for_recorder(self, ex, t_ns):
        """Recorder back-pressure (lockstep.RecorderWindow): spin while it lags too far."""
        npc = self.node_params.config         # read per sample: node.* may be set at run time
        # at least the clock period: a recorder's progress may be as old as the newest /clock
        win = ls.RecorderWindow(ls.recorder_window_ns(s_to_ns(npc.max_recorder_lag_s),
                                                      s_to_ns(npc.clock_period_s)),
                                s_to_ns(npc.recorder_wait_max_s))
        if not win.behind(t_ns, self.recorder_ns):
            return
        win.start(time.monotonic_ns())
        while rclpy.ok():
            spin_ns = win.wait(time.monotonic_ns(), t_ns, self.recorder_ns)
            if spin_ns is None:
                break
            ex.spin_once(timeout_sec=ns_to_s(spin_ns))
            self.counts["recorder_waits"] += 1
        if win.gave_up:
            self.counts["recorder_give_ups"] += 1

    def _on_recorder_topics(self, msg):
        self.recorder_topics, self.recorder_failed = parse_recorder_topics(msg.data)

    def _on_recorder_matched(self, msg):
        self.recorder_matched = parse_recorder_matched(msg.data)

    def _unrecorded(self):
        """Topics with a publisher that the recorder records but has not subscribed yet, or
        (when it says what its readers matched, /recorder/matched) whose reader has not yet
        matched every publisher the plant sees that it can match."""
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
            readers = [i for i in self.get_subscriptions_info_by_topic(topic)
                       if i.node_name == "recorder"]
            if not readers:
                out.append(topic)
                continue
            if self.recorder_matched is not None:
                # the recorder's node may have two readers on a topic (its time source's on
                # /clock): the smaller count, never a wait for what one of them cannot match
                writers = [w.qos_profile for w in self.get_publishers_info_by_topic(topic)]
                need = min(sum(1 for w in writers if qos_compatible(w, r.qos_profile))
                           for r in readers)
                if self.recorder_matched.get(topic, 0) < need:
                    out.append(topic)
        return out

    def _recorder_on_graph(self) -> bool:
        return self.count_publishers("/recorder/progress") > 0 and \
            self.recorder_topics is not None

    def _on_reset(self, _req, resp):
        self._reset_requested = True
        resp.success = True
        resp.message = "plant reset to the initial pose at t = 0"
        return resp

    # ------------------------------------------------------------------ outputs
    def _publish_sample(self, stamp):
        """The messages of one sample, stamped ``stamp``. Real time: the pose (and the
        thesis' measurement) first, the latency chain starts there; before it only the
        thrusters' status when a failure starts or ends (the allocator reconfigures before it
        answers this sample); the truth, the thrusters' state and the fault reports after.
        Lockstep keeps its order (truth, thrusters, status, faults, pose, measurement). The
        pose and the odometries are pre-serialized (csad_common.fastsub: the bytes rclpy would
        send for msgs.pose_msg / odom_msg, tests/common/test_fastsub.py)."""
        p = self.plant
        meas, started = p.measure()
        sec, nsec = stamp.sec, stamp.nanosec
        out = p.thruster_out if self.six else None
        if self.lockstep:
            self.pub_truth.publish(fastsub.odom_cdr(p.eta, p.nu, sec, nsec))
            if out is not None:
                self.pub_thr.publish(state_msg(out.alpha_rad, out.n_rps, out.thrust_n, stamp))
                if out.started or out.ended:
                    self._thruster_status(stamp)
            self._publish_faults(started, stamp)
            self._publish_measurement(meas, sec, nsec)
        else:
            if out is not None and (out.started or out.ended):
                self._thruster_status(stamp)
            self._publish_measurement(meas, sec, nsec)
            self.pub_truth.publish(fastsub.odom_cdr(p.eta, p.nu, sec, nsec))
            if out is not None:
                self.pub_thr.publish(state_msg(out.alpha_rad, out.n_rps, out.thrust_n, stamp))
            self._publish_faults(started, stamp)
        self.counts["samples"] += 1
        return meas

    def _publish_measurement(self, meas, sec, nsec):
        """qualisys/pose (a quaternion fault: the raw, bad quaternion) and sim/measurement."""
        if meas is None:
            return
        self.pub_pose.publish(fastsub.pose_cdr(meas.eta_ned, sec, nsec, meas.quat))
        if meas.nu_body is not None:
            self.pub_meas.publish(fastsub.odom_cdr(meas.eta_ned, meas.nu_body, sec, nsec))

    def _publish_faults(self, started, stamp):
        for f in started:
            self.counts["faults"] += 1
            self.pub_diag.publish(dg.array(stamp, dg.status(
                "csad/plant/fault", dg.WARN, f"{f.kind} injected", {
                    "type": f.kind, "start_s": f.start_s, "duration_s": f.duration_s,
                    "size_m": f.size_m, "scripted": f.scripted})))

    def _health(self, stamp, t_ns):
        if t_ns < self._next_diag_ns:
            return
        npc = self.node_params.config
        self._next_diag_ns = t_ns + s_to_ns(npc.diagnostics_period_s)
        c = self.counts
        level, msg = dg.OK, "running"
        # stale forces (real time) WARN in the report after they happened, not for the rest
        # of the run: one at start-up must not hide what comes later; the count stays
        stale_new = 0
        if not self.lockstep:
            stale_new = c["refused_stale"] - self._stale_reported
            self._stale_reported = c["refused_stale"]
        if c["timeouts"]:
            level, msg = dg.ERROR, f"{c['timeouts']} lockstep answers missing (timed out)"
        elif self.plant.timed_out:
            level, msg = dg.WARN, "no thrust command: thrust set to zero"
        elif (c["refused_nonfinite"] or c["refused_frame"] or c["refused_future"]
              or stale_new):
            level, msg = dg.WARN, f"commands refused: {self.last_refusal}"
        elif self.plant.clamped:
            level, msg = dg.WARN, (f"{self.plant.clamped} commands beyond the physical bound "
                                   f"{self.plant.config.thrusters.max_force} clamped")
        wall = time.perf_counter() - self._t_wall0
        if self.lockstep and ls.progress_due(t_ns, s_to_ns(npc.progress_period_s), self.ns):
            self.get_logger().info(f"progress: t = {self.plant.t:.0f} s simulated, real-time "
                                   f"factor {self.plant.t / wall if wall > 0 else 0.0:.1f}x")
        vals = dict(c, clamped_max_force=self.plant.clamped, t_s=self.plant.t,
                    rtf=self.plant.t / wall if wall > 0 else 0.0,
                    thrust_timed_out=self.plant.timed_out, thrust=self.plant.tau_thrust,
                    mode=npc.mode)
        if not self.lockstep:
            vals.update(self.latency.summary_ms("latency"))
            vals.update(self.period.summary_ms("period"))
            level, msg = self._realtime_health(vals, level, msg)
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
    #: The health report's moment in the loop thread's period (a fraction of it): after the
    #: answer to the period's sample normally arrived, well before the next sample.
    HEALTH_PHASE = 0.5

    def _realtime_setup(self, npc):
        """Real time: the sample ledger and the whole-run statistics (the loop starts in
        :meth:`start_realtime`)."""
        self._t0_ns = self.get_clock().now().nanoseconds
        self._rt_lock = threading.Lock()        # the plant's state: loop thread vs executor
        self.counts["refused_stale"] = 0
        self._stale_reported = 0
        self.ledger = rt.SampleLedger(s_to_ns(npc.max_force_age_s))
        self.latency_run = rt.RunStats(thresholds_s=(0.002, 0.02))
        self.period_run = rt.RunStats()
        self.wake_late = rt.RunStats(thresholds_s=(0.001,))
        self.gc_monitor = rt.gc_monitor()
        self.health_cost = rt.RunStats()        # what one health report costs (s)
        self._lost_reported = 0
        self._answers_seen = 0
        self.loop_note = ""

    def start_realtime(self):
        """Real time: start the 100 Hz loop, a thread on absolute deadlines
        (csad_common.realtime.LoopThread, node.realtime_loop thread) or an rclpy wall timer in
        the executor (timer). :meth:`run` calls it after the start barrier; a node spun in
        process calls it itself. Twice is once."""
        if self.lockstep or self.loop is not None or self.timer is not None:
            return
        self._t0_ns = self.get_clock().now().nanoseconds
        if self.node_params.config.realtime_loop == "timer":
            self.timer = self.create_timer(self.plant.dt, self._realtime_step)
        else:
            self.loop = rt.LoopThread(self.ns, self._realtime_tick, name="csad-plant-loop",
                                      on_error=self._realtime_failed).start()

    def _realtime_take(self, stamp, now_ns, apply):
        """A force in real time: refused (counted, WARN) when the sample it answers is older
        than node.max_force_age_s; else applied. Its age goes into the latency statistics
        either way (they describe every answer, not only those applied)."""
        npc = self.node_params.config
        with self._rt_lock:
            self.ledger.max_age_ns = s_to_ns(npc.max_force_age_s)
            verdict = self.ledger.answer(stamp, now_ns)
            age_s = ns_to_s(now_ns - stamp)
            if self.counts["samples"] >= self.warmup_samples:
                self.latency.add(age_s)
                self.latency_run.add(age_s, ns_to_s(now_ns - self._t0_ns))
            if verdict == rt.STALE:
                self.counts["refused_stale"] += 1
                self.last_refusal = (f"force answering a sample {1e3 * age_s:.1f} ms old "
                                     f"(node.max_force_age_s {npc.max_force_age_s:g} s)")
                return
            apply()
            self.counts["answers"] += 1

    def _realtime_health(self, vals, level, msg):
        """The real-time part of the health report: whole-run latency, period and wake-up
        statistics, every sample accounted for, the collector's pauses; WARN when samples went
        unanswered since the last report while answers arrive (the graph falls behind)."""
        vals.update(self.latency_run.summary_ms("latency_run"))
        vals.update(self.period_run.summary_ms("period_run"))
        vals.update(self.wake_late.summary_ms("wake_late_run"))
        vals.update(self.ledger.summary())
        vals.update(self.gc_monitor.summary())
        npc = self.node_params.config
        vals.update(max_force_age_ms=1e3 * npc.max_force_age_s, loop=npc.realtime_loop,
                    loop_skipped=self.loop.ticker.skipped if self.loop else 0,
                    health_cost_p50_ms=round(1e3 * self.health_cost.percentile(50), 3),
                    health_cost_max_ms=round(1e3 * max(self.health_cost.max, 0.0), 3))
        if self.loop_note:
            vals["loop_note"] = self.loop_note
        lost = self.ledger.lost - self._lost_reported
        answered = self.ledger.answered > self._answers_seen
        self._lost_reported, self._answers_seen = self.ledger.lost, self.ledger.answered
        if level == dg.OK and lost and answered:
            level, msg = dg.WARN, (f"{lost} samples unanswered within node.max_force_age_s "
                                   f"({npc.max_force_age_s:g} s) since the last report")
        return level, msg

    def _realtime_tick(self, tick):
        """One period of the loop thread: the sample at its deadline, then the health report at
        HEALTH_PHASE of the period (off the path of the sample's answer)."""
        if tick.k == 0:
            self._realtime_priority()
        self._realtime_step(tick)
        if self.stopped:
            return
        rt.sleep_until_ns(tick.deadline_ns + int(self.HEALTH_PHASE * self.ns))
        now = self.get_clock().now()
        with self._rt_lock:
            self.ledger.expire(now.nanoseconds)
            self._timed_health(self._tick_stamp, self._tick_t_ns)

    def _realtime_priority(self):
        prio = self.node_params.config.realtime_priority
        if prio > 0:
            why = rt.set_thread_fifo(prio)
            self.loop_note = why or f"loop thread SCHED_FIFO {prio}"
            if why:
                self.get_logger().warning(f"node.realtime_priority: {why}")

    def _timed_health(self, stamp, t_ns):
        t0 = time.perf_counter_ns()
        self._health(stamp, t_ns)
        self.health_cost.add((time.perf_counter_ns() - t0) * 1e-9)

    def _realtime_failed(self, exc):
        """The loop thread ended on an error: say so, stop (run() returns 1)."""
        if not rclpy.ok():
            return                          # shutting down: a publish after the context ended
        self.stopped = True
        try:
            self.get_logger().error(f"real-time loop stopped: {type(exc).__name__}: {exc}")
        except Exception:  # noqa: BLE001
            pass

    def _realtime_step(self, tick=None):
        """The sample of one period: stamp it with the wall clock now, publish it, integrate
        one step. With the loop thread ``tick`` says when it was due (the health report comes
        later in the period); with the timer, the health report follows here."""
        now = self.get_clock().now()
        # the loop's timing: the interval between two ticks against the nominal period
        t_wall = time.monotonic()
        warm = self.counts["samples"] >= self.warmup_samples
        if self._t_tick is not None and warm:
            self.period.add(t_wall - self._t_tick)
            self.period_run.add(t_wall - self._t_tick, self.plant.t)
        if tick is not None and warm:
            self.wake_late.add(tick.late_ns * 1e-9)
        self._t_tick = t_wall
        if self.stopped:
            return
        stamp = now.to_msg()
        with self._rt_lock:
            meas = self._publish_sample(stamp)
            if meas is not None and warm:
                self.ledger.publish(now.nanoseconds)      # a pose: it wants an answer
            self._tick_stamp, self._tick_t_ns = stamp, now.nanoseconds - self._t0_ns
            if tick is None:
                self.ledger.expire(now.nanoseconds)
                self._timed_health(stamp, self._tick_t_ns)
            self.plant.advance()
            self._check_diverged(stamp)

    def destroy_node(self):
        if self.loop is not None:
            self.loop.stop()
        return super().destroy_node()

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
    def _barrier_met(self, state, expected) -> bool:
        """The condition of the start barrier's ``state`` (lockstep.StartBarrier), now."""
        if state == ls.ANSWERER:
            return self.count_publishers(self.cmd_topic) > 0 and (
                self.count_subscribers("qualisys/pose") + self.count_subscribers(
                    "sim/measurement") + self.count_subscribers("state/truth") > 0)
        if state == ls.RECORDER:
            return self.count_publishers("/recorder/progress") > 0
        if state == ls.RECORDER_TOPICS:
            return self.recorder_topics is not None
        if state == ls.RECORDED:
            # a recorder on the graph must have subscribed every topic of the run that it
            # records (it says which on /recorder/topics) before the first sample
            return not self._unrecorded()
        if state == ls.READY:
            # the recorded topics again: a node that came up after the recorded state passed
            # brings topics of its own; and a recorder discovered only after the recorder
            # state had decided there was none (a CI run started 0.06 s after it came up: the
            # bag's first 7 s logged at clock 0) is waited for here, its topics list too
            if self.count_publishers("/recorder/progress") > 0 and \
                    (self.recorder_topics is None or self._unrecorded()):
                return False
            return not self.ready.missing(expected) and links_matched(self)
        return False

    def wait_for_graph(self, ex):
        """The start barrier (lockstep.StartBarrier, csad_common.ready): an answerer, the
        recorder's subscriptions, the announcements of the nodes that must not miss step 0, and
        the plant's own links; then ``node.start_settle_s`` for the links the plant cannot see.
        Gives up after ``node.startup_timeout_s`` (wall time) with a warning naming who is
        missing."""
        cfg = self.node_params.config
        expected = [n.strip() for n in cfg.wait_ready.split(",") if n.strip()]
        barrier = ls.StartBarrier.start(time.monotonic_ns(), s_to_ns(cfg.startup_timeout_s),
                                        s_to_ns(cfg.start_settle_s))
        while rclpy.ok():
            before = barrier.outcome
            spin_ns = barrier.step(time.monotonic_ns(), self._barrier_met(barrier.state,
                                                                          expected))
            if barrier.outcome != before:
                if barrier.outcome == "timed_out":
                    self.get_logger().warning(
                        f"starting after {cfg.startup_timeout_s:g} s without the whole graph: "
                        f"not ready: {', '.join(sorted(self.ready.missing(expected))) or '-'}"
                        + (f"; not recorded yet: {', '.join(self._unrecorded())}"
                           if self._recorder_on_graph() and self._unrecorded() else ""))
                else:
                    self.get_logger().info(
                        f"graph ready: {', '.join(sorted(self.ready.names)) or '-'}")
            if spin_ns is None:
                return barrier.outcome
            if spin_ns:
                ex.spin_once(timeout_sec=ns_to_s(spin_ns))
        return barrier.outcome

    def lockstep_step(self, ex):
        """One lockstep sample: clock, truth, measurement, wait for the answer, integrate
        (lockstep.SampleHandshake)."""
        cfg = self.node_params.config
        if self.stopped:
            return self.plant.k * self.ns
        hs = self.handshake
        if self._reset_requested:
            self._reset_requested = False
            self.plant.reset()
            self._next_diag_ns = 0
            hs.reset()
            self.clock_ns = None                  # the clock starts again at t = 0
        t_ns = self.plant.k * self.ns
        self._wait_for_recorder(ex, t_ns)
        stamp = ns_to_stamp(t_ns)
        # /clock at t = 0, every node.clock_period_s and the last sample of node.run_time_s
        # (lockstep.clock_due): every data message carries its stamp, the nodes' clocks serve
        # only their timers and stamp checks
        run_ns = s_to_ns(cfg.run_time_s)
        if ls.clock_due(t_ns, self.clock_ns, s_to_ns(cfg.clock_period_s), self.ns,
                        last_sample=bool(run_ns) and t_ns + self.ns > run_ns):
            clk = Clock()
            clk.clock = stamp
            self.pub_clock.publish(clk)
            self.clock_ns = t_ns
        hs.begin(t_ns)
        meas = self._publish_sample(stamp)
        hs.expect(time.monotonic_ns(), s_to_ns(cfg.lockstep_timeout_s),
                  meas is not None or cfg.lockstep_wait == "every_step")
        while rclpy.ok():
            spin_ns = hs.wait(time.monotonic_ns())
            if spin_ns is None:
                break
            ex.spin_once(timeout_sec=ns_to_s(spin_ns))
        if hs.timed_out:
            self.counts["timeouts"] += 1
            if ls.timeout_logged(self.counts["timeouts"]):
                self.get_logger().error(
                    f"no {self.cmd_topic} for t = {ns_to_s(t_ns):.2f} s within "
                    f"{cfg.lockstep_timeout_s} s ({self.counts['timeouts']} so far): "
                    "thrust held")
        hs.end(t_ns)
        self._health(stamp, t_ns)
        self.plant.advance()
        self._check_diverged(stamp)
        return t_ns

    def run(self, ex):
        """The lockstep loop. Real time: the same start barrier (the answerer, the recorder's
        subscriptions, the ready nodes, the plant's own links: no sample is published before
        the graph that answers it is matched, and this process's executor and policy are in
        place before the first one), then the loop, and spin."""
        if not self.lockstep:
            self.wait_for_graph(ex)
            self.start_realtime()
            while rclpy.ok() and not self.stopped:
                ex.spin_once(timeout_sec=0.1)
            return 1 if self.stopped else 0
        self.wait_for_graph(ex)
        self._t_wall0 = time.perf_counter()
        run_ns = s_to_ns(self.node_params.config.run_time_s)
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
