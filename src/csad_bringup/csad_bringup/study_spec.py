"""Studies as data: the study file, its validation, and the runs it expands to. No dask here.

A study file (``config/studies/NAME.yaml``)::

    name: l2
    description: L1 with MRS on lab2, the predictor gain L2 of Table 4.5
    profile: lab2                     # the base profile (a name or a .yaml file)
    fixed:                            # overrides of every run (dotted names of declared params)
      controller.law: l1
    axes:                             # one value per axis per point; dotted names as above
      controller.l1.l2: {values: [11.31, 22.62, 45.24]}           # a list
      controller.mrs.rate_factor: {lo: 1.0, hi: 1.5, n: 3}        # grid: n values lo..hi
      controller.mrs.sat_m: {lo: [2, 1, 1], hi: [5, 5, 3]}        # a vector: one u, every element
      controller.l1.gamma_w: {lo: 100, hi: 10000, log: true}      # random / lhs: lo..hi
    sampling: grid                    # grid | list | random | lhs
    samples: 16                       # random and lhs: the number of points
    sampling_seed: 1                  # random and lhs
    seeds: [1, 2, 3]                  # plant seeds: every point runs with each
    max_time_s: 900
    metrics: [iae, iaew, iadc, energy, completed, sim_time_s]
    reference: true                   # also run the base profile itself (case "thesis")
    mark: thesis                      # the case marked as the thesis' choice (default: thesis)
    cases:                            # optional: named cases, each a profile and its overrides
      - {label: "L1 MRS", profile: lab2, fixed: {controller.handling: mrs}}

Every dotted name is ``node.param[.sub]`` of a node's config class (``plant``, ``estimator``,
``controller``, ``guidance``, ``metrics``, ``pipeline``); an unknown name is refused with the
nearest declared ones, a value outside a parameter's range with that parameter's reason.
"""
from __future__ import annotations

import difflib
import functools
import itertools
import math
import random
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from csad_model.config import ConfigError, check_value, flat_specs


SAMPLINGS = ("grid", "list", "random", "lhs")
BASE_METRICS = ("iae", "iaew", "iadc", "energy", "e_max", "time_s")
EXTRA_METRICS = ("completed", "sim_time_s")
#: computed from the run's log (study_failure.log_outcome), counted from the study's after_s
LOG_METRICS = ("excursion_m", "excursion_deg", "recovery_s", "excursion_leg",
               "excursion_deg_leg")
DEFAULT_METRICS = ("iae", "iaew", "iadc", "energy", "completed", "sim_time_s")
TOP_KEYS = {"name", "description", "profile", "fixed", "axes", "sampling", "samples",
            "sampling_seed", "seeds", "max_time_s", "metrics", "reference", "cases", "best",
            "mark", "after_s"}


def metric_names() -> list[str]:
    """Every metric a run can keep: against the target (estimated pose), ``_truth`` (true pose),
    ``_ref`` (against the governed reference; empty without a governor), and the run's own."""
    out = list(BASE_METRICS)
    out += [f"{m}_truth" for m in BASE_METRICS] + [f"{m}_ref" for m in BASE_METRICS]
    return out + list(EXTRA_METRICS) + list(LOG_METRICS)


@functools.lru_cache(maxsize=1)
def node_classes() -> dict:
    """``{node: config class}`` of every node a profile configures (the fields of Profile)."""
    import dataclasses
    import typing

    from .profiles import Profile
    hints = typing.get_type_hints(Profile)
    return {f.name: hints[f.name] for f in dataclasses.fields(Profile)
            if hasattr(hints[f.name], "__dataclass_fields__")}


def node_names() -> tuple:
    return tuple(node_classes())


def declared_parameters() -> dict:
    """``{"controller.l1.l2": FieldSpec, ...}``: every parameter any node declares."""
    out = {}
    for node, cls in node_classes().items():
        for name, spec in flat_specs(cls):
            out[f"{node}.{name}"] = spec
    return out


def check_name(name: str, declared: dict | None = None):
    """The FieldSpec of a dotted parameter name; ConfigError with the nearest names if unknown."""
    declared = declared if declared is not None else declared_parameters()
    if name in declared:
        return declared[name]
    close = difflib.get_close_matches(name, list(declared), n=4, cutoff=0.6)
    if not close:
        head = name.split(".")[0]
        close = sorted(k for k in declared if k.startswith(head + "."))[:6]
    hint = f"; did you mean {', '.join(close)}?" if close else (
        f"; a name starts with one of {', '.join(node_names())}")
    raise ConfigError(f"unknown parameter '{name}'{hint}")


def check_param(name: str, value, declared: dict | None = None):
    """Validate one override value against its declared parameter (range, kind, choices)."""
    spec = check_name(name, declared)
    node, _, rest = name.partition(".")
    prefix = f"{node}.{rest.rpartition('.')[0]}." if "." in rest else f"{node}."
    v = check_value(spec, value, prefix)
    return list(v) if isinstance(v, tuple) else v


@dataclass(frozen=True)
class Axis:
    """One axis: ``values`` (list, grid) or ``lo``..``hi`` (grid with ``n``; random; lhs)."""

    name: str
    values: tuple = ()
    lo: object = None
    hi: object = None
    n: int = 0
    log: bool = False

    def grid_values(self) -> list:
        if self.values:
            return list(self.values)
        if self.n < 1:
            raise ConfigError(f"axis {self.name}: a grid needs values or lo, hi and n")
        if self.n == 1:
            return [self.at(0.0)]
        return [self.at(i / (self.n - 1)) for i in range(self.n)]

    def at(self, u: float):
        """The value at u in [0, 1]: lo..hi (elementwise for vectors, log-spaced with log), or
        the value list cut into equal bins."""
        if self.values:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]

        def one(lo, hi):
            if self.log:
                return math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
            return lo + u * (hi - lo)
        if isinstance(self.lo, (list, tuple)):
            return [one(a, b) for a, b in zip(self.lo, self.hi)]
        return one(self.lo, self.hi)


@dataclass(frozen=True)
class Case:
    label: str
    profile: str
    fixed: dict = field(default_factory=dict)
    table: str = ""
    thesis: tuple = ()          # the thesis' (IAE, IAEW, IADC) of this case, if it printed them


@dataclass(frozen=True)
class StudySpec:
    name: str
    profile: str
    axes: tuple = ()
    sampling: str = "grid"
    samples: int = 0
    sampling_seed: int = 1
    seeds: tuple = (1,)
    max_time_s: float = 900.0
    metrics: tuple = DEFAULT_METRICS
    fixed: dict = field(default_factory=dict)
    reference: bool = False
    cases: tuple = ()
    description: str = ""
    best_weights: dict = field(default_factory=lambda: {"iae": 1.0, "iaew": 1.0, "iadc": 1.0})
    mark: str = "thesis"               # the case marked as the thesis' choice on the figures
    after_s: float = 0.0               # the log metrics (LOG_METRICS) count from this time (s)
    paths: bool = False                # keep every run's true path (DIR/paths/KEY.npy)
    report: str = "pareto"             # pareto (study.md, Pareto front) | failure

    def log_options(self) -> dict | None:
        """What a worker needs beyond the metrics' names (None: the twin's log is not kept)."""
        if not (self.paths or any(m in LOG_METRICS for m in self.metrics)):
            return None
        return {"after_s": float(self.after_s), "paths": bool(self.paths)}

    def points(self) -> list[dict]:
        """The axis points ``[{dotted name: value}, ...]`` in a fixed order."""
        return sample_points(self.axes, self.sampling, self.samples, self.sampling_seed)


def sample_points(axes, sampling: str, samples: int = 0, seed: int = 1) -> list[dict]:
    """Grid (cartesian product), list (zipped), random (uniform) or Latin hypercube points."""
    axes = list(axes)
    if not axes:
        return [{}]
    names = [a.name for a in axes]
    if sampling == "grid":
        return [dict(zip(names, combo)) for combo in
                itertools.product(*(a.grid_values() for a in axes))]
    if sampling == "list":
        lengths = {len(a.values) for a in axes}
        if 0 in lengths or len(lengths) != 1:
            raise ConfigError("sampling list: every axis needs values, all of the same length; "
                              f"got {', '.join(f'{a.name}: {len(a.values)}' for a in axes)}")
        return [dict(zip(names, combo)) for combo in zip(*(a.values for a in axes))]
    if samples < 1:
        raise ConfigError(f"sampling {sampling}: samples must be >= 1, got {samples}")
    rng = random.Random(seed)
    if sampling == "random":
        return [{a.name: a.at(rng.random()) for a in axes} for _ in range(samples)]
    if sampling == "lhs":
        # one stratum of width 1/samples per point on every axis, strata shuffled per axis
        cols = []
        for _ in axes:
            perm = list(range(samples))
            rng.shuffle(perm)
            cols.append([(p + rng.random()) / samples for p in perm])
        return [{a.name: a.at(cols[j][i]) for j, a in enumerate(axes)} for i in range(samples)]
    raise ConfigError(f"unknown sampling '{sampling}'; expected one of {', '.join(SAMPLINGS)}")


def _axis(name: str, d, declared: dict) -> Axis:
    spec = check_name(name, declared)
    if isinstance(d, list):
        d = {"values": d}
    if not isinstance(d, dict):
        raise ConfigError(f"axis {name}: expected values: [...] or lo, hi (and n), got {d!r}")
    unknown = set(d) - {"values", "lo", "hi", "n", "log"}
    if unknown:
        raise ConfigError(f"axis {name}: unknown key(s) {', '.join(sorted(unknown))}; expected "
                          "values, lo, hi, n, log")
    if "values" in d:
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise ConfigError(f"axis {name}: values must be a non-empty list")
        return Axis(name, tuple(_freeze(check_param(name, v, declared)) for v in vals))
    if "lo" not in d or "hi" not in d:
        raise ConfigError(f"axis {name}: expected values: [...] or both lo and hi")
    if spec.kind not in ("float", "int", "floats"):
        raise ConfigError(f"axis {name}: a {spec.kind} parameter takes values: [...], not lo/hi")
    lo, hi = check_param(name, d["lo"], declared), check_param(name, d["hi"], declared)
    log = bool(d.get("log", False))
    if log and any(v <= 0 for v in (lo + hi if isinstance(lo, list) else [lo, hi])):
        raise ConfigError(f"axis {name}: log spacing needs lo and hi > 0")
    n = d.get("n", 0)
    if not isinstance(n, int) or n < 0:
        raise ConfigError(f"axis {name}: n must be a whole number >= 1")
    ax = Axis(name, (), _freeze(lo), _freeze(hi), n, log)
    for u in (0.0, 0.5, 1.0):          # the interior too: a range check of the sampled values
        check_param(name, _coerce(spec, ax.at(u)), declared)
    return ax


def _freeze(v):
    return tuple(v) if isinstance(v, list) else v


def _coerce(spec, v):
    if spec.kind == "int":
        return int(round(v))
    return list(v) if isinstance(v, tuple) else v


def _fixed(d, where: str, declared: dict) -> dict:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: expected a mapping of dotted names to values")
    return {k: check_param(k, v, declared) for k, v in _flatten(d).items()}


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def parse(doc: dict, *, name: str = "study", declared: dict | None = None) -> StudySpec:
    """A validated StudySpec from a parsed study file; ConfigError with the reason otherwise."""
    declared = declared if declared is not None else declared_parameters()
    if not isinstance(doc, dict):
        raise ConfigError("a study file is a mapping (name, profile, axes, seeds, ...)")
    unknown = set(doc) - TOP_KEYS
    if unknown:
        close = {u: difflib.get_close_matches(u, TOP_KEYS, n=1) for u in unknown}
        hints = ", ".join(f"{u}" + (f" (did you mean {c[0]}?)" if c else "")
                          for u, c in sorted(close.items()))
        raise ConfigError(f"unknown study key(s) {hints}; expected some of "
                          f"{', '.join(sorted(TOP_KEYS))}")
    profile = doc.get("profile")
    cases_doc = doc.get("cases") or []
    if not profile and not cases_doc:
        raise ConfigError("a study names its base profile (profile: lab2) or its cases")
    axes = tuple(_axis(k, v, declared) for k, v in (doc.get("axes") or {}).items())
    sampling = doc.get("sampling", "grid")
    if sampling not in SAMPLINGS:
        raise ConfigError(f"unknown sampling '{sampling}'; expected one of {', '.join(SAMPLINGS)}")
    seeds = doc.get("seeds", [1])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)):
        raise ConfigError(f"seeds: expected a list of whole numbers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds: {seeds} repeats a seed")
    for s in seeds:
        check_param("plant.seed", s, declared)
    metrics = doc.get("metrics", list(DEFAULT_METRICS))
    known = metric_names()
    for m in metrics:
        if m not in known:
            close = difflib.get_close_matches(m, known, n=3)
            raise ConfigError(f"unknown metric '{m}'" + (
                f"; did you mean {', '.join(close)}?" if close else
                f"; expected some of {', '.join(known)}"))
    for m in ("iae", "iaew", "iadc"):
        if m not in metrics:
            metrics = list(metrics) + [m]      # the Pareto front needs them
    max_time = doc.get("max_time_s", 900.0)
    if isinstance(max_time, bool) or not isinstance(max_time, (int, float)) or max_time <= 0:
        raise ConfigError(f"max_time_s: expected a positive number of seconds, got {max_time!r}")
    cases = []
    for i, c in enumerate(cases_doc):
        if not isinstance(c, dict) or "label" not in c:
            raise ConfigError(f"cases[{i}]: expected {{label: ..., profile: ..., fixed: ...}}")
        cases.append(Case(str(c["label"]), str(c.get("profile") or profile),
                          _fixed(c.get("fixed"), f"cases[{i}].fixed", declared),
                          str(c.get("table", "")), tuple(c.get("thesis", ()))))
    labels = [c.label for c in cases]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"cases: labels must be unique, got {labels}")
    best = doc.get("best") or {}
    weights = best.get("weights", {"iae": 1.0, "iaew": 1.0, "iadc": 1.0}) if isinstance(
        best, dict) else None
    if not isinstance(weights, dict) or not all(k in ("iae", "iaew", "iadc") for k in weights):
        raise ConfigError("best: expected {weights: {iae: w, iaew: w, iadc: w}}")
    spec = StudySpec(
        name=str(doc.get("name", name)), profile=str(profile or cases[0].profile), axes=axes,
        sampling=sampling, samples=int(doc.get("samples", 0) or 0),
        sampling_seed=int(doc.get("sampling_seed", 1)), seeds=tuple(seeds),
        max_time_s=float(max_time), metrics=tuple(metrics),
        fixed=_fixed(doc.get("fixed"), "fixed", declared), reference=bool(doc.get("reference")),
        cases=tuple(cases), description=str(doc.get("description", "")),
        best_weights={k: float(v) for k, v in weights.items()},
        mark=str(doc.get("mark", "thesis")), after_s=_after(doc.get("after_s", 0.0)))
    spec.points()                      # sampling errors now, not at run time
    return spec


def _after(v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
        raise ConfigError(f"after_s: expected a time >= 0 (s), got {v!r}")
    return float(v)


def load(path: str | Path, **kw) -> StudySpec:
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"study file {path} does not exist") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"study file {path} is not valid YAML: {exc}") from None
    try:
        return parse(doc, name=path.stem, **kw)
    except ConfigError as exc:
        raise ConfigError(f"study {path.name}: {exc}") from None


#: the studies built in Python (study_thesis.py, study_failure.py), not files
BUILTIN = ("thesis", "l2", "thruster-failure")


def study_dirs() -> list[Path]:
    import os
    dirs = []
    env = os.environ.get("CSAD_CONFIG_DIR")
    if env:
        dirs.append(Path(env) / "studies")
    for parent in Path(__file__).resolve().parents:
        if (parent / "config" / "studies").is_dir() and (parent / "src").is_dir():
            dirs.append(parent / "config" / "studies")
            break
    return dirs


def available() -> list[str]:
    names = set(BUILTIN)
    for d in study_dirs():
        names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def study_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    for d in study_dirs():
        if (d / f"{name_or_path}.yaml").is_file():
            return d / f"{name_or_path}.yaml"
    raise ConfigError(f"unknown study '{name_or_path}'; expected one of "
                      f"{', '.join(available())} or a .yaml file")


# ---- runs -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunSpec:
    """One run: a case (or the base), an axis point, a seed; ``overrides`` per node (nested)."""

    case: str
    point: dict
    seed: int
    profile: str
    flat: dict                         # every override, dotted (fixed, case, point, seed)

    def overrides(self) -> dict:
        out: dict = {}
        for k, v in self.flat.items():
            node, _, rest = k.partition(".")
            out.setdefault(node, {})[rest] = v
        return out


REFERENCE = "thesis"                   # the label of the base profile's own run


def expand(spec: StudySpec, declared: dict | None = None) -> list[RunSpec]:
    """Every run of the study in a fixed order: cases (or the base) x points x seeds, then the
    reference (the base profile alone) if asked."""
    declared = declared if declared is not None else declared_parameters()
    cases = list(spec.cases) or [Case("", spec.profile)]
    runs = []
    for case in cases:
        for point in spec.points():
            for seed in spec.seeds:
                flat = dict(spec.fixed)
                flat.update(case.fixed)
                for k, v in point.items():
                    flat[k] = _coerce(declared[k], v)
                flat["plant.seed"] = int(seed)
                runs.append(RunSpec(case.label, dict(point), int(seed), case.profile, flat))
    if spec.reference:
        for seed in spec.seeds:
            flat = dict(spec.fixed)
            flat["plant.seed"] = int(seed)
            runs.append(RunSpec(REFERENCE, {}, int(seed), spec.profile, flat))
    return runs
