"""What the Foxglove bridge (``ros2 run csad_metrics live``) costs the graph, in three modes
run interleaved (A/B/C, the order rotated each repetition, so a machine whose load drifts
weighs on every mode alike):

- ``none``: no bridge;
- ``idle``: a bridge, no app connected (the common case during a run: it then has no reader in
  the graph at all);
- ``watched``: a bridge and an app (tests/live/fgclient.py, a separate process) subscribed to
  every channel (the worst case);
- ``served-idle``: no bridge; the recorder serves the view itself (``record --live``, through
  ``run_4corner.sh --live-port 0`` and, in real time, bench_realtime's recorder with
  ``--live``), no app connected;
- ``served-watched``: the same, an app subscribed to every channel it serves.

``none`` always has the recorder in lockstep (run_4corner.sh records every run); in real time
every mode records too (bench_realtime.py ``--recorder``) when a served mode is run (else as
before, no recorder; ``--rt-recorder`` / ``--no-rt-recorder`` to choose), so that ``none`` is
the recorder without the view.

Figures:

- lockstep: scripts/run_4corner.sh (every node a process, the recorder too; lab2, L1 + MRS) on
  a ``--size`` m square, through bench_lockstep.run_4corner (the one run-and-parse loop), ended
  at ``--window-s`` simulated; the real-time factor between the plant's first and last progress
  lines (from their log stamps: the start-up, when the bridge starts too, left out), the
  graph's CPU per simulated step (the recorder's process included: in the served modes the
  view's CPU is in it), the recorder's own, the bridge's (standalone) and, served, the CPU of
  the Foxglove SDK's threads in the recorder's process (``tokio-rt-worker``, from
  /proc/PID/task: the part of the view that runs beside the recorder's Python thread) (from
  /proc: CPU time, less sensitive to a loaded machine than the factor);
- real time: benchmarks/bench_realtime.py (plant on the wall clock, nodes through ``ros2 run``)
  for ``--rt-s`` seconds per mode; its latency p99 (capture sample -> applied force) and loop
  period p99, the bridge's CPU in % of a core;
- publish: the CPU one more reader (the bridge, watched) costs a publishing process per
  publication.

The last lines are a table of the medians per mode against the issue's aims (lockstep
real-time factor loss under 5 %, real-time latency p99 increase under 0.2 ms, both against
``none``) and the wall time the benchmark took.

``BENCH_LIVE_BRIDGE`` replaces the bridge's command (default ``ros2 run csad_metrics live``),
e.g. ``PYTHONPATH=/tmp/old:$PYTHONPATH BENCH_LIVE_BRIDGE="python -m csad_metrics.live"`` for an
older copy of the package: one version against another on the same machine.

Medians over the repetitions with [min, max]; the load average is printed with every run: on a
shared machine the spread is the honest part of the figure.
Run: python benchmarks/bench_live.py [--size 0.5] [--window-s 60] [--reps 1] [--rt-s 20]
        [--modes none,idle,watched,served-idle,served-watched] [--skip-lockstep]
        [--skip-realtime] [--skip-publish] [--rt-recorder|--no-rt-recorder]
The quiet-machine A/B of the served view (issue 14): python benchmarks/bench_live.py
--modes none,watched,served-idle,served-watched --reps 2 --window-s 60 (about 10 minutes: 8
lockstep runs of 30-40 s (about 20 s of start-up and shut-down each, then 50 s simulated at the
run's real-time factor), 8 real-time runs of about 27 s, 20 s of publishing; its last line
says how long it took).
"""
import argparse
import contextlib
import os
import re
import shlex
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_lockstep import HZ, run_4corner  # noqa: E402 - the one run-and-parse loop

MODES = ("none", "idle", "watched", "served-idle", "served-watched")
#: the modes where the recorder serves the view (record --live)
SERVED = ("served-idle", "served-watched")
#: the Foxglove SDK's threads (its tokio runtime) in a process
SDK_THREAD = "tokio-rt-worker"
#: the issue's aims, against ``none``
AIM_RTF_LOSS_PCT = 5.0
AIM_P99_INCREASE_MS = 0.2

ap = argparse.ArgumentParser()
ap.add_argument("--size", type=float, default=0.5, help="square side of the lockstep runs (m)")
ap.add_argument("--window-s", type=float, default=60.0,
                help="simulated seconds of each lockstep run (the run is ended there; 0: the "
                "whole 4-corner test)")
ap.add_argument("--reps", type=int, default=1, help="repetitions of every mode")
ap.add_argument("--rt-s", type=float, default=20.0, help="seconds of each real-time run")
ap.add_argument("--modes", default=",".join(MODES), help="comma-separated, of " + ", ".join(MODES))
ap.add_argument("--skip-lockstep", action="store_true")
ap.add_argument("--skip-realtime", action="store_true")
ap.add_argument("--skip-publish", action="store_true")
ap.add_argument("--rt-recorder", action=argparse.BooleanOptionalAction, default=None,
                help="every real-time run records (bench_realtime.py --recorder); default: "
                "when a served mode is run")
args = ap.parse_args()
modes = [m for m in args.modes.split(",") if m]
if not modes or any(m not in MODES for m in modes) or len(set(modes)) != len(modes):
    raise SystemExit(f"--modes: expected some of {', '.join(MODES)}, got {args.modes!r}")
if args.reps < 1:
    raise SystemExit(f"--reps: expected 1 or more, got {args.reps}")
if args.rt_recorder is None:
    args.rt_recorder = any(m in SERVED for m in modes)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
BASE_DOMAIN = os.environ.get("ROS_DOMAIN_ID", "231")     # outside the test suites' domains

WATCH = f"""
import sys
sys.path.insert(0, {str(ROOT / 'tests' / 'live')!r})
from fgclient import FoxgloveClient
c = FoxgloveClient(int(sys.argv[1]))
subs = set()
while True:
    for t in list(c.channels):
        if t not in subs:
            c.subscribe(t); subs.add(t)
    try:
        c.pump(0.05)
    except Exception:
        break
    for v in c.data.values():
        del v[:]
"""


def start_app(port: int):
    """An app (a separate process) watching every channel of the view on ``port``."""
    return subprocess.Popen([sys.executable, "-c", WATCH, str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def stop_proc(p):
    try:
        os.killpg(p.pid, signal.SIGINT)
    except ProcessLookupError:
        pass
    try:
        p.wait(timeout=15)
    except subprocess.TimeoutExpired:
        Bridge._kill(p)


def recorder_pid(tag: str):
    """The pid of the recorder process (``record``) whose command line holds ``tag``."""
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(c.endswith(b"/csad_metrics/record") for c in cmd) and \
                tag.encode() in b" ".join(cmd):
            return int(pid)
    return None


def thread_cpu(pid: int, name: str):
    """CPU seconds of the threads of ``pid`` named ``name`` (None once the process is gone)."""
    total = 0.0
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return None
    for tid in tasks:
        try:
            comm = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
            if comm != name:
                continue
            parts = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(parts[11]) + int(parts[12])) / HZ
    return total


class ThreadSampler(threading.Thread):
    """The CPU of the SDK's threads in the recorder whose command line holds ``tag``, sampled
    every 0.2 s from the first sample: ``cpu_s`` is the last sample's minus the first."""

    def __init__(self, tag: str):
        super().__init__(daemon=True)
        self.tag, self.first, self.last = tag, None, None
        self.stop_flag = threading.Event()
        self.start()

    def run(self):
        pid = None
        while not self.stop_flag.is_set():
            pid = pid or recorder_pid(self.tag)
            if pid is not None:
                c = thread_cpu(pid, SDK_THREAD)
                if c is None:
                    break
                if self.first is None:
                    self.first = c
                self.last = c
            self.stop_flag.wait(0.2)

    def cpu_s(self):
        self.stop_flag.set()
        self.join(timeout=5)
        return None if self.first is None else self.last - self.first


@contextlib.contextmanager
def recorder_live(extra, script):
    """While inside: a subprocess.Popen of ``script`` (run_4corner.sh) gets ``extra`` arguments
    (bench_lockstep.run_4corner, the one run-and-parse loop, has no parameter for them)."""
    real = subprocess.Popen

    def popen(cmd, *a, **kw):
        if isinstance(cmd, list) and any(str(c).endswith(script) for c in cmd[:2]):
            cmd = list(cmd) + list(extra)
        return real(cmd, *a, **kw)
    subprocess.Popen = popen
    try:
        yield
    finally:
        subprocess.Popen = real


def cpu_of_group(pgid):
    """CPU seconds (user + system) of every live process in process group ``pgid``."""
    total = 0.0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            parts = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(parts[2]) == pgid:
            total += (int(parts[11]) + int(parts[12])) / HZ
    return total


class Bridge:
    """The bridge on domain ``domain``, an app watching every channel when ``watch``."""

    def __init__(self, domain: str, watch: bool):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        cmd = shlex.split(os.environ.get("BENCH_LIVE_BRIDGE", "ros2 run csad_metrics live"))
        self.proc = subprocess.Popen(cmd + ["--port", "0"],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, start_new_session=True, env=env)
        line = self.proc.stdout.readline()
        m = re.match(r"live: ws://127\.0\.0\.1:(\d+) ", line)
        if not m:
            self._kill(self.proc)
            raise SystemExit(f"bridge: no address line ({line!r})")
        self.port = int(m.group(1))
        self.watch = start_app(self.port) if watch else None
        self.t0, self.cpu0 = time.monotonic(), cpu_of_group(self.proc.pid)

    def stop(self):
        """Stop it (and the app); returns (CPU % of a core, CPU seconds) since its address line
        (its start-up left out)."""
        cpu_s = cpu_of_group(self.proc.pid) - self.cpu0
        share = cpu_s / (time.monotonic() - self.t0) * 100
        procs = [p for p in (self.watch, self.proc) if p is not None]
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self._kill(p)
        return share, cpu_s

    @staticmethod
    def _kill(p):
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()


def load():
    return f"load average {os.getloadavg()[0]:.1f} (2 cores)"


def med(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def spread(xs, fmt="6.2f"):
    """'median [min, max]' of a list (None entries left out)."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return "     -"
    return f"{statistics.median(xs):{fmt}} [{min(xs):.{fmt.split('.')[1]}}, " \
           f"{max(xs):.{fmt.split('.')[1]}}]"


def ab(title, run, figures):
    """The A/B loop of every part: ``run(mode)`` -> {figure: value} for each mode, ``--reps``
    times in rotated order; prints each run as it ends and the medians [min, max] per mode.
    ``figures`` is [(key, label, unit, format)]. Returns {mode: {key: [values]}}."""
    print(f"\n{title}:")
    out = {m: {k: [] for k, *_ in figures} for m in modes}
    for rep in range(args.reps):
        for mode in modes[rep % len(modes):] + modes[:rep % len(modes)]:
            got = run(mode)
            for k, *_ in figures:
                out[mode][k].append(got.get(k))
            shown = ", ".join(f"{label} {got[k]:{fmt}}{unit}" for k, label, unit, fmt in figures
                              if got.get(k) is not None)
            print(f"  {mode:8s} {shown}; {load()}", flush=True)
    print("  median [min, max]:")
    for mode in modes:
        shown = "; ".join(f"{label} {spread(out[mode][k], fmt)}{unit}"
                          for k, label, unit, fmt in figures if med(out[mode][k]) is not None)
        print(f"    {mode:8s} {shown}")
    return out


def lockstep_run(mode):
    """One run_4corner run; the bridge (and app) started as soon as the script names its
    domain, or (served) the script's --live-port 0 and the app on the address it prints: the
    real-time factor, the graph's CPU per step (its node processes, after the first progress
    line), the recorder's, the bridge's (since its address line) and, served, the SDK threads'
    in the recorder (since the address line), in us."""
    state = {"bridge": None, "app": None, "sdk": None}
    served = mode in SERVED

    def on_line(line):
        m = re.search(r", domain (\d+)$", line.strip())
        if m and mode in ("idle", "watched") and state["bridge"] is None:
            state["bridge"] = Bridge(m.group(1), watch=(mode == "watched"))
        m = re.match(r"run directory: (.+)$", line.strip())
        if m and served and state["sdk"] is None:
            state["sdk"] = ThreadSampler(m.group(1) + "/bag")
        m = re.match(r"live view: ws://127\.0\.0\.1:(\d+) ", line)
        if m and mode == "served-watched" and state["app"] is None:
            state["app"] = start_app(int(m.group(1)))
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    extra = ["--live-port", "0"] if served else []
    try:
        with recorder_live(extra, "run_4corner.sh"):
            r = run_4corner(args.size, on_line=on_line, env=env,
                            until_sim_s=args.window_s or None)
    finally:
        got = state["bridge"].stop() if state["bridge"] is not None else None
        if state["app"] is not None:
            stop_proc(state["app"])
        sdk_s = state["sdk"].cpu_s() if state["sdk"] is not None else None
    if mode in ("idle", "watched") and got is None:
        raise SystemExit("run_4corner printed no domain line")
    if mode == "served-watched" and state["app"] is None:
        raise SystemExit("run_4corner --live-port 0 printed no live view address")
    served_n = view_s = None
    if served:              # what the view sent and its callbacks' CPU (the recorder's line)
        try:
            m = re.search(r"live view stopped: (\d+) messages served.*; ([\d.]+) s CPU in its "
                          r"callbacks", (Path(r["out"]) / "logs" / "recorder.log").read_text())
            if m:
                served_n, view_s = int(m.group(1)), float(m.group(2))
        except OSError:
            pass
    return {"rtf": r["steady_rtf"], "graph_us": r["step_cpu_us"],
            "recorder_us": r["step_node_us"].get("record"), "served": served_n,
            # the whole run's (start-up included) over the whole run's steps
            "view_us": view_s / r["steps"] * 1e6 if view_s is not None else None,
            "bridge_us": got[1] / r["steps"] * 1e6 if got else None,
            "sdk_us": sdk_s / r["steps"] * 1e6 if sdk_s is not None else None}


#: bench_realtime.py with its recorder's command given ``--live --live-port PORT`` (its own
#: command line has no option for it): argv[1] the port, the rest bench_realtime's arguments
RT_SERVED = """
import runpy, subprocess, sys
port = sys.argv[1]
real = subprocess.Popen
def popen(cmd, *a, **kw):
    if isinstance(cmd, list) and cmd[:4] == ["ros2", "run", "csad_metrics", "record"]:
        cmd = cmd[:4] + ["--live", "--live-port", port] + cmd[4:]
    return real(cmd, *a, **kw)
subprocess.Popen = popen
sys.argv = [sys.argv[2]] + sys.argv[3:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def free_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def realtime_run(mode):
    """bench_realtime.py for --rt-s s: latency p99 and loop period p99 (ms), the bridge's CPU
    (% of a core; standalone)."""
    bridge = Bridge(BASE_DOMAIN, watch=(mode == "watched")) \
        if mode in ("idle", "watched") else None
    script = str(ROOT / "benchmarks/bench_realtime.py")
    rt_args = ["--seconds", str(args.rt_s)] + (["--recorder"] if args.rt_recorder else [])
    cmd = [sys.executable, script, *rt_args]
    app = None
    if mode in SERVED:
        port = free_port()
        cmd = [sys.executable, "-c", RT_SERVED, str(port), script, *rt_args, "--recorder"]
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=dict(os.environ, ROS_DOMAIN_ID=BASE_DOMAIN))
        if mode == "served-watched":
            app = start_app_when_up(port, proc)
        stdout, stderr = proc.communicate()
        out = subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)
    finally:
        share = bridge.stop()[0] if bridge else None
        if app is not None:
            stop_proc(app)
    # the RESULT line's p99 (whole run), else the older summary line
    lat = re.search(r"^RESULT .* p99=([\d.]+) ", out.stdout, re.M) or \
        re.search(r"applied force: p50 [\d.]+ ms, p99 ([\d.]+) ms", out.stdout)
    per = re.search(r"loop period[^:\n]*: p50 [\d.]+ ms, p99 ([\d.]+) ms", out.stdout)
    if not lat or not per:
        raise SystemExit(f"bench_realtime failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return {"p99_ms": float(lat.group(1)), "period_p99_ms": float(per.group(1)),
            "bridge_pct": share}


def start_app_when_up(port: int, proc, timeout_s: float = 60.0):
    """The app on ``port`` once something listens there (the recorder of ``proc``)."""
    import socket
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and proc.poll() is None:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return start_app(port)
        except OSError:
            time.sleep(0.2)
    return None


def publish_cost():
    """What one more reader (the bridge, watched) costs a publisher: CPU time of the publishing
    process per publication. Base: one subscriber in another process, as every topic of a run
    has (the recorder, the metrics)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped

    from csad_common.qos import DATA

    sub_code = """
import rclpy
from geometry_msgs.msg import WrenchStamped
from csad_common.qos import DATA
rclpy.init(); n = rclpy.create_node('bench_live_sub')
n.create_subscription(WrenchStamped, '/bench_live/x', lambda m: None, DATA)
try:
    while rclpy.ok():
        rclpy.spin_once(n, timeout_sec=0.1)
except Exception:
    pass
"""
    os.environ["ROS_DOMAIN_ID"] = BASE_DOMAIN
    rclpy.init()
    node = rclpy.create_node("bench_live_pub")
    pub = node.create_publisher(WrenchStamped, "/bench_live/x", DATA)
    sub = subprocess.Popen([sys.executable, "-c", sub_code], stderr=subprocess.DEVNULL,
                           start_new_session=True)
    n_msgs, period = 2000, 0.002
    m = WrenchStamped()

    def per_publish():
        c0 = time.process_time()
        for _ in range(n_msgs):
            time.sleep(period)
        idle = time.process_time() - c0
        c0 = time.process_time()
        for _ in range(n_msgs):
            pub.publish(m)
            time.sleep(period)
        return (time.process_time() - c0 - idle) / n_msgs
    try:
        while pub.get_subscription_count() < 1:
            rclpy.spin_once(node, timeout_sec=0.1)
        print(f"\none publish of a WrenchStamped ({n_msgs} at 500 Hz), CPU of the publishing "
              "process:")
        base = per_publish()
        print(f"  one subscriber process:            {base * 1e6:5.0f} us")
        bridge = Bridge(BASE_DOMAIN, watch=True)
        try:
            while pub.get_subscription_count() < 2:
                rclpy.spin_once(node, timeout_sec=0.1)
            time.sleep(1.0)
            with_b = per_publish()
        finally:
            share = bridge.stop()[0]
        print(f"  and the bridge, an app watching:   {with_b * 1e6:5.0f} us "
              f"({(with_b - base) * 1e6:+.0f} us; bridge CPU {share:.1f} % of a core)")
    finally:
        os.killpg(sub.pid, signal.SIGTERM)
        sub.wait()
        node.destroy_node()
        rclpy.try_shutdown()
    return with_b - base


def against(res, key, mode, rel):
    """'value (change against none)' of a mode's median; the change in % (rel) or in units."""
    v, base = med(res[mode][key]), med(res["none"][key]) if "none" in res else None
    if v is None:
        return "-", None
    if mode == "none" or base is None:
        return f"{v:.2f}", None
    d = (v / base - 1) * 100 if rel else v - base
    return f"{v:.2f} ({d:+.1f} %)" if rel else f"{v:.2f} ({d:+.2f} ms)", d


t_start = time.monotonic()
print(f"bench_live: modes {', '.join(modes)}, {args.reps} repetition(s), interleaved; {load()}")
lock = rt = None
if not args.skip_lockstep:
    window = f"t = 10 to {args.window_s:g} s" if args.window_s else "after the first 10 s"
    lock = ab(f"lockstep, scripts/run_4corner.sh on a {args.size:g} m square (real-time factor "
              f"{window} simulated, from the plant's progress stamps; CPU per simulated step)",
              lockstep_run, [("rtf", "real-time factor", "x", "5.2f"),
                             ("graph_us", "graph CPU", " us/step", "5.0f"),
                             ("recorder_us", "recorder CPU", " us/step", "5.0f"),
                             ("bridge_us", "bridge CPU", " us/step", "5.0f"),
                             ("sdk_us", "SDK threads in the recorder", " us/step", "5.0f"),
                             ("view_us", "the view's callbacks in the recorder", " us/step",
                              "5.0f"),
                             ("served", "messages the view sent", "", "6.0f")])
if not args.skip_realtime:
    rt = ab(f"real time (benchmarks/bench_realtime.py, {args.rt_s:g} s per run, "
            f"{'every run recording' if args.rt_recorder else 'no recorder'})", realtime_run,
            [("p99_ms", "latency p99", " ms", "5.2f"),
             ("period_p99_ms", "loop period p99", " ms", "5.2f"),
             ("bridge_pct", "bridge CPU", " % of a core", "4.1f")])
extra_us = None if args.skip_publish else publish_cost()

print(f"\nsummary: medians over {args.reps} repetition(s) per mode; {load()}")
print("| figure | " + " | ".join(modes) + " | aim | met |")
print("|---|" + "---|" * (len(modes) + 2))
if lock is not None:
    cells, losses = [], []
    for mode in modes:
        text, d = against(lock, "rtf", mode, rel=True)
        cells.append(text)
        if d is not None:
            losses.append(-d)
    met = "-" if not losses else ("yes" if max(losses) < AIM_RTF_LOSS_PCT else "no")
    print(f"| lockstep real-time factor (x) | {' | '.join(cells)} | loss < "
          f"{AIM_RTF_LOSS_PCT:g} % | {met} |")
    for key, label in (("bridge_us", "bridge CPU per simulated step (us)"),
                       ("graph_us", "graph CPU per simulated step (us)"),
                       ("recorder_us", "recorder CPU per simulated step (us)"),
                       ("sdk_us", "SDK threads in the recorder per simulated step (us)"),
                       ("view_us", "the view's callbacks in the recorder per simulated step "
                        "(us)")):
        cells = [f"{med(lock[m][key]):.0f}" if med(lock[m][key]) is not None else "-"
                 for m in modes]
        print(f"| {label} | {' | '.join(cells)} | - | - |")
if rt is not None:
    cells, ups = [], []
    for mode in modes:
        text, d = against(rt, "p99_ms", mode, rel=False)
        cells.append(text)
        if d is not None:
            ups.append(d)
    met = "-" if not ups else ("yes" if max(ups) < AIM_P99_INCREASE_MS else "no")
    print(f"| real-time latency p99 (ms) | {' | '.join(cells)} | increase < "
          f"{AIM_P99_INCREASE_MS:g} ms | {met} |")
    cells = [f"{med(rt[m]['bridge_pct']):.1f}" if med(rt[m]["bridge_pct"]) is not None else "-"
             for m in modes]
    print(f"| bridge CPU in real time (% of a core) | {' | '.join(cells)} | - | - |")
if extra_us is not None:
    print(f"one publish costs the publisher {extra_us * 1e6:+.1f} us of CPU for the bridge's "
          "reader (an app watching)")
print(f"\nbench_live took {time.monotonic() - t_start:.0f} s of wall time; {load()}")
