"""``ros2 run csad_bringup study --study NAME|FILE [--scheduler tcp://HOST:PORT] [--jobs N]
[--out DIR] [--batch B] [--seeds N|a,b,c] [--max-time S] [--only TEXT] [--profile P]
[--serial]``: a study on dask.distributed.

Runs every configuration of a study file (``config/studies/NAME.yaml``; ``thesis`` is the
thesis campaign of ``campaign.py``, ``l2`` its Table 4.5) with the offline twin, on a
LocalCluster of N worker processes (default: the cores) or on the cluster of ``--scheduler``
(workers started with ``dask worker tcp://HOST:PORT`` where the workspace is sourced). Results
stream to ``DIR/results.csv`` as they finish, one row per run key (a hash of the run's resolved
configuration and the code version): the same command again recomputes nothing already there.
At the end: ``pareto.png`` (IAE, IAEW, IADC; the thesis' choice marked), ``sensitivity_*.png``
(one per axis), ``best_profile.yaml`` (for ``scripts/run_4corner.sh --profile``), ``study.md``
and ``study.json``; ``--confirm-dds`` re-runs the best configuration through the DDS graph.

``--study thruster-failure`` (``study_failure.py``): each of CSAD's six thrusters lost mid-leg,
per law, and the baseline; ``thruster_failure.md`` (excursion, recovery, completion, IAE,
energy per law and thruster) and ``thruster_failure_paths.png`` instead of the Pareto report.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from csad_common.cli import user_args
from csad_model.config import ConfigError

from . import study_pareto, study_spec
from .profiles import profile_path
from .study_run import code_version, execute, resolve, run_key
from .study_table import ResultTable, columns, read_rows


def load_study(name: str, *, seeds=None, max_time_s=None, only=None,
               profile=None) -> study_spec.StudySpec:
    """A study by name (``thesis``, ``l2``, ``thruster-failure``, a file in config/studies) or
    path, with the command's overrides of its seeds, run length, cases and base profile
    (``profile``: every case runs on it)."""
    if name == "thruster-failure":
        from .study_failure import failure_spec
        spec = failure_spec(profile or "lab2")
        profile = None
    elif name in ("thesis", "l2"):
        from .study_thesis import l2_spec, thesis_spec
        spec = thesis_spec() if name == "thesis" else l2_spec()
    else:
        spec = study_spec.load(study_spec.study_path(name))
    if profile is not None:
        profile_path(profile)                    # refused with the names known if unknown
        spec = replace(spec, profile=profile,
                       cases=tuple(replace(c, profile=profile) for c in spec.cases))
    if seeds is not None:
        spec = replace(spec, seeds=tuple(seeds))
    if max_time_s is not None:
        spec = replace(spec, max_time_s=float(max_time_s))
    if only:
        if not spec.cases:
            raise ConfigError(f"--only: study {spec.name} has no cases")
        keep = tuple(c for c in spec.cases if only in c.label)
        if not keep:
            raise ConfigError(f"--only '{only}' matches none of the cases "
                              f"{', '.join(c.label for c in spec.cases)}")
        spec = replace(spec, cases=keep)
    return spec


class Plan:
    """A study's runs, resolved and keyed, before anything is computed."""

    def __init__(self, spec: study_spec.StudySpec):
        self.spec = spec
        self.code = code_version()
        self.log_options = spec.log_options()
        self.runs = study_spec.expand(spec)
        # the resolved profiles are not kept (a million runs' worth would not fit in memory):
        # item() resolves a run again when it is sent
        self.keys = []
        for run in self.runs:
            try:
                prof = resolve(run)
            except ConfigError as exc:
                where = f"case {run.case}, " if run.case else ""
                raise ConfigError(f"study {spec.name}: {where}point {run.point}: {exc}") from None
            self.keys.append(run_key(prof, spec.max_time_s, self.code, self.log_options))
        self.first = {}                                  # key -> index of its first run
        for i, k in enumerate(self.keys):
            self.first.setdefault(k, i)
        self.axis_names = [a.name for a in spec.axes]
        self.columns = columns(self.axis_names, spec.metrics)

    def item(self, key):
        i = self.first[key]
        return (key, resolve(self.runs[i]), self.spec.max_time_s)

    def describe(self, row: dict) -> dict:
        """A worker's result row with the run's case, seed and axis values."""
        run = self.runs[self.first[row["key"]]]
        out = dict(row)
        out.update(case=run.case, seed=run.seed)
        for a in self.axis_names:
            out[a] = run.point.get(a)
        return out


class Progress:
    """Runs done, failed, rate and time left, on a tqdm bar (or plain lines without a tty)."""

    def __init__(self, total: int, enabled: bool = True):
        self.total, self.done, self.failed = total, 0, 0
        self.t0 = time.monotonic()
        self.bar = None
        if enabled and total:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="run", dynamic_ncols=True, file=sys.stderr,
                            mininterval=0.5)

    def update(self, rows):
        for r in rows:
            self.done += 1
            self.failed += r.get("status") != "ok"
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed {self.failed}", refresh=False)
            self.bar.update(len(rows))

    def close(self):
        if self.bar is not None:
            self.bar.close()

    @property
    def rate_per_min(self) -> float:
        dt = time.monotonic() - self.t0
        return 60.0 * self.done / dt if dt > 0 else 0.0


def _batches(keys, size):
    return [keys[i:i + size] for i in range(0, len(keys), size)]


def make_client(scheduler: str | None, jobs: int):
    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout="20s"), None
    cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def compute(plan: Plan, table: ResultTable, todo: list, *, scheduler=None, jobs=1, batch=1,
            serial=False, progress=None, say=print) -> dict:
    """Run the keys ``todo``; every result row is written by this process, once per key."""
    stats = {"computed": 0, "failed": 0, "lost": 0}
    metrics = list(plan.spec.metrics)

    def take(rows):
        for r in rows:
            path = r.pop("path", None)
            if path is not None:
                # beside the table, before its row: a row in the table has its path
                import numpy as np
                (table.path.parent / "paths").mkdir(exist_ok=True)
                np.save(table.path.parent / "paths" / f"{r['key']}.npy", path)
        rows = [plan.describe(r) for r in rows]
        new = table.append_many(rows)
        stats["computed"] += new
        stats["failed"] += sum(r["status"] != "ok" for r in rows)
        if progress is not None:
            progress.update(rows)

    if serial:
        for group in _batches(todo, batch):
            take(execute([plan.item(k) for k in group], metrics, plan.code, plan.log_options))
        return stats
    from distributed import as_completed
    client, cluster = make_client(scheduler, jobs)
    try:
        # a window of tasks in flight (a few per worker thread), not the whole study: the
        # scheduler holds thousands of runs' configurations otherwise
        pending = iter(_batches(todo, batch))
        futures = {}
        done = as_completed()

        def window():
            return max(8, 4 * sum(client.nthreads().values()))

        def submit_next():
            group = next(pending, None)
            if group is None:
                return False
            fut = client.submit(execute, [plan.item(k) for k in group], metrics, plan.code,
                                plan.log_options, key=f"study-{group[0]}-{len(group)}",
                                pure=False, retries=1)
            futures[fut] = group
            done.add(fut)
            return True

        size = window()
        while len(futures) < size and submit_next():
            pass
        for n, fut in enumerate(done, 1):
            group = futures.pop(fut)
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the runs stay to do
                stats["lost"] += len(group)
                say(f"lost {len(group)} run(s) to {type(exc).__name__}: {exc}; "
                    "the same command runs them again")
                rows = None
            if rows is not None:
                take(rows)
            fut.release()
            if n % 64 == 0:
                size = window()          # workers may have joined or left
            while len(futures) < size and submit_next():
                pass
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return stats


def finish(plan: Plan, table_path: Path, out: Path, *, plots=True) -> dict:
    spec = plan.spec
    rows = {r["key"]: r for r in read_rows(table_path)}
    if spec.report == "failure":
        from .study_failure import finish as failure_finish
        return failure_finish(plan, rows, out, plots=plots)
    configs = study_pareto.group(plan.runs, plan.keys, rows)
    res = study_pareto.analyse(configs, mark_label=spec.mark, weights=spec.best_weights)
    lines = [f"# study {spec.name}", "", spec.description, "",
             f"code version {plan.code}; {len(plan.runs)} runs, {len(plan.first)} distinct; "
             f"{len(res.usable)} of {len(configs)} configurations usable (every seed "
             "completed without error)", "",
             "| configuration | seeds ok | IAE | IAEW | IADC | Pareto |",
             "|---|---|---|---|---|---|"]
    front = {res.usable[k] for k in res.front}
    for i, c in enumerate(configs):
        vals = [c.mean(m) for m in study_pareto.OBJECTIVES]
        tag = ("best" if i == res.best else "front" if i in front else "")
        if i == res.mark:
            tag = (tag + ", thesis' choice").strip(", ")
        lines.append(f"| {c.label} | {len(c.rows)}/{len(c.seeds)} | " + " | ".join(
            "-" if v is None else f"{v:.2f}" for v in vals) + f" | {tag} |")
    summary = {"study": spec.name, "code": plan.code, "runs": len(plan.runs),
               "distinct": len(plan.first), "configurations": len(configs),
               "usable": len(res.usable), "front": [configs[res.usable[k]].label
                                                     for k in res.front]}
    if res.best is not None:
        best = configs[res.best]
        base = profile_path(best.profile)
        bp = out / "best_profile.yaml"
        # run_4corner.sh sets the law and the handling itself (default l1, mrs): pass them
        ctl = resolve(plan.runs[next(i for i, r in enumerate(plan.runs) if r.case == best.case
                                     and r.point == best.point)]).controller
        dds_args = ["--profile", str(bp), "--controller", ctl.law, "--handling", ctl.handling,
                    "--seed", str(best.seeds[0])]
        study_pareto.write_profile(
            bp, base, best.flat,
            f"study {spec.name}: the best configuration ({best.label}); mean over seeds "
            f"{', '.join(map(str, best.seeds))}: IAE {best.mean('iae'):.3f}, IAEW "
            f"{best.mean('iaew'):.3f}, IADC {best.mean('iadc'):.3f}\n"
            f"through the DDS graph: scripts/run_4corner.sh {' '.join(dds_args)} "
            f"--out runs/best_{spec.name}")
        summary["best"] = {"label": best.label, "profile": str(bp), "run_4corner": dds_args,
                           **{m: best.mean(m) for m in study_pareto.OBJECTIVES}}
        lines += ["", f"best (least weighted sum {spec.best_weights} of IAE, IAEW, IADC over "
                  f"{'the thesis choice' if res.mark in res.usable else 'the medians'}): "
                  f"{best.label}, written to {bp}"]
    if plots:
        if res.points:
            study_pareto.plot_pareto(res, out / "pareto.png", f"study {spec.name}")
        for a in plan.axis_names:
            study_pareto.plot_sensitivity(res, a, out / f"sensitivity_{a}.png",
                                          f"study {spec.name}: {a}")
    (out / "study.md").write_text("\n".join(lines) + "\n")
    summary["table_md"] = "\n".join(lines)
    return summary


def run_study(spec: study_spec.StudySpec, out: Path, *, scheduler=None, jobs=None, batch=1,
              serial=False, show_progress=True, plots=True, retry_failed=False,
              say=print) -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = Plan(spec)
    table = ResultTable(out / "results.csv", plan.columns)
    distinct = list(plan.first)
    if retry_failed:
        n = table.forget(k for k in distinct if k in table.done
                         and table.done[k]["status"] != "ok")
        say(f"--retry-failed: {n} run(s) that raised will run again", flush=True)
    already = [k for k in distinct if k in table.done]
    todo = [k for k in distinct if k not in table.done]
    say(f"study {spec.name}: {len(plan.runs)} runs ({len(distinct)} distinct), "
        f"{len(already)} already in {table.path}: not recomputed; {len(todo)} to run "
        f"[code {plan.code}]", flush=True)
    jobs = jobs or os.cpu_count() or 1
    t0 = time.monotonic()
    prog = Progress(len(todo), enabled=show_progress)
    try:
        stats = compute(plan, table, todo, scheduler=scheduler, jobs=jobs, batch=batch,
                        serial=serial, progress=prog, say=say) if todo else {
            "computed": 0, "failed": 0, "lost": 0}
    finally:
        prog.close()
    wall = time.monotonic() - t0
    failed_total = sum(1 for k in distinct if k in table.done
                       and table.done[k]["status"] != "ok")
    say(f"ran {stats['computed']} runs in {wall:.1f} s ({prog.rate_per_min:.0f} runs/min), "
        f"{stats['failed']} failed, {stats['lost']} lost; skipped {len(already)}; "
        f"{sum(k in table.done for k in distinct)}/{len(distinct)} in the table, "
        f"{failed_total} with an error", flush=True)
    summary = finish(plan, table.path, out, plots=plots)
    summary.update(skipped=len(already), computed=stats["computed"], failed=stats["failed"],
                   lost=stats["lost"], failed_total=failed_total, wall_s=wall,
                   complete=all(k in table.done for k in distinct))
    summary["_plan"] = plan
    write_summary(out, summary)
    return summary


def write_summary(out: Path, summary: dict):
    (out / "study.json").write_text(json.dumps(
        {k: v for k, v in summary.items() if k != "table_md" and not k.startswith("_")},
        indent=2))


def repo_root() -> Path | None:
    for parent in Path(__file__).resolve().parents:
        if (parent / "scripts" / "run_4corner.sh").is_file():
            return parent
    return None


def confirm_dds(plan: Plan, out: Path, summary: dict, *, timeout_s=1800, say=print) -> dict:
    """Run the best configuration once through the DDS graph (``scripts/run_4corner.sh
    --profile best_profile.yaml --seed S``) and compare its metrics with the study's twin run of
    the same configuration and seed (they must agree: the twin equality)."""
    import subprocess
    best = summary.get("best")
    root = repo_root()
    if best is None or root is None:
        return {"confirmed": False, "reason": "no best configuration" if best is None else
                "scripts/run_4corner.sh not found"}
    i = next(i for i, r in enumerate(plan.runs)
             if study_pareto.Config(r.case, r.point, r.profile, {}).label == best["label"])
    run, key = plan.runs[i], plan.keys[i]
    row = {r["key"]: r for r in read_rows(out / "results.csv")}.get(key)
    if row is None or row.get("status") != "ok":
        return {"confirmed": False, "reason": "the best configuration's run is not in the table"}
    dds = out / "dds_best"
    cmd = ["bash", str(root / "scripts" / "run_4corner.sh"), *best["run_4corner"],
           "--out", str(dds), "--no-plots", "--timeout", str(int(timeout_s))]
    say("confirming through the DDS graph: " + " ".join(cmd[1:]), flush=True)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s + 60)
    if r.returncode != 0 or not (dds / "summary.json").is_file():
        return {"confirmed": False, "reason": f"run_4corner.sh exited {r.returncode}",
                "tail": r.stdout[-1500:] + r.stderr[-1500:]}
    live = json.loads((dds / "summary.json").read_text())["metrics"]["total"]
    rel = max(abs(live[m] - row[m]) / max(abs(row[m]), 1e-12) for m in study_pareto.OBJECTIVES)
    res = {"confirmed": rel <= 1e-6, "seed": run.seed, "max_relative_difference": rel,
           "dds": {m: live[m] for m in study_pareto.OBJECTIVES},
           "twin": {m: row[m] for m in study_pareto.OBJECTIVES}, "run_dir": str(dds)}
    say(f"DDS run of the best configuration (seed {run.seed}): IAE {live['iae']:.4f} IAEW "
        f"{live['iaew']:.4f} IADC {live['iadc']:.4f}; the study's twin run: IAE {row['iae']:.4f} "
        f"IAEW {row['iaew']:.4f} IADC {row['iadc']:.4f}; "
        + ("they agree" if res["confirmed"] else "they DIFFER") + f" ({rel:.1e} relative)",
        flush=True)
    return res


def _seeds(text):
    if text is None:
        return None
    if "," in text:
        return [int(s) for s in text.split(",") if s.strip()]
    return list(range(1, int(text) + 1))


def main(argv=None):
    argv = user_args(argv)
    ap = argparse.ArgumentParser(prog="study", description=__doc__.split("\n\n")[1])
    ap.add_argument("--study", required=True, help="thesis, a name in config/studies, or a file")
    ap.add_argument("--scheduler", default=None, help="tcp://HOST:PORT of a running scheduler")
    ap.add_argument("--jobs", type=int, default=None, help="LocalCluster workers (the cores)")
    ap.add_argument("--out", default=None, help="default runs/study_<name>")
    ap.add_argument("--batch", type=int, default=1, help="runs per dask task")
    ap.add_argument("--seeds", default=None, help="N (1..N) or a,b,c: instead of the study's")
    ap.add_argument("--max-time", type=float, default=None, help="run length cap (s)")
    ap.add_argument("--only", default=None, help="only the cases whose label contains this")
    ap.add_argument("--profile", default=None, help="run every case on this profile (a name "
                    "or a .yaml file; thruster-failure: default lab2)")
    ap.add_argument("--serial", action="store_true", help="in this process, no dask")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--retry-failed", action="store_true",
                    help="run again the runs the table records as failed (default: kept)")
    ap.add_argument("--confirm-dds", action="store_true",
                    help="re-run the best configuration through the DDS graph (run_4corner.sh)")
    args = ap.parse_args(argv)
    try:
        spec = load_study(args.study, seeds=_seeds(args.seeds), max_time_s=args.max_time,
                          only=args.only, profile=args.profile)
        if args.batch < 1:
            raise ConfigError(f"--batch: expected >= 1, got {args.batch}")
        out = Path(args.out or f"runs/study_{spec.name}")
        summary = run_study(spec, out, scheduler=args.scheduler, jobs=args.jobs,
                            batch=args.batch, serial=args.serial,
                            show_progress=not args.no_progress, plots=not args.no_plots,
                            retry_failed=args.retry_failed)
    except ConfigError as exc:
        print(f"study: {exc}", file=sys.stderr)
        return 2
    print()
    print(summary["table_md"])
    if args.confirm_dds:
        summary["dds"] = confirm_dds(summary["_plan"], out, summary)
        write_summary(out, summary)
        if not summary["dds"].get("confirmed"):
            print(f"study: the DDS run does not confirm the twin: {summary['dds']}",
                  file=sys.stderr)
            return 1
    if spec.report == "failure":
        print(f"written: {out}/results.csv, thruster_failure.md, study.md, study.json, paths/"
              + ("" if args.no_plots else ", thruster_failure_paths.png"))
        return 0 if summary["complete"] else 1
    print(f"written: {out}/results.csv, study.md, study.json"
          + ("" if args.no_plots else ", pareto.png" if not spec.axes else
             ", pareto.png, sensitivity_*.png")
          + (", best_profile.yaml" if "best" in summary else ""))
    return 0 if summary["complete"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
