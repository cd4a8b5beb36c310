"""``ros2 run csad_metrics record [-o DIR] [--topics T ...]``: record every topic of the run.

Subscribes each topic it discovers (whatever its type: raw CDR, the type found by introspection
of the graph, no per-type code) and streams it into a rosbag2 bag with MCAP storage
(csad_common.bag). Every 0.25 s it finishes a chunk (metadata.yaml: on a new topic or file, else
at most once a second), so SIGKILL loses at most that much; SIGINT and SIGTERM close the bag cleanly with its summary and index.
Log time (csad_metrics.logtime, docs/LOCKSTEP.md "The bag's time axis"): in real time the
receive time on the recorder's (wall) clock, as always. In lockstep (``use_sim_time``) the plant
publishes ``/clock`` only every ``node.clock_period_s``; a message whose first field is a
header stamp in ``[newest /clock, newest /clock + --stamp-window-s]`` is logged at its stamp,
any other at the newest ``/clock`` (the recorder's simulated time, the former log time), and per
topic the log time never goes backwards. The MCAP publish time is the log time.
``/recorder/progress`` is the newest ``/clock`` recorded (the plant's back-pressure, csad_plant
``node.max_recorder_lag_s``).

Waking (``--drain-ms``): in lockstep (``use_sim_time``) the recorder wakes every 20 ms of wall
time and takes everything queued, in the order it arrived (a reader woken at every message spent
24-30 % more CPU a step: benchmarks/bench_lockstep.py ``--shadow once`` against
``drain20``). Its log times come from the stamps and ``/clock``, so what it writes is the same;
its progress goes out at the same simulated times (each ``/clock`` taken still publishes it
every PROGRESS_EVERY_NS), at most that much wall time later, far inside the plant's
``node.max_recorder_lag_s``. ``--drain-ms 0``: at every message. In real time the log time is
the receive time: it wakes at every message, always (a ``--drain-ms`` above 0 is refused).

``--live [--live-host H] [--live-port P] [--live-send-hz HZ]``: the recorder's process also
serves the Foxglove app (csad_metrics.live.LiveBridge, the channels, Time, Parameters, Services
and scene of ``ros2 run csad_metrics live``), fed by the recorder's own deliveries through a
tap (csad_metrics.live_core.Tap): no reader added to the graph. The tap is offered a message
after it is written, only for a topic an app watches (one dict membership test otherwise), and
never changes what is written; an exception on the live side is counted, logged and reported
at the end, never ends the recording. Prints ``recorder: ws://HOST:PORT (open in Foxglove:
...)`` (a view that cannot start is reported; the recording goes on without it).

Diagnostics: a ``csad/recorder`` status on /diagnostics once a second of wall time (stamped
with the node's clock: simulated time in lockstep): messages recorded, topics recorded, the
topics it cannot record, the bag's current file, the wake-up mode, and with ``--live`` the
messages served, live errors and tap errors. OK when nothing is wrong; WARN for a topic it
cannot record or any live/tap error (named in the message); ERROR for a fatal bag error
(published once before the recorder stops). Its own status is not written to its bag (a
message it published, byte for byte, is skipped and counted as ``own_status_skipped``): the
bag's /diagnostics holds the graph's statuses only, as before; the live view it serves
(``--live``) shows it with the others. The status timer is main's
(``DIAG_PERIOD_S``); a ``Recorder`` built in-process reports only when given ``diag_period_s``
(in one process its publisher shares the /diagnostics payload buffers with the other
publishers there, whose CDR padding bytes then differ: tests/live/test_live_tap.py compares
bytes).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from datetime import datetime
from pathlib import Path

import rclpy
from rclpy.clock import Clock as Clock_, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from csad_common import diagnostics as dg
from csad_common.bag import BagError, BagWriter, qos_dict
from csad_common.cli import split_ros_args
from csad_common.msgtypes import message_class
from csad_common.msgs import ns_to_stamp
from csad_common.qos import DIAG, LATCHED
from csad_common.ready import (RECORDER_MATCHED, RECORDER_SKIP, RECORDER_TOPICS,
                               format_recorder_matched, format_recorder_topics)
from csad_common.spin import make_executor, watch_parent
from csad_common.stamps import DEFAULT_MAX_FUTURE_S, s_to_ns

from .logtime import LogClock, cdr_stamp_ns, stamped_type

SKIP = RECORDER_SKIP
#: On a recorded /clock, /recorder/progress is published when it advanced this much simulated
#: time since the last publication (besides the 50 ms wall-clock timer).
PROGRESS_EVERY_NS = 500_000_000
#: drain(): turns in a row without a message that end it (one turn is one executor event)
DRAIN_MISSES = 8
#: On simulated time, the default wall-clock period of the recorder's wake-ups (ms; --drain-ms).
DRAIN_MS_SIM = 20.0
#: The largest --drain-ms (ms): its progress stays well inside the plant's recorder window.
DRAIN_MS_MAX = 100.0
#: Wall time between two csad/recorder statuses on /diagnostics (s).
DIAG_PERIOD_S = 1.0
#: Its own statuses it remembers (to skip them when they come back on /diagnostics).
OWN_STATUS_KEPT = 16


class RefusedOption(ValueError):
    """An option the recorder refuses (before anything is recorded), with the reason."""


class Recorder(Node):
    def __init__(self, out_dir: Path, topics=None, discovery_period_s=0.2, split_s=600.0,
                 stamp_window_s=DEFAULT_MAX_FUTURE_S, tap=None, drain_ms=None,
                 default_drain_ms=DRAIN_MS_SIM, diag_period_s=None, **kwargs):
        super().__init__("recorder", **kwargs)
        self.sim = bool(self.get_parameter("use_sim_time").value)
        if not self.sim and drain_ms:
            self.destroy_node()
            raise RefusedOption(
                f"--drain-ms {drain_ms:g}: refused in real time (the log time is the receive "
                "time: the recorder takes every message as it comes); use_sim_time:=true or "
                "--drain-ms 0")
        #: wall time between wake-ups (s; 0 = at every message): simulated time only (main)
        self.drain_s = (default_drain_ms if drain_ms is None else drain_ms) / 1e3 \
            if self.sim else 0.0
        # the live view's tap (live_core.Tap) or None; tap_into is its dict of the topics it
        # takes (the one membership test per message)
        self.tap = tap
        self.tap_into = tap.into if tap is not None else {}
        self.tap_errors = 0
        self.bag = BagWriter(out_dir, split_s=split_s)
        self.only = set(topics) if topics else None
        self.subs = {}
        self.failed = {}
        self.received = 0
        self.fatal: str | None = None        # the bag could not be written (disk full): stop
        # the time axis (logtime.LogClock): on simulated time the recorder's clock (the newest
        # /clock heard) and the stamps; in real time the receive time, as always
        self.log_clock = LogClock(s_to_ns(stamp_window_s))
        self.stamped: dict[str, bool] = {}          # topic -> its messages start with a stamp
        # progress for the lockstep plant: the newest /clock recorded, so that a plant can wait
        # for the recorder instead of outrunning it (csad_plant node.max_recorder_lag_s)
        from rosgraph_msgs.msg import Clock
        self._clock_cls = Clock
        self.last_clock_ns: int | None = None
        self._progress_sent_ns: int | None = None
        self.pub_progress = self.create_publisher(Clock, "/recorder/progress", 10)
        # what it records, latched, for the plant's start barrier: "*" (every topic) or a list
        self.pub_topics = self.create_publisher(String, RECORDER_TOPICS, LATCHED)
        # and, latched, how many publishers each of its readers has matched (its side of the
        # links: the start barrier waits for it, csad_common.ready.RECORDER_MATCHED)
        self.pub_matched = self.create_publisher(String, RECORDER_MATCHED, LATCHED)
        self._matched: dict[str, int] | None = None
        self._announce_topics()
        self._discover()
        # wall-clock timers: in lockstep, simulated time stands still while the plant waits
        steady = Clock_(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period_s, self._discover, clock=steady)
        self.create_timer(0.05, self._progress, clock=steady)
        self.create_timer(0.05, self._announce_matched, clock=steady)
        self.create_timer(0.25, self._flush, clock=steady)
        # its status on /diagnostics; its own messages coming back are not written (bytes ->
        # how many of those bytes are still to come back: two identical statuses (the simulated
        # clock standing still, e.g. before the first sample) are both skipped; insertion
        # ordered, at most OWN_STATUS_KEPT distinct ones)
        self.live = None                      # the LiveBridge served from this process (main)
        self._time_source_ticked = False      # its time source has given a /clock
        self.live_failed: str | None = None   # --live asked, the view could not start: why
        self.own_status: dict[bytes, int] = {}
        self.own_skipped = 0
        self._fatal_reported = False
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAG)
        if diag_period_s:
            self.create_timer(diag_period_s, self.report, clock=steady)
        wake = (f"waking every {self.drain_s * 1e3:g} ms" if self.drain_s else
                "at every message")
        self.get_logger().info(f"recording to {out_dir} ({wake})")

    def _qos_for(self, topic):
        infos = self.get_publishers_info_by_topic(topic)
        latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for i in infos)
        best_effort = infos and all(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                                    for i in infos)
        offered = [qos_dict("best_effort" if i.qos_profile.reliability ==
                            ReliabilityPolicy.BEST_EFFORT else "reliable",
                            "transient_local" if i.qos_profile.durability ==
                            DurabilityPolicy.TRANSIENT_LOCAL else "volatile",
                            i.qos_profile.depth or 1) for i in infos]
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000,
                         reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        return qos, offered

    def _flush(self):
        try:
            self.bag.flush()
        except BagError as exc:
            self.fatal = self.fatal or str(exc)

    def _discover(self):
        if self.fatal:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in SKIP or topic in self.failed:
                continue
            if self.only is not None and topic not in self.only:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                qos, offered = self._qos_for(topic)
                self.bag.add_topic(topic, type_name, offered)
            except BagError as exc:
                self.fatal = self.fatal or str(exc)
                return
            except Exception as exc:  # noqa: BLE001 - a type we cannot load is reported, skipped
                self.failed[topic] = str(exc)
                self._announce_topics()
                self.get_logger().warning(f"cannot record {topic!r:.120}: {exc}")
                continue
            fields = cls.get_fields_and_field_types()
            self.stamped[topic] = stamped_type(next(iter(fields.values()), ""))
            self.subs[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic: self._on_msg(t, data), qos, raw=True)
            if self.tap is not None:
                self._tap_call(self.tap.add_topic, topic,
                               qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)

    def _announce_matched(self):
        """Publish the publishers matched by each reader, when that changed."""
        counts = {t: sub.get_publisher_count() for t, sub in self.subs.items()}
        if counts != self._matched:
            self._matched = counts
            self.pub_matched.publish(String(data=format_recorder_matched(counts)))

    def _announce_topics(self):
        """What it records: "*" or the topics, then "!topic" for each it cannot record."""
        self.pub_topics.publish(String(data=format_recorder_topics(self.only,
                                                                          self.failed)))

    def _on_msg(self, topic, data: bytes):
        if self.fatal:
            return
        if self.own_status and topic == "/diagnostics" and data in self.own_status:
            left = self.own_status[data] - 1  # its own status: not written (no loop, no count)
            if left:
                self.own_status[data] = left
            else:
                del self.own_status[data]
            self.own_skipped += 1
            if topic in self.tap_into:      # ... but an app watching /diagnostics sees it
                self._tap_call(self.tap.offer, topic, data)
            return
        now = self.get_clock().now().nanoseconds
        if self.sim and not self._time_source_ticked:
            # the time source has no /clock yet (its reader matched later than the recording
            # one: seen once, ~2 s of wall time, the first 9.9 s of a run logged at 0): the
            # newest /clock recorded stands in; from its first one on (a reset's 0 included),
            # the time source rules
            if now:
                self._time_source_ticked = True
            elif self.last_clock_ns:
                now = self.last_clock_ns
        lc = self.log_clock
        stamp = cdr_stamp_ns(data) if self.stamped.get(topic) else None
        if self.sim:
            lc.on_clock(now)
        t_log = lc.log_time(topic, stamp, now)
        try:
            self.bag.write(topic, t_log, data)
        except BagError as exc:
            self.fatal = self.fatal or str(exc)
            return
        self.received += 1
        if topic in self.tap_into:          # an app watches it (or it is latched): after the write
            self._tap_call(self.tap.offer, topic, data)
        if topic == "/clock" and stamp is not None:
            self.last_clock_ns = stamp
            if self._progress_sent_ns is None or \
                    abs(stamp - self._progress_sent_ns) >= PROGRESS_EVERY_NS:
                self._progress()

    def _tap_call(self, fn, *args):
        """The live side's call: an exception is counted and logged, never raised here."""
        try:
            fn(*args)
        except Exception as exc:  # noqa: BLE001 - the recording goes on
            self.tap_errors += 1
            if self.tap_errors <= 5 or self.tap_errors % 1000 == 0:
                self.get_logger().error(f"live tap: {type(exc).__name__}: {exc} "
                                        f"({self.tap_errors} so far)")

    def _progress(self):
        t = self.last_clock_ns
        if t is not None:
            self._progress_sent_ns = t
            self.pub_progress.publish(self._clock_cls(clock=ns_to_stamp(t)))

    def status(self):
        """The csad/recorder status: (level, message, values)."""
        bag = self.bag
        vals = {"messages_recorded": self.received, "topics_recorded": len(self.subs),
                "topics_failed": len(self.failed), "failed_topics": sorted(self.failed),
                "bag_files": len(bag.files),
                "bag_file": bag.file_name if bag.files else "",
                "drain_ms": self.drain_s * 1e3, "own_status_skipped": self.own_skipped}
        problems = []
        if self.failed:
            problems.append(f"cannot record {len(self.failed)} topics: " + ", ".join(
                f"{t} ({why:.80})" for t, why in sorted(self.failed.items())))
        if self.live_failed is not None:
            vals["live_started"] = False
            problems.append(f"live view: cannot start: {self.live_failed:.200}")
        if self.tap is not None or self.live is not None:
            c = self.live.counts if self.live is not None else {}
            vals.update({"live_messages_served": c.get("messages", 0),
                         "live_errors": c.get("errors", 0),
                         "live_internal_errors": c.get("internal", 0),
                         "tap_errors": self.tap_errors})
            if c.get("errors", 0):
                problems.append(f"live view: {c['errors']} errors")
            if c.get("internal", 0):
                problems.append(f"live view: {c['internal']} internal errors")
            if self.tap_errors:
                problems.append(f"live tap: {self.tap_errors} errors")
        if self.fatal:
            return dg.ERROR, f"stopped: {self.fatal}" + "".join(
                "; " + p for p in problems), vals
        text = f"recording {self.received} messages on {len(self.subs)} topics"
        return (dg.WARN if problems else dg.OK), text + "".join("; " + p for p in problems), vals

    def report(self):
        """Publish the csad/recorder status (a fatal one once: the recorder then stops)."""
        if self.fatal:
            if self._fatal_reported:
                return
            self._fatal_reported = True
        level, text, vals = self.status()
        data = serialize_message(dg.array(self.get_clock().now().to_msg(),
                                          dg.status("csad/recorder", level, text, vals)))
        self.own_status[data] = self.own_status.get(data, 0) + 1
        while len(self.own_status) > OWN_STATUS_KEPT:
            del self.own_status[next(iter(self.own_status))]
        self.pub_diag.publish(data)

    def close(self):
        if self.fatal:
            return
        try:
            self.bag.close()
        except BagError as exc:
            self.fatal = str(exc)
            return
        self.get_logger().info(f"bag closed: {self.bag.count} messages on "
                               f"{len(self.bag.topics)} topics")


def drain(ex, node: Recorder, stop) -> None:
    """Take everything queued, in the order it arrived (the executor's events: messages,
    timers): until DRAIN_MISSES turns in a row take no message, or a stop. One turn runs one
    event, and timers, the time source's /clock and the live view's events take no message:
    a few of them in a row must not end the drain while messages wait behind them."""
    misses = 0
    while misses < DRAIN_MISSES and not stop["flag"] and node.fatal is None:
        seen = node.received
        ex.spin_once(timeout_sec=0.0)
        misses = misses + 1 if node.received == seen else 0


def start_live(node: Recorder, tap, host: str, port: int, config):
    """The live view in the recorder's process, fed by ``tap``; its address printed. None
    (the recording goes on without it) when it cannot start."""
    from rclpy.parameter import Parameter

    from .live import LiveBridge, address_line
    try:
        # its own clock is the wall clock: no second /clock reader in this process
        live = LiveBridge(host=host, port=port, ns=node.get_namespace(), config=config,
                          source=tap, contain_errors=True,
                          parameter_overrides=[Parameter("use_sim_time", value=False)])
    except Exception as exc:  # noqa: BLE001 - e.g. the port is taken: said, recording goes on
        print(f"[recorder] live view: cannot start: {exc}", file=sys.stderr, flush=True)
        node.live_failed = " ".join(str(exc).split()) or type(exc).__name__
        node.tap = None
        node.tap_into = {}
        return None
    print(address_line(host, live.port, live.server.app_url(), who="recorder"), flush=True)
    return live


def stop_live(live, ex, node):
    """The live view stopped before the recorder's drain; its counts printed."""
    if node is not None:
        node.tap_into = {}                   # nothing more to the view
    try:
        if ex is not None:
            ex.remove_node(live)
        live.close()
        live.destroy_node()
    except Exception as exc:  # noqa: BLE001 - the bag is still to be closed
        live.counts["internal"] += 1
        print(f"[recorder] live view: stop: {exc}", file=sys.stderr)
    c = live.counts
    print(f"[recorder] live view stopped: {c['messages']} messages served, {c['errors']} "
          f"errors, {c['internal']} internal errors, "
          f"{node.tap_errors if node is not None else 0} tap errors; "
          f"{live.cpu_s:.3f} s CPU in its callbacks", file=sys.stderr)


def main(argv=None):
    argv = sys.argv if argv is None else argv
    user, ros_args = split_ros_args(argv[1:])
    ap = argparse.ArgumentParser(prog="record", description="Record every topic to a "
                                 "rosbag2/MCAP bag.")
    ap.add_argument("-o", "--output", default=None,
                    help="bag directory (default: bags/run_<date>)")
    ap.add_argument("--topics", nargs="*", default=None, help="only these topics")
    ap.add_argument("--stamp-window-s", type=float, default=DEFAULT_MAX_FUTURE_S,
                    help="on simulated time, a message stamped at most this far ahead of the "
                         "newest /clock is logged at its stamp (s; 0 = every message at the "
                         "newest /clock; default: the graph's stamp tolerance)")
    ap.add_argument("--split-s", type=float, default=600.0,
                    help="start a new file of the bag after this much log time (s; 0 = never): "
                         "the recorder's memory holds one file's index, not the whole run's")
    ap.add_argument("--live", action="store_true",
                    help="also serve the Foxglove app from this process (the live view of "
                         "`ros2 run csad_metrics live`, fed by the recorder's own deliveries: "
                         "no reader added to the graph)")
    ap.add_argument("--live-host", default="127.0.0.1",
                    help="address the live view binds (default 127.0.0.1; another one exposes "
                         "the graph)")
    ap.add_argument("--live-port", type=int, default=8765,
                    help="port of the live view (0: any free port)")
    ap.add_argument("--live-send-hz", type=float, default=None,
                    help="rate the watched topics are sent to the app (Hz of wall time; "
                         "default: the live view's)")
    ap.add_argument("--drain-ms", type=float, default=None,
                    help="on simulated time (lockstep): wake every this many ms of wall time "
                         f"and take everything queued (0 = at every message; 0..{DRAIN_MS_MAX:g}; "
                         f"default {DRAIN_MS_SIM:g}, or the environment's "
                         "CSAD_RECORDER_DRAIN_MS: a before/after in a whole run); in real time "
                         "the log time is the receive time: at every message, always")
    args = ap.parse_args(user)
    default_drain_ms = DRAIN_MS_SIM
    if os.environ.get("CSAD_RECORDER_DRAIN_MS"):      # the default only (real time: ignored)
        try:
            default_drain_ms = float(os.environ["CSAD_RECORDER_DRAIN_MS"])
        except ValueError:
            default_drain_ms = -1.0
        if not 0.0 <= default_drain_ms <= DRAIN_MS_MAX:
            ap.error(f"CSAD_RECORDER_DRAIN_MS={os.environ['CSAD_RECORDER_DRAIN_MS']!r}: "
                     f"expected 0..{DRAIN_MS_MAX:g} ms")
    if args.drain_ms is not None and not 0.0 <= args.drain_ms <= DRAIN_MS_MAX:
        ap.error(f"--drain-ms {args.drain_ms}: expected 0..{DRAIN_MS_MAX:g} ms")
    if not 0.0 <= args.stamp_window_s <= 60.0:
        ap.error(f"--stamp-window-s {args.stamp_window_s}: expected 0..60 s")
    live_config = None
    if args.live:
        from csad_model.config import ConfigError

        from . import live_core
        if not 0 <= args.live_port <= 65535:
            ap.error(f"--live-port {args.live_port}: expected 0..65535")
        try:
            live_config = live_core.live_config(
                {} if args.live_send_hz is None else {"send_hz": args.live_send_hz})
        except ConfigError as exc:
            ap.error(str(exc))
        warning = live_core.exposure_warning(args.live_host, "--live-host")
        if warning:
            print(warning, file=sys.stderr)
    out = Path(args.output or f"bags/run_{datetime.now():%Y%m%d_%H%M%S}")
    rclpy.init(args=[argv[0]] + ros_args)
    stop = {"flag": False}

    def on_signal(signum, _frame):
        stop["flag"] = True
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    # the recorder ends (closing its bag) with the run that started it, also under the real
    # ros2cli, where the shim's PR_SET_PDEATHSIG is not there: CSAD_PARENT_PID -> SIGTERM
    watch_parent()
    node = None
    ex = None
    live = None
    try:
        tap = None
        if live_config is not None:
            from .live_core import Tap
            tap = Tap(live_config)
        node = Recorder(out, topics=args.topics, split_s=args.split_s or None,
                        stamp_window_s=args.stamp_window_s, tap=tap, drain_ms=args.drain_ms,
                        default_drain_ms=default_drain_ms, diag_period_s=DIAG_PERIOD_S)
        ex = make_executor()
        ex.add_node(node)
        if tap is not None:
            live = start_live(node, tap, args.live_host, args.live_port, live_config)
            if live is not None:
                ex.add_node(live)
                node.live = live
        while not stop["flag"] and rclpy.ok() and node.fatal is None:
            if node.drain_s:
                time.sleep(node.drain_s)
                drain(ex, node, stop)
            else:
                ex.spin_once(timeout_sec=0.05)
    except RefusedOption as exc:
        print(f"[recorder] {exc}", file=sys.stderr)
        return 2
    except BagError as exc:                   # e.g. no space for the bag at all
        print(f"[recorder] {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001
        print(f"[recorder] fatal: {exc}", file=sys.stderr)
        return 1
    finally:
        if live is not None:
            stop_live(live, ex, node)
        if node is not None and node.fatal is None:
            t0 = time.monotonic()
            # drain: take what is still queued (up to 1.5 s, until 0.3 s pass without data)
            last, seen = time.monotonic(), node.received
            while ex is not None and time.monotonic() - t0 < 1.5 and \
                    time.monotonic() - last < 0.3:
                ex.spin_once(timeout_sec=0.05)
                if node.received != seen:
                    last, seen = time.monotonic(), node.received
            node.close()
            if node.fatal is None:
                print(f"[recorder] closed {out} in {time.monotonic() - t0:.2f} s",
                      file=sys.stderr)
        if node is not None and node.fatal is not None:
            print(f"[recorder] {node.fatal}", file=sys.stderr)
            try:
                node.report()                 # the ERROR status, once, before it stops
                time.sleep(0.2)               # let it go out before the node is destroyed
            except Exception as exc:  # noqa: BLE001 - the exit status still says it
                print(f"[recorder] diagnostics: {exc}", file=sys.stderr)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return 1 if node is not None and node.fatal else 0


if __name__ == "__main__":
    raise SystemExit(main())
