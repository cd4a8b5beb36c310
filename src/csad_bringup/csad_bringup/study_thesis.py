"""``--study thesis``: the thesis campaign of ``campaign.py`` as a study (its cases imported,
not copied): one case per campaign case, its profile, law, handling and controller overrides."""
from __future__ import annotations

from .study_spec import Case, StudySpec, check_param, declared_parameters

THESIS_MARK = "4.7 L1 MRS"        # the lab-2 choice: L1 with MRS, Table 4.6 gains


def _fields(case):
    """(table, label, profile, law, handling, controller overrides, thesis values) of a campaign
    case, whether a tuple in campaign.py's order or an object with those attributes."""
    if isinstance(case, (tuple, list)):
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
