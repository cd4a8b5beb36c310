"""The thesis campaign (issue 12.9): its ordering checks, and the orderings themselves.

The claims of the thesis' text are data in ``campaign.CLAIMS``; each carries the verdict of our
reproduction (``expect``, from the 3-seed campaign; None where the margin is inside the
spread across seeds). The table tests run seed 1 of every case of a table with the twin and
assert each verdict, so a change that flips an ordering fails here and campaign.md must be
regenerated and re-read.
"""
import statistics

import pytest

from csad_bringup import campaign


def _run_table(table, seeds=(1,)):
    idxs = [i for i, c in enumerate(campaign.CASES) if c.table == table]
    return [campaign._one((i, s, 1500.0)) for i in idxs for s in seeds]


def _synthetic(values):
    """Per-run results of Table 3.3 with the given IAE per label (other metrics equal)."""
    out = []
    for i, c in enumerate(campaign.CASES):
        if c.table == "3.3":
            out.append({"idx": i, "seed": 1, "completed": True, "time_s": 100.0,
                        "iae": values[c.label], "iaew": 1.0, "iadc": 1.0, "iae_ref": None,
                        "iaew_ref": None})
    return out


@pytest.mark.core
def test_cases_are_named_and_the_command_line_drops_the_ros_arguments(monkeypatch):
    c = campaign.CASES[0]
    assert (c.table, c.label, c.profile, c.law, c.handling) == ("3.3", "NP-NV", "thesis_sim",
                                                              "npnv", "none")
    assert all(len(c.thesis) == 3 for c in campaign.CASES)
    seen = {}
    monkeypatch.setattr(campaign, "run_campaign",
                        lambda seeds, jobs, out, max_time, cases: seen.update(
                            seeds=seeds, jobs=jobs, cases=cases) or "")
    assert campaign.main(["--seeds", "2", "--jobs", "1", "--tables", "4.5", "--out",
                          "/tmp/unused", "--ros-args", "-r", "__ns:=/x"]) == 0
    assert seen["seeds"] == [1, 2] and seen["jobs"] == 1
    assert [campaign.CASES[i].table for i in seen["cases"]] == ["4.5", "4.5"]


def _verdict(results, text_start):
    tm = campaign.means(results)
    [(claim, ok, detail)] = [v for v in campaign.check_claims(tm)
                             if v[0].text.startswith(text_start)]
    return ok, detail


@pytest.mark.core
def test_a_claim_is_checked_on_the_numbers_both_ways():
    base = {"NP-NV": 101.0, "L1 unconstr.": 85.0, "L1 MRS": 86.0, "I&I unconstr.": 70.0,
            "I&I MRS": 75.0}
    ok, detail = _verdict(_synthetic(base), "I&I unconstrained has the lowest IAE")
    assert ok and "I&I unconstr. 70.0" in detail
    ok, detail = _verdict(_synthetic({**base, "I&I unconstr.": 90.0}),
                          "I&I unconstrained has the lowest IAE")
    assert not ok and "I&I MRS 75.0 (I&I unconstr.: 90.0)" in detail
    ok, _ = _verdict(_synthetic(base), "All the adaptive controllers reduce")
    assert ok
    ok, detail = _verdict(_synthetic({**base, "L1 MRS": 102.0}),
                          "All the adaptive controllers reduce")
    assert not ok and "L1 MRS 102 >= NP-NV 101" in detail


@pytest.mark.core
def test_every_claim_names_cases_of_its_table_and_a_failed_one_says_why():
    labels = {}
    for c in campaign.CASES:
        labels.setdefault(c.table, {})[c.label] = {k: 1.0 + 0.01 * len(c.label)
                                                   for k in campaign.KEYS}
    for c in campaign.CLAIMS:
        assert c.table in campaign.TABLES
        c.check(labels[c.table])                  # every case it names exists
        if c.expect is False:
            assert c.why, c.text


@pytest.mark.system
@pytest.mark.parametrize("table", ["3.3", "4.2", "4.5", "4.7"])
def test_the_orderings_of_the_table_are_as_reported(table, tmp_path):
    results = _run_table(table)
    assert all(r["completed"] for r in results)
    verdicts = campaign.check_claims(campaign.means(results), table)
    assert len(verdicts) == sum(c.table == table for c in campaign.CLAIMS)
    wrong = [(c.text, ok, d) for c, ok, d in verdicts if c.expect is not None and ok != c.expect]
    assert not wrong, wrong
    md = campaign.report(results, [1], sorted({r["idx"] for r in results}))
    assert f"### {campaign.TITLES[table]}" in md and "Ordering claims" in md


@pytest.mark.system
def test_ii_iaew_spread_across_seeds_under_5_percent_on_thesis_sim():
    """Issue 12: the one-sided I&I update gave IAEW 1933 +- 203 (10 %)."""
    [idx] = [i for i, c in enumerate(campaign.CASES)
             if c.table == "3.3" and c.label == "I&I unconstr."]
    results = [campaign._one((idx, s, 1500.0)) for s in (1, 2, 3)]
    vals = [r["iaew"] for r in results]
    assert statistics.stdev(vals) / statistics.mean(vals) < 0.05, vals
    assert campaign.spread(results, idx) == pytest.approx(
        statistics.stdev(vals) / statistics.mean(vals))
