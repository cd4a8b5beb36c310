"""The start of a lockstep run under CPU load: is every recorded topic in the bag from t = 0?

The start barrier (docs/LOCKSTEP.md section 1) must hold when discovery is slow: a writer can
match a reader seconds before the reader matches the writer, and the reader drops what comes
between (a fresh-clone CI run lost the first 7 s of estimates to the bag that way; the fix is
``/recorder/matched``). This runs ``scripts/run_4corner.sh`` ``--runs`` times per profile (lab2
short, and six thrusters with the allocator) on a ``--size`` m square while ``--spinners``
processes spin on the CPU, and prints per run:

- the script's exit status and whether the bag agreed with the live summary;
- the barrier's wall time (the plant's "plant ready" to "graph ready" log lines);
- the topics whose first message in the bag is logged after ``--late-s`` (simulated), each
  with its first log time (none expected: every stamped data topic starts at t = 0).

Run: python benchmarks/bench_start_under_load.py [--runs 3] [--spinners 2] [--size 0.25]
        [--profiles short,six] [--late-s 0.05]
(about 100 s a run on 2 cores with two spinners).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PROFILES = {"short": ROOT / "config/profiles/lab2.yaml",
            "six": ROOT / "tests/thrusters/lab2_six.yaml"}
#: topics published once or rarely (not from the first sample on)
RARE = ("/csad/ready", "/csad/guidance/leg", "/csad/guidance/complete", "/csad/metrics",
        "/csad/metrics/complete", "/diagnostics")


def first_log_times(bag: Path) -> dict:
    """topic -> the log time (s) of its first message in the bag."""
    from csad_common.bag import BagReader
    first = {}
    for m in BagReader(bag).messages():
        first.setdefault(m.topic, m.t_ns / 1e9)
    return first


def barrier_s(plant_log: Path):
    text = plant_log.read_text()
    a = re.search(r"\[(\d+\.\d+)\] \[[^]]*plant\]: plant ready", text)
    b = re.search(r"\[(\d+\.\d+)\] \[[^]]*plant\]: (graph ready|starting after)", text)
    return (float(b.group(1)) - float(a.group(1))) if a and b else None


def one_run(profile: Path, size_m: float, spinners: int, late_s: float, work: Path, name: str):
    prof = yaml.safe_load(profile.read_text())
    prof["/**/guidance"]["ros__parameters"]["size_m"] = size_m
    pfile = work / f"{name}.yaml"
    pfile.write_text(yaml.safe_dump(prof))
    out = work / name
    spin = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(spinners)]
    t0 = time.monotonic()
    try:
        r = subprocess.run(["bash", str(ROOT / "scripts/run_4corner.sh"), "--profile", str(pfile),
                            "--out", str(out), "--no-plots"], capture_output=True, text=True,
                           timeout=900)
    finally:
        for p in spin:
            p.kill()
            p.wait()
    wall = time.monotonic() - t0
    agrees = "agrees with the live summary" in r.stdout
    late = {}
    if (out / "bag").is_dir():
        late = {t: v for t, v in first_log_times(out / "bag").items()
                if v > late_s and t not in RARE}
    b = barrier_s(out / "logs" / "plant.log") if (out / "logs" / "plant.log").is_file() else None
    return {"rc": r.returncode, "agrees": agrees, "barrier_s": b, "late": late, "wall_s": wall,
            "tail": (r.stdout + r.stderr)[-1500:]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--spinners", type=int, default=2)
    ap.add_argument("--size", type=float, default=0.25)
    ap.add_argument("--profiles", default="short,six")
    ap.add_argument("--late-s", type=float, default=0.05)
    a = ap.parse_args(argv)
    names = [p for p in a.profiles.split(",") if p]
    unknown = [p for p in names if p not in PROFILES]
    if unknown:
        ap.error(f"unknown profile(s) {', '.join(unknown)}; known: {', '.join(PROFILES)}")
    work = Path(tempfile.mkdtemp(prefix="bench_start_"))
    print(f"{a.runs} run(s) per profile ({', '.join(names)}), {a.spinners} CPU spinner(s), "
          f"{a.size} m square; load average {os.getloadavg()[0]:.1f}; runs in {work}",
          flush=True)
    bad = 0
    t_all = time.monotonic()
    for k in range(1, a.runs + 1):
        for name in names:
            res = one_run(PROFILES[name], a.size, a.spinners, a.late_s, work, f"{name}{k}")
            ok = res["rc"] == 0 and res["agrees"] and not res["late"]
            bad += not ok
            b = "-" if res["barrier_s"] is None else f"{res['barrier_s']:.2f} s"
            late = ", ".join(f"{t} at {v:.2f} s" for t, v in sorted(res["late"].items())) or \
                "none"
            print(f"  {name}{k}: exit {res['rc']}, bag agrees with live: "
                  f"{'yes' if res['agrees'] else 'NO'}, barrier {b}, topics starting late: "
                  f"{late}; {res['wall_s']:.0f} s", flush=True)
            if not ok:
                print("    " + res["tail"].replace("\n", "\n    "), flush=True)
    print(f"{a.runs * len(names) - bad} of {a.runs * len(names)} runs complete from t = 0; "
          f"{time.monotonic() - t_all:.0f} s", flush=True)
    if not bad:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
