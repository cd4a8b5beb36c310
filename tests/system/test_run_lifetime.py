"""Issue 10 item 12: the nodes of a run end with scripts/run_4corner.sh, even when the script is
killed with SIGKILL (nothing can trap it): PR_SET_PDEATHSIG in the ros2 run shim and its child,
and a parent watchdog in every node (csad_common.spin.watch_parent)."""
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.system


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _children():
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    out.setdefault(int(fh.read().rsplit(")", 1)[1].split()[1]), []).append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _descendants(pid):
    kids, out, todo = _children(), [], [pid]
    while todo:
        p = todo.pop()
        for c in kids.get(p, []):
            out.append(c)
            todo.append(c)
    return out


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _wait_gone(pids, timeout):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        left = [p for p in pids if _alive(p)]
        if not left:
            return []
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


def test_sigkill_of_the_run_script_ends_every_node(tmp_path):
    prof = yaml.safe_load((ROOT / "config/profiles/lab2.yaml").read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = 2.0
    pfile = tmp_path / "p.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    script = subprocess.Popen(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile",
                               str(pfile), "--out", str(tmp_path / "run"), "--no-plots"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                              start_new_session=True)
    nodes = []
    try:
        # the processes the script starts: the graph's description
        from csad_bringup.pipeline import describe
        pipe = describe(str(pfile), run_dir=str(tmp_path / "run"))
        want = tuple(f"{n.package}/{n.executable}" for n in pipe.nodes)
        assert "csad_plant/plant" in want and "csad_metrics/record" in want
        t_end = time.monotonic() + 180
        while time.monotonic() < t_end:
            pids = _descendants(script.pid)
            lines = {p: _cmdline(p) for p in pids}
            if all(any(w in c for c in lines.values()) for w in want):
                break
            time.sleep(0.2)
        else:
            pytest.fail(f"the run did not start its nodes: {lines}")
        time.sleep(2.0)                                   # the run is under way
        nodes = [p for p in _descendants(script.pid) if "ros2 run" in _cmdline(p)
                 or any(w in _cmdline(p) for w in want)]
        assert len(nodes) >= 2 * len(want)                # a shim and a node each
        script.send_signal(signal.SIGKILL)
        script.wait(timeout=10)
        left = _wait_gone(nodes, 20.0)
        assert not left, [(p, _cmdline(p)) for p in left]
    finally:
        if script.poll() is None:
            script.kill()
        for p in nodes:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


def test_a_node_ends_when_the_process_it_watches_ends():
    """Without the shim's PR_SET_PDEATHSIG (e.g. the real ros2cli in between): the node's own
    watchdog on CSAD_PARENT_PID."""
    parent = subprocess.Popen(["sleep", "600"])
    node = subprocess.Popen(["ros2", "run", "csad_guidance", "four_corner"],
                            env=dict(os.environ, CSAD_PARENT_PID=str(parent.pid)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(3.0)
        assert node.poll() is None                        # the watched process lives: it runs
        kids = _descendants(node.pid)
        parent.kill()
        parent.wait()
        node.wait(timeout=20)
        assert not _wait_gone(kids, 10.0)
    finally:
        for p in (parent, node):
            if p.poll() is None:
                p.kill()
