"""``--study thesis`` and ``--study l2``: the thesis campaign of ``campaign.py`` as studies (its
cases imported, not copied). ``thesis``: one case per campaign case, its profile, law, handling
and controller overrides. ``l2``: Table 4.5's L2 gain study, an axis ``controller.l1.l2`` over
the values of campaign.py's Table 4.5 cases, with their profile, law and handling, and the
profile's own L2 (Table 4.6: 14.4 pi, the thesis' choice) marked."""
from __future__ import annotations

from csad_model.config import ConfigError

from .study_spec import REFERENCE, Axis, Case, StudySpec, check_param, declared_parameters

THESIS_MARK = "4.7 L1 MRS"        # the lab-2 choice: L1 with MRS, Table 4.6 gains


def _fields(case):
    """(table, label, profile, law, handling, controller overrides, thesis values) of a campaign
    case (a ``campaign.Case``, or any object with those attributes, or a plain tuple in that
    order)."""
    if isinstance(case, (tuple, list)) and not hasattr(case, "_fields"):
        table, label, profile, law, handling, ctl, thesis = case[:7]
    else:
        g = getattr
        table, label, profile = g(case, "table"), g(case, "label"), g(case, "profile")
        law, handling = g(case, "law"), g(case, "handling")
        ctl = g(case, "controller", None) or g(case, "overrides", None) or {}
        thesis = g(case, "thesis", ())
    return str(table), str(label), str(profile), law, handling, dict(ctl or {}), tuple(thesis)


def thesis_cases() -> list[Case]:
    from . import campaign
    declared = declared_parameters()
    out = []
    for case in campaign.CASES:
        table, label, profile, law, handling, ctl, thesis = _fields(case)
        fixed = {}
        if law is not None:
            fixed["controller.law"] = check_param("controller.law", law, declared)
        if handling is not None:
            fixed["controller.handling"] = check_param("controller.handling", handling,
                                                       declared)
        for k, v in ctl.items():
            name = f"controller.{k}"
            fixed[name] = check_param(name, v, declared)
        out.append(Case(f"{table} {label}", profile, fixed, table, thesis))
    return out


def thesis_spec(seeds=(1, 2, 3), max_time_s: float = 1500.0) -> StudySpec:
    cases = tuple(thesis_cases())
    return StudySpec(
        name="thesis", profile=cases[0].profile, cases=cases, seeds=tuple(seeds),
        max_time_s=float(max_time_s),
        metrics=("iae", "iaew", "iadc", "energy", "iae_ref", "iaew_ref", "completed",
                 "sim_time_s"),
        mark=THESIS_MARK if any(c.label == THESIS_MARK for c in cases) else "",
        description="the thesis campaign (campaign.py's cases): Monte Carlo over seeds")


L2 = "controller.l1.l2"


def l2_spec(seeds=(1, 2, 3), max_time_s: float = 1500.0) -> StudySpec:
    """Table 4.5 as a study: campaign.py's Table 4.5 cases, as one axis of L2 values."""
    cases = [c for c in thesis_cases() if c.table == "4.5"]
    if not cases or any(L2 not in c.fixed for c in cases):
        raise ConfigError("campaign.py has no Table 4.5 cases with controller l1.l2 overrides")
    rest = [{k: v for k, v in c.fixed.items() if k != L2} for c in cases]
    if any(r != rest[0] for r in rest) or len({c.profile for c in cases}) != 1:
        raise ConfigError("campaign.py's Table 4.5 cases differ in more than L2: "
                          + "; ".join(f"{c.label}: {c.profile} {c.fixed}" for c in cases))
    return StudySpec(
        name="l2", profile=cases[0].profile, fixed=dict(rest[0]),
        axes=(Axis(L2, tuple(c.fixed[L2] for c in cases)),), sampling="grid",
        seeds=tuple(seeds), max_time_s=float(max_time_s),
        metrics=("iae", "iaew", "iadc", "energy", "e_max", "completed", "sim_time_s"),
        reference=True, mark=REFERENCE,
        description="Table 4.5 (campaign.py's cases): the L1 predictor gain L2 on lab2, "
                    + ", ".join(f"{c.label} (thesis IAE/IAEW/IADC {'/'.join(map(str, c.thesis))})"
                                for c in cases))
