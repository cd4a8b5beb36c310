"""scripts/run_4corner.sh against bad input: hostile file names, bad options, bad profiles, a bag
that does not reproduce the run; the progress line; `twin` with a bad profile; a node that fails
in its constructor; the shared-memory files of killed nodes."""
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "run_4corner.sh"
HELPERS = ROOT / "scripts" / "run_helpers.py"
SIX = ROOT / "tests" / "thrusters" / "lab2_six.yaml"

# every test here runs the script, ros2 run or DDS processes
pytestmark = pytest.mark.system


def script_env(**extra):
    """The environment of a user's shell: the script chooses its own domain."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    env.update(extra)
    return env


def run_script(*args, cwd=None, timeout=120, **kw):
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=script_env(), **kw)


def short_profile(path: Path, size_m: float = 0.25, base: Path = ROOT / "config/profiles/lab2.yaml"
                  ) -> Path:
    prof = yaml.safe_load(base.read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = size_m
    path.write_text(yaml.safe_dump(prof))
    return path


def one_line_error(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in r.stderr, r.stderr
    assert len(lines) == 1, r.stderr
    return lines[0]


# ------------------------------------------------------------------ options and profiles
def test_bad_options_are_refused_in_one_line():
    r = run_script("--timeout", "abc")
    assert r.returncode == 2
    assert "--timeout 'abc': expected a positive whole number of seconds" in one_line_error(r)
    r = run_script("--timeout", "0")
    assert r.returncode == 2 and "--timeout '0'" in r.stderr
    r = run_script("--controller")
    assert r.returncode == 2
    assert "option --controller needs a value" in r.stderr
    assert "unbound variable" not in r.stderr
    r = run_script("--seed", "x1")
    assert r.returncode == 2 and "--seed 'x1'" in r.stderr


def test_missing_profiles_are_named_as_given(tmp_path):
    missing = tmp_path / "no" / "such.yaml"
    r = run_script("--profile", str(missing))
    assert r.returncode == 2
    assert f"profile file '{missing}' does not exist" in one_line_error(r)
    assert ".yaml.yaml" not in r.stderr
    r = run_script("--profile", "nope")
    assert r.returncode == 2
    assert ("unknown profile 'nope'; expected one of lab1, lab2, nominal, thesis_sim or a "
            ".yaml file") in one_line_error(r)


def test_a_malformed_profile_gives_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/plant:\n  ros__parameters: {seed: [1,\n")
    r = run_script("--profile", str(bad))
    assert r.returncode == 2
    line = one_line_error(r)
    assert line.startswith(f"run_4corner: profile {bad}: ") and "not valid YAML" in line
    bad.write_text("/**/plant:\n  ros__parameters:\n    dynamics: {rate_hz: -5.0}\n")
    r = run_script("--profile", str(bad))
    assert r.returncode == 2
    assert "rate_hz" in one_line_error(r)


def test_twin_with_an_unknown_profile_says_so_in_one_line():
    r = subprocess.run(["ros2", "run", "csad_bringup", "twin", "--profile", "nope"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert one_line_error(r).startswith("twin: unknown profile 'nope'")


def test_a_node_that_fails_in_its_constructor_is_named():
    r = subprocess.run(["ros2", "run", "csad_guidance", "four_corner", "--ros-args", "-p",
                        "size_m:=-1.0"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert "[guidance] fatal: " in r.stderr and "size_m" in r.stderr, r.stderr
    assert "[node]" not in r.stderr


# ------------------------------------------------------------------ runs
def _no_injection_marks(*dirs):
    return [p for d in dirs for p in Path(d).glob("pwned*")]


def test_hostile_file_names_run_no_code_and_the_progress_line(tmp_path):
    """A profile and a run directory whose names are Python code: the values reach Python as
    arguments, never as code (the old script ran `id` from such a name)."""
    work = tmp_path / "w"
    work.mkdir()
    name = "p'+str(__import__('os').system('touch pwned_p'))+'.yaml"
    pfile = short_profile(work / name)
    out = work / "r'+str(__import__('os').system('touch pwned_r'))+'"
    r = run_script("--profile", str(pfile), "--out", str(out), "--no-plots", cwd=work,
                   timeout=600)
    assert not _no_injection_marks(work, ROOT, tmp_path), "code from a file name ran"
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "test complete at t = " in r.stdout
    assert "agrees with the live summary" in r.stdout
    assert json.loads((out / "summary.json").read_text())["completed"] is True
    # the progress line: the leg once, then the plant's simulated time and real-time factor
    prog = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("[")]
    assert prog, r.stdout
    pat = re.compile(r"^\s*\[\d+ s\] leg \d+ of \d+ \| t = \d+ s simulated, "
                     r"real-time factor \d+\.\dx$")
    assert any(pat.match(ln) for ln in prog), prog
    for ln in prog:
        assert ln.count("leg ") == 1, ln
    # the commands came from the graph's description; lab2 runs six thrusters: the allocator
    cmds = (out / "logs" / "commands.sh").read_text()
    assert "csad_plant plant" in cmds and "csad_thrusters allocator" in cmds


def test_six_thrusters_start_the_allocator_and_the_barrier_waits_for_it(tmp_path):
    """Issue 17: a profile whose plant has six thrusters: the script starts the allocator (the
    graph's description adds it), the plant's start barrier waits for its announcement, and
    the run completes with the bag reproducing the live metrics and the per-thruster plot."""
    pfile = short_profile(tmp_path / "six.yaml", base=SIX)
    out = tmp_path / "run"
    r = run_script("--profile", str(pfile), "--out", str(out), timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "agrees with the live summary" in r.stdout
    logs = out / "logs"
    cmds = [shlex.split(ln) for ln in (logs / "commands.sh").read_text().splitlines()]
    assert ["ros2", "run", "csad_thrusters", "allocator"] in [c[:4] for c in cmds]
    (plant,) = [c for c in cmds if c[2:4] == ["csad_plant", "plant"]]
    (ready,) = [a.split(":=", 1)[1] for a in plant if a.startswith("node.wait_ready:=")]
    assert "allocator" in ready.split(",")
    # the barrier saw the allocator's announcement before step 0
    (line,) = [ln for ln in (logs / "plant.log").read_text().splitlines()
               if "graph ready: " in ln][:1]
    assert "/csad/allocator" in line.split("graph ready: ", 1)[1].split(", ")
    assert (logs / "allocator.log").stat().st_size > 0
    s = json.loads((out / "summary.json").read_text())
    assert s["completed"] is True
    assert f"thruster plot: {out}/thrusters.png" in r.stdout
    assert (out / "thrusters.png").stat().st_size > 1000


def test_a_bag_that_disagrees_with_the_live_metrics_fails_the_run(tmp_path):
    pfile = short_profile(tmp_path / "short.yaml")
    out = tmp_path / "run"
    p = subprocess.Popen(["bash", str(SCRIPT), "--profile", str(pfile), "--out", str(out),
                          "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=script_env())
    summary = out / "summary.json"
    deadline = time.monotonic() + 300
    tampered = False
    while time.monotonic() < deadline and p.poll() is None:
        try:
            s = json.loads(summary.read_text())
        except (OSError, ValueError):
            time.sleep(0.01)
            continue
        # the live summary no longer matches what was recorded
        s["metrics"]["total"]["iae"] = s["metrics"]["total"]["iae"] * 2.0 + 1.0
        tmp = summary.with_suffix(".tmp")
        tmp.write_text(json.dumps(s))
        tmp.replace(summary)
        tampered = True
        break
    stdout, stderr = p.communicate(timeout=300)
    assert tampered, stdout[-2000:] + stderr[-2000:]
    assert "DISAGREES" in stderr, stdout[-2000:] + stderr[-2000:]
    assert "does not reproduce the live metrics" in stderr
    assert p.returncode == 4


# ------------------------------------------------------------------ shared memory
def _owned_segments(pid):
    """The Fast DDS segments ``pid`` owns: it holds the flock on their ``_el`` files."""
    inodes = set()
    with open("/proc/locks") as fh:
        for line in fh:
            parts = line.split()
            if len(parts) > 5 and parts[4] == str(pid):
                inodes.add(int(parts[5].split(":")[2]))
    out = set()
    for name in os.listdir("/dev/shm"):
        if name.startswith("fastrtps_") and name.endswith("_el"):
            try:
                if os.stat(f"/dev/shm/{name}").st_ino in inodes:
                    out.add(name[:-3])
            except OSError:
                pass
    return out


NODE = ("import rclpy, time\nfrom std_msgs.msg import String\nrclpy.init()\n"
        "n = rclpy.create_node('shm_probe')\np = n.create_publisher(String, 'shm_probe', 10)\n"
        "print('up', flush=True)\ntime.sleep(600)\n")


def test_shared_memory_of_killed_nodes_is_removed_and_live_ones_kept():
    dead = subprocess.Popen([sys.executable, "-c", NODE], stdout=subprocess.PIPE, text=True)
    live = subprocess.Popen([sys.executable, "-c", NODE], stdout=subprocess.PIPE, text=True)
    try:
        assert dead.stdout.readline().strip() == "up"
        assert live.stdout.readline().strip() == "up"
        time.sleep(2.5)          # older than the cleaner's minimum age
        # its participant's segments (a port segment can be taken over by a live process)
        own = {f for f in _owned_segments(dead.pid) if not f.startswith("fastrtps_port")}
        theirs = _owned_segments(live.pid)
        assert own and theirs, "no segment of their own (is SHM off?)"
        dead.send_signal(signal.SIGKILL)
        dead.wait(timeout=10)
        time.sleep(1.5)          # its segments untouched for longer than the minimum age
        left = {f for f in own if os.path.exists(f"/dev/shm/{f}")}
        assert left == own                     # Fast DDS leaves them behind
        r = subprocess.run([sys.executable, str(HELPERS), "shm-clean"], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert not {f for f in own if os.path.exists(f"/dev/shm/{f}")}
        assert all(os.path.exists(f"/dev/shm/{f}") for f in theirs)   # in use: kept
        assert "removed" in r.stdout
    finally:
        for p in (dead, live):
            if p.poll() is None:
                p.kill()
                p.wait()


def test_live_starts_the_view_and_prints_its_address(tmp_path):
    pfile = short_profile(tmp_path / "short.yaml")
    out = tmp_path / "run"
    r = run_script("--profile", str(pfile), "--out", str(out), "--no-plots", "--live-port",
                   "0", timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    m = re.search(r"^live view: ws://127\.0\.0\.1:(\d+) ", r.stdout, re.M)
    assert m and int(m.group(1)) > 0, r.stdout
    # served from the recorder's process (record --live): no bridge process of its own
    assert "recorder: ws://127.0.0.1:" in (out / "logs" / "recorder.log").read_text()
    assert not (out / "logs" / "live.log").exists()
    assert "agrees with the live summary" in r.stdout
    r = run_script("--live-port", "x")
    assert r.returncode == 2 and "--live-port 'x'" in r.stderr


def test_a_live_view_that_cannot_start_is_said_and_the_run_goes_on(tmp_path):
    """The port is taken: the recorder says why at once, records, and the run completes."""
    import socket
    pfile = short_profile(tmp_path / "short.yaml")
    out = tmp_path / "run"
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        r = run_script("--profile", str(pfile), "--out", str(out), "--no-plots", "--live-port",
                       str(port), timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "live view did not report an address" in r.stderr
    log = (out / "logs" / "recorder.log").read_text()
    assert "live view: cannot start" in log
    assert "agrees with the live summary" in r.stdout
