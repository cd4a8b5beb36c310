"""Helpers of the study tests. Real dask clusters: a ``dask scheduler`` and ``dask worker``
processes on 127.0.0.1 with free ports (or in the namespaces of scripts/netns.sh)."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
DASK = shutil.which("dask") or str(Path(sys.executable).parent / "dask")


def free_port(host="127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def wait_for(cond, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def stop(proc, sig=signal.SIGTERM, timeout_s=10):
    """End one process we started, by its PID; SIGKILL if it does not go."""
    if proc.poll() is None:
        try:
            os.kill(proc.pid, sig)
            proc.wait(timeout=timeout_s)
        except (subprocess.TimeoutExpired, ProcessLookupError):
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=timeout_s)


class Cluster:
    """A scheduler and named workers as separate processes (``prefix`` runs each in a netns)."""

    def __init__(self, tmp: Path, env: dict, host="127.0.0.1"):
        self.tmp, self.env, self.host = tmp, env, host
        self.procs = []
        self.workers = {}
        self.address = None

    def _spawn(self, args, log, netns=None):
        cmd = (["ip", "netns", "exec", netns] if netns else []) + args
        f = open(self.tmp / log, "w")
        p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=self.env,
                             cwd=str(self.tmp))
        self.procs.append(p)
        return p

    def scheduler(self, netns=None):
        port = free_port(self.host) if netns is None else 18786 + os.getpid() % 1000
        self.address = f"tcp://{self.host}:{port}"
        self._spawn([DASK, "scheduler", "--host", self.host, "--port", str(port),
                     "--no-dashboard"], "scheduler.log", netns)
        return self.address

    def worker(self, name, host="127.0.0.1", netns=None):
        p = self._spawn([DASK, "worker", self.address, "--name", name, "--nthreads", "1",
                         "--nworkers", "1", "--no-nanny", "--no-dashboard", "--host", host],
                        f"{name}.log", netns)
        self.workers[name] = p
        return p

    def wait_workers(self, n, timeout_s=90):
        from distributed import Client
        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=timeout_s)
            return {w["name"]: a for a, w in c.scheduler_info(n_workers=-1)["workers"].items()}

    def close(self):
        for p in reversed(self.procs):
            stop(p)

    def log(self, name):
        return (self.tmp / name).read_text()[-3000:]


def small_study(path: Path, *, values=(20.0, 30.0, 45.0, 60.0), seeds=(1, 2, 3, 4),
                max_time_s=60.0, name="small") -> Path:
    """A short study: L1 + MRS on lab2 (a 0.5 m square), L2 x seeds."""
    doc = {"name": name, "profile": "lab2",
           "fixed": {"controller.law": "l1", "controller.handling": "mrs",
                     "guidance.size_m": 0.5},
           "axes": {"controller.l1.l2": {"values": list(values)}},
           "seeds": list(seeds), "max_time_s": max_time_s,
           "metrics": ["iae", "iaew", "iadc", "energy", "iae_truth", "completed", "sim_time_s"],
           "reference": True}
    path.write_text(yaml.safe_dump(doc))
    return path


def study_cmd(study, out, *extra, plots=False):
    return [sys.executable, "-m", "csad_bringup.study", "--study", str(study), "--out",
            str(out), "--no-progress", *([] if plots else ["--no-plots"]), *extra]


def complete_rows(path: Path) -> list[str]:
    """The whole data lines of a result table (a line being written is not counted)."""
    if not path.exists():
        return []
    raw = path.read_bytes()
    return raw[:raw.rfind(b"\n") + 1].decode().splitlines()[1:]


METRIC_COLS = ("key", "case", "seed", "controller.l1.l2", "iae", "iaew", "iadc", "energy",
               "iae_truth", "completed", "sim_time_s", "status")


def by_key(path: Path) -> dict:
    import csv
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)), "a key is in the table twice"
    return {r["key"]: tuple(r[c] for c in METRIC_COLS) for r in rows}
