"""Study engine throughput: runs per minute against workers, the scheduler's overhead per task,
and the client's cost of writing a result.

    python benchmarks/bench_study.py [--runs 40] [--max-time 20] [--workers 1,2] [--batch 1,8]

* runs/min: a study of ``--runs`` short twin runs (``--max-time`` simulated seconds each) on a
  LocalCluster of 1 and 2 worker processes (the cluster started beforehand, not timed), with
  ``--batch`` runs per task;
* overhead: no-op tasks through the same scheduler (submit, run, gather), per task;
* writing: one row appended and fsynced to a result table (the client does it for each result).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml


def study_file(path: Path, runs: int, max_time: float) -> Path:
    seeds = list(range(1, runs + 1))
    path.write_text(yaml.safe_dump({
        "name": "bench", "profile": "lab2", "max_time_s": max_time, "seeds": seeds,
        "fixed": {"controller.law": "l1", "controller.handling": "mrs"}}))
    return path


def overhead(client, n: int, batch: int) -> float:
    from csad_bringup.study_run import noop
    items = [list(range(batch))] * n
    t0 = time.perf_counter()
    futs = [client.submit(noop, it, pure=False) for it in items]
    client.gather(futs)
    return (time.perf_counter() - t0) / n


def write_cost(tmp: Path, n: int = 200) -> tuple[float, float]:
    from csad_bringup.study_table import ResultTable, columns
    t = ResultTable(tmp / "w.csv", columns(["controller.l1.l2"], ["iae", "iaew", "iadc"]))
    row = {"case": "", "seed": 1, "controller.l1.l2": 45.2, "iae": 47.55, "iaew": 308.38,
           "iadc": 128.14, "status": "ok", "wall_s": 1.18, "worker": "tcp://127.0.0.1:1",
           "error": ""}
    t0 = time.perf_counter()
    for i in range(n):
        t.append(dict(row, key=f"a{i}"))
    one = (time.perf_counter() - t0) / n
    t0 = time.perf_counter()
    for i in range(n // 10):
        t.append_many([dict(row, key=f"b{i}_{j}") for j in range(10)])
    ten = (time.perf_counter() - t0) / n
    return one, ten


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--max-time", type=float, default=20.0)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--batch", default="1,8")
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    from csad_bringup.study import load_study, run_study
    from csad_bringup.study_run import code_version
    # the workers inherit the client's code version: sources edited while the benchmark runs
    # would otherwise make them refuse every run
    os.environ["CSAD_STUDY_CODE_VERSION"] = code_version()
    tmp = Path(tempfile.mkdtemp(prefix="bench_study_"))
    spec = load_study(str(study_file(tmp / "bench.yaml", args.runs, args.max_time)))
    one, ten = write_cost(tmp)
    print(f"result row appended + fsync: {one * 1e3:.2f} ms; in batches of 10: "
          f"{ten * 1e3:.2f} ms per row")
    print(f"{args.runs} runs of {args.max_time:.0f} s simulated (lab2, L1 + MRS), "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    print("| workers | batch | wall (s) | runs/min | run (s, mean on the worker) | "
          "no-op task overhead (ms) |")
    print("|---|---|---|---|---|---|")
    for nw in [int(x) for x in args.workers.split(",")]:
        cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None, silence_logs=40)
        client = Client(cluster)
        try:
            overhead(client, 20, 1)                      # warm up
            ov = statistics.median(overhead(client, 200, 1) for _ in range(3))
            for b in [int(x) for x in args.batch.split(",")]:
                out = tmp / f"w{nw}_b{b}"
                s = run_study(spec, out, scheduler=cluster.scheduler_address, batch=b,
                              show_progress=False, plots=False, say=lambda *a, **k: None)
                from csad_bringup.study_table import read_rows
                walls = [r["wall_s"] for r in read_rows(out / "results.csv")]
                if s["lost"] or not walls:
                    print(f"| {nw} | {b} | lost {s['lost']} runs |", flush=True)
                    continue
                print(f"| {nw} | {b} | {s['wall_s']:.2f} | {60 * args.runs / s['wall_s']:.0f} | "
                      f"{statistics.fmean(walls):.3f} | {ov * 1e3:.2f} |", flush=True)
        finally:
            client.close()
            cluster.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
