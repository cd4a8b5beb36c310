"""``--study thruster-failure``: the DP class-2 question (does one failure cause a drift-off?)
on the study engine. No dask and no rclpy here.

The 4-corner test on a profile with CSAD's six thrusters (plant ``thrusters.model: six``; the
default profile ``lab2``), each of the six thrusters lost for good (zero thrust) at
``AT_S`` = 80 s, which is mid-leg 2 (x = 2 m, y 0 -> 2 m) for every law (leg 2 runs from
about 57 s to about 118 s on lab2), plus the no-failure baseline, for NP-NV and for L1 and
I&I with MRS. The allocator is reconfigured from the plant's failure report (the twin does it
as the allocator node does from ``csad/thrusters``).

What is measured, from the run's log (true pose), counted from ``AT_S`` in every run (the
baseline too, so that its row is the reference):

* **excursion from the target** (:func:`excursion`): the target of the 4-corner test is a step
  to the next corner (the thesis' guidance), so "away from the target" is read as away from the
  straight track the step commands: the distance of the true position from the leg's segment
  (previous corner -> the leg's corner) and the heading's distance from the arc between the
  previous and the leg's heading. At a corner (a leg with no motion) this is the distance from
  the target itself. The largest value after the failure, in m and deg.
* **time to recover** (:func:`recovery_time`): from the failure until the true pose is back
  inside ``TOL_M`` = 0.1 m and ``TOL_DEG`` = 2 deg of the target of the leg the failure hit
  (the corner the ship was going to); ``None`` if it never is.
* completion, test time, IAE (target, estimated pose) and energy (generalized, eq. 2.89):
  the twin's metrics.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from csad_model import ssa
from csad_model.config import ConfigError

from .study_spec import LOG_METRICS  # noqa: F401 - the metrics log_outcome gives

#: The failure time (s): mid-leg 2 for every law on lab2 (leg 2 runs about 57 s to 118 s).
AT_S = 80.0
#: Recovered: back inside this distance (m) and heading error (deg) of the leg's target.
TOL_M = 0.1
TOL_DEG = 2.0
#: The laws of the study: (label, law, handling). NP-NV as the thesis runs it (no MRS).
LAWS = (("NP-NV", "npnv", "none"), ("L1 MRS", "l1", "mrs"), ("I&I MRS", "ii", "mrs"))
#: Every PATH_EVERY-th logged sample of the true (x, y) is kept for the figure.
PATH_EVERY = 10
NAME = "thruster-failure"
FAILURE_KEY = "plant.azimuths.failures.scripted"

# the twin's log columns (csad_bringup.twin.LOG_COLUMNS)
_T, _X, _Y, _PSI, _XT, _YT, _PSIT, _LEG = 0, 1, 2, 3, 13, 14, 15, 25


# --------------------------------------------------------------------------- the measures
def leg_tracks(t_s, target_ned, leg, start_ned) -> dict:
    """``{leg: (start, target)}``: each leg's target (the first one logged in it) and its start,
    the previous leg's target (``start_ned`` for the first leg)."""
    targets = {}
    for k in range(len(t_s)):
        targets.setdefault(int(leg[k]), tuple(float(v) for v in target_ned[k]))
    out, prev = {}, tuple(float(v) for v in start_ned)
    for lg in sorted(targets):
        out[lg] = (prev, targets[lg])
        prev = targets[lg]
    return out


def track_error(p_ned, a_ned, b_ned) -> tuple[float, float]:
    """Distance (m) of the pose ``p_ned`` (x, y, psi) from the track a -> b: the position from
    the segment [a, b], the heading from the arc a.psi -> b.psi (the shorter way round)."""
    a, b, p = np.asarray(a_ned[:2]), np.asarray(b_ned[:2]), np.asarray(p_ned[:2])
    d = b - a
    dd = float(d @ d)
    lam = 0.0 if dd < 1e-12 else min(max(float((p - a) @ d) / dd, 0.0), 1.0)
    pos = float(np.hypot(*(p - a - lam * d)))
    arc = ssa(b_ned[2] - a_ned[2])
    s = ssa(p_ned[2] - a_ned[2])
    mu = 0.0 if abs(arc) < 1e-12 else min(max(s / arc, 0.0), 1.0)
    head = abs(ssa(p_ned[2] - (a_ned[2] + mu * arc)))
    return pos, head


def excursion(t_s, eta_ned, target_ned, leg, t_from_s, start_ned=None,
              where: dict | None = None) -> tuple[float, float]:
    """Largest distance (m) and heading error (deg) of the pose from its leg's track at or after
    ``t_from_s`` (see the module text). ``eta_ned``, ``target_ned``: (n, 3) arrays (m, m, rad);
    ``leg``: the leg index per sample; ``start_ned``: the first leg's start (default: the first
    pose). (0, 0) if no sample is at or after ``t_from_s``. ``where``, if given, receives the
    leg (1-based) of each largest value: ``{"m": leg, "deg": leg}``."""
    t_s, eta, tgt = np.asarray(t_s), np.asarray(eta_ned), np.asarray(target_ned)
    if len(t_s) == 0:
        return 0.0, 0.0
    tracks = leg_tracks(t_s, tgt, leg, eta[0] if start_ned is None else start_ned)
    worst_m = worst_rad = 0.0
    at = {"m": None, "deg": None}
    for k in np.flatnonzero(t_s >= t_from_s):
        a, b = tracks[int(leg[k])]
        pos, head = track_error(eta[k], a, b)
        if pos > worst_m:
            worst_m, at["m"] = pos, int(leg[k]) + 1
        if head > worst_rad:
            worst_rad, at["deg"] = head, int(leg[k]) + 1
    if where is not None:
        where.update(at)
    return worst_m, math.degrees(worst_rad)


def recovery_time(t_s, eta_ned, target_ned, leg, t_from_s, tol_m=TOL_M,
                  tol_deg=TOL_DEG) -> float | None:
    """Seconds from ``t_from_s`` until the pose is inside ``tol_m`` and ``tol_deg`` of the
    target of the leg active at ``t_from_s``; None if it never is (or nothing is logged then)."""
    t_s, eta, tgt = np.asarray(t_s), np.asarray(eta_ned), np.asarray(target_ned)
    after = np.flatnonzero(t_s >= t_from_s)
    if len(after) == 0:
        return None
    k0 = after[0]
    lg0 = int(leg[k0])
    goal = next(tgt[k] for k in range(len(t_s)) if int(leg[k]) == lg0)
    for k in after:
        if (math.hypot(eta[k, 0] - goal[0], eta[k, 1] - goal[1]) <= tol_m
                and abs(ssa(eta[k, 2] - goal[2])) <= math.radians(tol_deg)):
            return float(t_s[k] - t_from_s)
    return None


def log_outcome(log, t_from_s, start_ned=(0.0, 0.0, 0.0)) -> dict:
    """The log metrics of a twin run (its ``log``, :data:`csad_bringup.twin.LOG_COLUMNS`)."""
    log = np.asarray(log)
    t, eta, tgt, leg = log[:, _T], log[:, [_X, _Y, _PSI]], log[:, [_XT, _YT, _PSIT]], log[:, _LEG]
    ok = leg >= 0
    t, eta, tgt, leg = t[ok], eta[ok], tgt[ok], leg[ok]
    where = {}
    exc_m, exc_deg = excursion(t, eta, tgt, leg, t_from_s, start_ned, where)
    rec = recovery_time(t, eta, tgt, leg, t_from_s)
    return {"excursion_m": exc_m, "excursion_deg": exc_deg, "recovery_s": rec,
            "excursion_leg": where["m"], "excursion_deg_leg": where["deg"]}


def path_of(log) -> np.ndarray:
    """The true (t, x, y) every :data:`PATH_EVERY`-th sample, for the figure."""
    log = np.asarray(log)
    return np.ascontiguousarray(log[::PATH_EVERY, [_T, _X, _Y]], dtype=float)


# --------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class FailureCase:
    """One case of the study: a law and the thruster lost (0: none, the baseline)."""

    law_label: str
    law: str
    handling: str
    thruster: int

    @property
    def label(self) -> str:
        from csad_thrusters.config import NAMES
        lost = "none" if self.thruster == 0 else f"{self.thruster} {NAMES[self.thruster - 1]}"
        return f"{self.law_label} | lost {lost}"


def cases(laws=LAWS, thrusters=range(7)) -> list[FailureCase]:
    return [FailureCase(lab, law, handling, int(i)) for lab, law, handling in laws
            for i in thrusters]


def case_of(label: str) -> FailureCase:
    for c in cases():
        if c.label == label:
            return c
    raise KeyError(label)


def check_profile(profile: str):
    """Refuse a profile whose plant has no six thrusters (the study fails thrusters)."""
    from .profiles import load_profile
    prof = load_profile(profile)
    if prof.plant.thrusters.model != "six":
        raise ConfigError(f"study {NAME}: profile {profile} has plant thrusters.model "
                          f"'{prof.plant.thrusters.model}'; the study loses thrusters, it needs "
                          "thrusters.model: six (lab2, or tests/thrusters/lab2_six.yaml)")


def failure_spec(profile: str = "lab2", seeds=(1,), max_time_s: float = 900.0,
                 at_s: float = AT_S):
    """The study: one case per (law, thruster lost at ``at_s``, or none)."""
    from .study_spec import Case, StudySpec, check_param, declared_parameters
    check_profile(profile)
    declared = declared_parameters()
    out = []
    for c in cases():
        fixed = {"controller.law": check_param("controller.law", c.law, declared),
                 "controller.handling": check_param("controller.handling", c.handling,
                                                    declared)}
        if c.thruster:
            # code 1 (lost), thruster 1..6, start, duration 0 (for good), size (unused)
            fixed[FAILURE_KEY] = check_param(FAILURE_KEY, [1, c.thruster, float(at_s), 0.0,
                                                           0.0], declared)
        out.append(Case(c.label, profile, fixed, "failure"))
    return StudySpec(
        name=NAME, profile=profile, cases=tuple(out), seeds=tuple(seeds),
        max_time_s=float(max_time_s),
        metrics=("iae", "iaew", "iadc", "energy", "completed", "sim_time_s", *LOG_METRICS),
        after_s=float(at_s), paths=True, report="failure", mark="",
        description=f"one thruster lost for good at {at_s:g} s (mid-leg 2) on {profile} with "
                    "six thrusters, the allocator reconfigured from the plant's report; NP-NV, "
                    "L1 MRS, I&I MRS, and the baseline without a failure")


# --------------------------------------------------------------------------- the report
def _fmt(v, nd=2):
    return "-" if v is None else f"{v:.{nd}f}"


def summarise(rows_by_case: dict, labels=None) -> list[dict]:
    """One row per (law, thruster) from ``{case label: [result rows of its seeds]}`` (the cases
    ``labels``, default every case with rows): the worst excursion and recovery over the seeds,
    completion n/N, mean time, IAE and energy."""
    out = []
    base_time = {}
    labels = set(rows_by_case if labels is None else labels)
    for c in cases():
        if c.label not in labels:
            continue
        rows = [r for r in rows_by_case.get(c.label, []) if r.get("status") == "ok"]
        n = len(rows_by_case.get(c.label, []))
        if not rows:
            out.append({"case": c, "n": n, "ok": 0})
            continue
        rec = [r.get("recovery_s") for r in rows]
        summ = {"case": c, "n": n, "ok": len(rows),
                "completed": sum(bool(r["completed"]) for r in rows),
                "time_s": float(np.mean([r["sim_time_s"] for r in rows])),
                "excursion_m": max(float(r["excursion_m"]) for r in rows),
                "excursion_deg": max(float(r["excursion_deg"]) for r in rows),
                "excursion_leg": max(rows, key=lambda r: r["excursion_m"]).get("excursion_leg"),
                "excursion_deg_leg": max(rows, key=lambda r: r["excursion_deg"]).get(
                    "excursion_deg_leg"),
                "recovery_s": None if any(v is None for v in rec) else max(map(float, rec)),
                "iae": float(np.mean([r["iae"] for r in rows])),
                "energy": float(np.mean([r["energy"] for r in rows]))}
        if c.thruster == 0:
            base_time[c.law] = summ["time_s"]
        summ["time_lost_s"] = (summ["time_s"] - base_time[c.law]) if c.law in base_time else None
        out.append(summ)
    return out


def table_md(summary: list[dict], *, at_s=AT_S) -> str:
    head = (f"| law | thruster lost at {at_s:g} s | completed | time (s) | time lost (s) | "
            f"largest excursion (m, leg) | heading (deg, leg) | recovery (s) | IAE | energy |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for s in summary:
        c = s["case"]
        from csad_thrusters.config import NAMES
        lost = "none" if c.thruster == 0 else f"{c.thruster} {NAMES[c.thruster - 1]}"
        if not s["ok"]:
            lines.append(f"| {c.law_label} | {lost} | error ({s['n']} run(s)) |" + " - |" * 7)
            continue
        rec = "not recovered" if s["recovery_s"] is None else f"{s['recovery_s']:.1f}"
        lost_t = "-" if s["time_lost_s"] is None else f"{s['time_lost_s']:+.1f}"
        lg_m, lg_d = s.get("excursion_leg"), s.get("excursion_deg_leg")
        lines.append(f"| {c.law_label} | {lost} | {s['completed']}/{s['n']} | {s['time_s']:.1f} "
                     f"| {lost_t} | {s['excursion_m']:.3f} ({lg_m or '-'}) | "
                     f"{s['excursion_deg']:.2f} ({lg_d or '-'}) | {rec} | "
                     f"{s['iae']:.2f} | {s['energy']:.3f} |")
    return "\n".join(lines)


def plot_paths(paths: dict, at_s: float, path_png, title: str):
    """One panel per law: the six failure paths overlaid on the baseline (``paths``:
    ``{FailureCase: (n, 3) array of t, x, y}``, one seed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from csad_thrusters.config import NAMES
    laws = [lab for lab, _, _ in LAWS if any(c.law_label == lab for c in paths)]
    fig, axs = plt.subplots(1, max(1, len(laws)), figsize=(5.2 * max(1, len(laws)), 5.4),
                            sharex=True, sharey=True, squeeze=False)
    for ax, lab in zip(axs[0], laws):
        base = next((p for c, p in paths.items() if c.law_label == lab and c.thruster == 0),
                    None)
        if base is not None:
            ax.plot(base[:, 2], base[:, 1], color="0.55", lw=3.0, alpha=0.6, label="no failure")
        for c, p in sorted(paths.items(), key=lambda kv: kv[0].thruster):
            if c.law_label != lab or c.thruster == 0:
                continue
            ax.plot(p[:, 2], p[:, 1], lw=1.0, label=f"{c.thruster} {NAMES[c.thruster - 1]}")
            k = int(np.searchsorted(p[:, 0], at_s))
            if k < len(p):
                ax.plot(p[k, 2], p[k, 1], "kx", ms=6)
        ax.set_title(f"{lab}: one thruster lost at {at_s:g} s (x)")
        ax.set_xlabel("y East (m)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="center")
    axs[0][0].set_ylabel("x North (m)")
    fig.suptitle(title)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.94))
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def finish(plan, rows: dict, out, *, plots=True) -> dict:
    """The study's report: ``thruster_failure.md`` (and ``study.md``), the figure
    ``thruster_failure_paths.png`` (seed = the study's first), and the summary."""
    from pathlib import Path
    out = Path(out)
    spec = plan.spec
    by_case: dict = {}
    first_key = {}
    for run, key in zip(plan.runs, plan.keys):
        if key in rows:
            by_case.setdefault(run.case, []).append(rows[key])
        if run.seed == spec.seeds[0]:
            first_key[run.case] = key
    summary_rows = summarise(by_case, {c.label for c in spec.cases})
    tab = table_md(summary_rows, at_s=spec.after_s)
    lines = [f"# study {spec.name}", "", spec.description, "",
             f"code version {plan.code}; profile {spec.profile}; seeds "
             f"{', '.join(map(str, spec.seeds))} (worst excursion and recovery over the seeds, "
             "mean time, IAE and energy); excursion: the largest distance of the true pose from "
             "its leg's track (previous corner -> the leg's corner) after the failure; recovery: "
             f"time from the failure until inside {TOL_M:g} m and {TOL_DEG:g} deg of the "
             "target of the leg it hit; energy: the generalized one (eq. 2.89).", "", tab]
    md = "\n".join(lines) + "\n"
    (out / "thruster_failure.md").write_text(md)
    (out / "study.md").write_text(md)
    figure = None
    if plots:
        paths = {}
        for label, key in first_key.items():
            f = out / "paths" / f"{key}.npy"
            if f.is_file():
                paths[case_of(label)] = np.load(f)
        if paths:
            figure = out / "thruster_failure_paths.png"
            plot_paths(paths, spec.after_s, figure,
                       f"4-corner test on {spec.profile}, six thrusters (twin), seed "
                       f"{spec.seeds[0]}")
    return {"study": spec.name, "code": plan.code, "runs": len(plan.runs),
            "distinct": len(plan.first), "configurations": len(by_case),
            "rows": [{**{k: v for k, v in s.items() if k != "case"}, "law": s["case"].law_label,
                      "thruster": s["case"].thruster} for s in summary_rows],
            "figure": None if figure is None else str(figure), "table_md": md}
