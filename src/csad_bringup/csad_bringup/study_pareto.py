"""The end of a study: configurations averaged over seeds, the Pareto front of IAE, IAEW and IADC
(all minimised), the best configuration, its profile file, and the figures. No dask here."""
from __future__ import annotations

import json
import statistics
from dataclasses import dataclass, field
from pathlib import Path

import yaml

OBJECTIVES = ("iae", "iaew", "iadc")


@dataclass
class Config:
    """One configuration of a study (a case and an axis point) over its seeds."""

    case: str
    point: dict
    profile: str
    flat: dict                      # its overrides without the seed
    seeds: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    failed: int = 0

    @property
    def label(self) -> str:
        parts = [self.case] if self.case else []
        parts += [f"{k.split('.', 1)[1]}={_short(v)}" for k, v in self.point.items()]
        return ", ".join(parts) or "base"

    def ok(self) -> bool:
        """Every seed ran, completed the test, and gave finite metrics."""
        return (self.failed == 0 and len(self.rows) == len(self.seeds)
                and all(r.get("completed") in (True, None) for r in self.rows))

    def mean(self, metric: str):
        vals = [r[metric] for r in self.rows if isinstance(r.get(metric), (int, float))
                and not isinstance(r.get(metric), bool)]
        return statistics.fmean(vals) if vals else None


def _short(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def group(runs, keys, rows_by_key) -> list[Config]:
    """Configurations in study order from the runs, their keys, and the table's rows by key."""
    out: dict = {}
    for run, key in zip(runs, keys):
        flat = {k: v for k, v in run.flat.items() if k != "plant.seed"}
        ident = (run.case, json.dumps(run.point, sort_keys=True, default=list))
        c = out.get(ident)
        if c is None:
            c = out[ident] = Config(run.case, dict(run.point), run.profile, flat)
        c.seeds.append(run.seed)
        row = rows_by_key.get(key)
        if row is None:
            continue
        if row.get("status") == "ok":
            c.rows.append(row)
        else:
            c.failed += 1
    return list(out.values())


def dominates(a, b) -> bool:
    """a is no worse than b in every objective and better in one (all minimised)."""
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


def pareto_front(points: list[tuple]) -> list[int]:
    """Indices of the non-dominated points (minimisation), in their input order."""
    return [i for i, p in enumerate(points)
            if not any(dominates(q, p) for j, q in enumerate(points) if j != i)]


def best_index(points: list[tuple], front: list[int], scale: tuple, weights: tuple) -> int:
    """The front point with the least weighted sum of objectives divided by ``scale``."""
    def score(i):
        return sum(w * p / s for p, s, w in zip(points[i], scale, weights))
    return min(front, key=score)


@dataclass
class Outcome:
    configs: list
    usable: list                     # indices of configurations with every seed ok
    points: list                     # (IAE, IAEW, IADC) means of the usable ones
    front: list                      # indices into usable
    best: int | None                 # index into configs
    mark: int | None                 # index into configs (the thesis' choice)
    scale: tuple = ()


def analyse(configs: list[Config], *, mark_label: str | None, weights: dict) -> Outcome:
    usable = [i for i, c in enumerate(configs) if c.ok()]
    points = [tuple(configs[i].mean(m) for m in OBJECTIVES) for i in usable]
    mark = next((i for i, c in enumerate(configs) if mark_label and c.case == mark_label
                 and not c.point), None)
    front = pareto_front(points) if points else []
    best = None
    scale = ()
    if front:
        if mark is not None and mark in usable:
            scale = points[usable.index(mark)]
        else:
            scale = tuple(statistics.median(p[k] for p in points) for k in range(3))
        scale = tuple(s if s > 0 else 1.0 for s in scale)
        w = tuple(weights.get(m, 0.0) for m in OBJECTIVES)
        best = usable[best_index(points, front, scale, w)]
    return Outcome(configs, usable, points, front, best, mark, scale)


def profile_document(base_path: Path, flat: dict) -> dict:
    """The base profile file's document with the overrides ``flat`` (dotted) written in."""
    doc = yaml.safe_load(Path(base_path).read_text()) or {}
    for name, value in flat.items():
        node, _, rest = name.partition(".")
        key = next((k for k in (f"/**/{node}", node, f"/{node}", f"/csad/{node}") if k in doc),
                   f"/**/{node}")
        block = doc.setdefault(key, {}).setdefault("ros__parameters", {})
        parts = rest.split(".")
        for p in parts[:-1]:
            nxt = block.get(p)
            if not isinstance(nxt, dict):
                nxt = block[p] = {}
            block = nxt
        block[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return doc


def write_profile(path: Path, base_path: Path, flat: dict, header: str) -> Path:
    doc = profile_document(base_path, flat)
    text = "".join(f"# {line}\n" for line in header.splitlines())
    text += yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    Path(path).write_text(text)
    return Path(path)


# ---- figures --------------------------------------------------------------------------------

def plot_pareto(out: Outcome, path: Path, title: str):
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    pairs = ((0, 1), (0, 2), (1, 2))
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.8))
    names = [m.upper() for m in OBJECTIVES]
    on_front = set(out.front)
    for ax, (a, b) in zip(axs, pairs):
        pts = out.points
        rest = [p for k, p in enumerate(pts) if k not in on_front]
        fr = sorted((pts[k] for k in on_front), key=lambda p: p[a])
        if rest:
            ax.scatter([p[a] for p in rest], [p[b] for p in rest], s=14, c="0.65",
                       label="dominated")
        if fr:
            ax.scatter([p[a] for p in fr], [p[b] for p in fr], s=26, c="tab:blue",
                       label="Pareto front (3 objectives)")
        if out.mark is not None and out.mark in out.usable:
            p = pts[out.usable.index(out.mark)]
            ax.scatter([p[a]], [p[b]], marker="*", s=220, c="tab:red", zorder=5,
                       label="thesis' choice")
        if out.best is not None:
            p = pts[out.usable.index(out.best)]
            ax.scatter([p[a]], [p[b]], marker="D", s=70, facecolors="none",
                       edgecolors="tab:green", linewidths=2, zorder=6, label="best")
        if len(pts) <= 40 and any(out.configs[i].case for i in out.usable):
            for k, p in enumerate(pts):           # few named cases: name them
                ax.annotate(out.configs[out.usable[k]].label, (p[a], p[b]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color="0.3")
        for which, k in (("x", a), ("y", b)):
            vals = [p[k] for p in pts if p[k] > 0]
            if vals and max(vals) > 20 * min(vals):   # an outlier would squash the rest
                axis = ax.xaxis if which == "x" else ax.yaxis
                (ax.set_xscale if which == "x" else ax.set_yscale)("log")
                axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _axis_x(values):
    """Numbers to plot against, tick labels (or None) and a note for the axis label: the value
    itself; a vector's first element (an axis sampled lo..hi moves every element with it); or
    the place among the distinct values."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return list(values), None, ""
    if all(isinstance(v, (list, tuple)) and v and all(isinstance(x, (int, float)) for x in v)
           for v in values):
        return [float(v[0]) for v in values], None, "[0]"
    distinct = []
    for v in values:
        if v not in distinct:
            distinct.append(v)
    return [distinct.index(v) for v in values], [_short(v) for v in distinct], ""


def plot_sensitivity(out: Outcome, axis: str, path: Path, title: str):
    """IAE, IAEW, IADC (mean over seeds; the seeds as dots) against one axis."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cfgs = [c for c in out.configs if axis in c.point and c.rows]
    fig, axs = plt.subplots(1, 3, figsize=(14, 4.2))
    if cfgs:
        xs, ticks, note = _axis_x([c.point[axis] for c in cfgs])
        for ax, m in zip(axs, OBJECTIVES):
            for x, c in zip(xs, cfgs):
                vals = [r[m] for r in c.rows if isinstance(r.get(m), (int, float))]
                ax.scatter([x] * len(vals), vals, s=8, c="0.6")
            means = sorted((x, c.mean(m)) for x, c in zip(xs, cfgs) if c.mean(m) is not None)
            ax.plot([p[0] for p in means], [p[1] for p in means], "o", c="tab:blue", ms=4)
            if out.mark is not None and out.configs[out.mark].rows:
                ax.axhline(out.configs[out.mark].mean(m), c="tab:red", ls="--", lw=1,
                           label="thesis' choice")
            ax.set_xlabel(axis + note)
            ax.set_title(m.upper())
            ax.grid(True, alpha=0.3)
            if ticks:
                ax.set_xticks(range(len(ticks)))
                ax.set_xticklabels(ticks, rotation=30, ha="right", fontsize=7)
        if out.mark is not None:
            axs[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
