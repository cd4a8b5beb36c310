"""One run of a study: its resolved configuration, its key, and its execution. No dask here.

A run's key is a hash of everything that decides its numbers: every node's resolved
configuration (the profile with every override applied, the seed included), the run's length,
and the code version (a hash of the sources of the packages the twin runs, and of the vessel
parameter files). A worker computes its own code version and refuses a run keyed for another
(the task fails, nothing is recorded).
"""
from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import socket
import time
import traceback
from dataclasses import replace
from pathlib import Path

from csad_model.config import ConfigError, as_dict, build

from .profiles import Profile, load_profile
from .study_spec import BASE_METRICS, LOG_METRICS, RunSpec, node_names

_PACKAGES = ("csad_model", "csad_plant", "csad_estimator", "csad_control", "csad_guidance",
             "csad_metrics", "csad_thrusters", "csad_common")
_BRINGUP = ("twin.py", "profiles.py", "study_failure.py")
_CODE_VERSION = None


def source_files() -> list[Path]:
    """The files whose content decides a run's numbers."""
    import importlib
    files = []
    for name in _PACKAGES:
        mod = importlib.import_module(name)
        root = Path(mod.__file__).resolve().parent
        files += sorted(root.rglob("*.py"))
    here = Path(__file__).resolve().parent
    files += [here / f for f in _BRINGUP]
    import csad_model
    for d in csad_model.config_dirs():
        if d.is_dir():
            files += sorted(d.glob("*.yaml"))
    return files


class CodeVersionMismatch(RuntimeError):
    """A worker whose sources are not the client's: its runs are not run (nor recorded)."""


def code_version(refresh: bool = False) -> str:
    """A hash of :func:`source_files` (names relative to their package, and contents), or
    ``$CSAD_STUDY_CODE_VERSION`` where set (to pin it, e.g. while the sources are edited)."""
    global _CODE_VERSION
    pinned = os.environ.get("CSAD_STUDY_CODE_VERSION")
    if pinned:
        return pinned
    if _CODE_VERSION is None or refresh:
        h = hashlib.sha256()
        for f in source_files():
            rel = f"{f.parent.name}/{f.name}"
            if "__pycache__" in f.parts:
                continue
            h.update(rel.encode())
            h.update(b"\0")
            h.update(f.read_bytes())
            h.update(b"\0")
        _CODE_VERSION = "src-" + h.hexdigest()[:12]
    return _CODE_VERSION


_BASES: dict = {}


def _base(name: str) -> Profile:
    prof = _BASES.get(name)
    if prof is None:
        prof = _BASES[name] = load_profile(name)
    return prof


def resolve(run: RunSpec) -> Profile:
    """The Profile of a run: its base profile with every override applied (refused with the
    reason if a value does not fit); ``load_profile(run.profile, **run.overrides())``, with the
    base profile's file read once (a profile file takes tens of ms to parse)."""
    base = _base(run.profile)
    changed = {node: _node(run.profile, node, json.dumps(values, sort_keys=True))
               for node, values in run.overrides().items()}
    return replace(base, **changed)


@functools.lru_cache(maxsize=4096)
def _node(profile: str, node: str, values_json: str):
    """One node's config with overrides (JSON); cached: the seeds of a point share the rest."""
    base = _base(profile)
    cfg = getattr(base, node)
    try:
        return build(type(cfg), {**as_dict(cfg, flat=True), **json.loads(values_json)})
    except ConfigError as exc:
        raise ConfigError(f"profile {base.path.name}, node {node}: {exc}") from None


def resolved_dict(prof: Profile) -> dict:
    return {node: as_dict(getattr(prof, node)) for node in node_names()}


def run_key(prof: Profile, max_time_s: float, code: str, log_options: dict | None = None) -> str:
    """The run's key; ``log_options`` (the log metrics' window, the path) are part of it when
    given (the keys of a study without them are unchanged)."""
    doc = {"config": resolved_dict(prof), "max_time_s": float(max_time_s), "code": code}
    if log_options:
        doc["log"] = dict(log_options)
    blob = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def outcome(r, metrics, log_options: dict | None = None) -> dict:
    """The kept metrics of a twin RunResult (the log metrics from its log, counted from
    ``log_options["after_s"]``: :func:`csad_bringup.study_failure.log_outcome`)."""
    parts = {"": r.metrics["total"], "_truth": r.metrics_truth["total"],
             "_ref": r.metrics_reference["total"] if r.metrics_reference else None}
    out = {}
    logged = {}
    if any(m in LOG_METRICS for m in metrics):
        from .study_failure import log_outcome
        logged = log_outcome(r.log, float((log_options or {}).get("after_s", 0.0)))
    for m in metrics:
        if m in LOG_METRICS:
            out[m] = logged[m]
        elif m == "completed":
            out[m] = bool(r.completed)
        elif m == "sim_time_s":
            out[m] = float(r.sim_time_s)
        else:
            for suffix, src in parts.items():
                if suffix and m.endswith(suffix) and m[:-len(suffix)] in BASE_METRICS:
                    out[m] = None if src is None else float(src[m[:-len(suffix)]])
                    break
            else:
                out[m] = float(parts[""][m])
    return out


def worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except Exception:  # noqa: BLE001 - not on a dask worker
        return f"local:{socket.gethostname()}:{os.getpid()}"


def execute(items, metrics, code: str, log_options: dict | None = None) -> list[dict]:
    """Run ``items`` = [(key, Profile, max_time_s), ...] with the twin, one after the other.

    A run that raises gives a row with status ``error`` and its traceback; the others go on.
    With ``log_options`` the twin keeps its log for the log metrics, and with ``paths`` a row
    carries ``path`` (study_failure.path_of: t, x, y), which the client stores beside the table.
    """
    from .twin import run as twin_run
    here = code_version()
    if here != code:
        raise CodeVersionMismatch(f"worker {worker_name()}: code version {here}, the client's "
                                  f"{code}: the workspaces differ")
    worker = worker_name()
    out = []
    for key, prof, max_time_s in items:
        t0 = time.perf_counter()
        row = {"key": key, "worker": worker}
        try:
            r = twin_run(prof, max_time_s=max_time_s, log=log_options is not None)
            vals = outcome(r, metrics, log_options)
            bad = [m for m, v in vals.items() if isinstance(v, float) and not math.isfinite(v)]
            if bad:
                raise FloatingPointError(f"non-finite metric(s) {', '.join(bad)}")
            row.update(status="ok", error="", **vals)
            if log_options and log_options.get("paths"):
                from .study_failure import path_of
                row["path"] = path_of(r.log)
        except Exception:  # noqa: BLE001 - recorded with its traceback, the study goes on
            row.update(status="error", error=traceback.format_exc(limit=8))
        row["wall_s"] = time.perf_counter() - t0
        out.append(row)
    return out


def noop(items) -> list:
    """A task that does nothing (the scheduler's own overhead per task, for the benchmark)."""
    return [i for i in items]
