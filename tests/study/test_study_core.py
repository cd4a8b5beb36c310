"""The pure parts of the study engine: study files, sampling, run keys, the result table, the
Pareto front and the best profile. No dask, no processes."""
import itertools
import json
import math
import random

import pytest
import yaml

from csad_bringup import profiles, study_pareto, study_spec, study_table
from csad_bringup.study_run import code_version, resolve, resolved_dict, run_key
from csad_model.config import ConfigError

pytestmark = pytest.mark.core

DECLARED = study_spec.declared_parameters()


def parse(**doc):
    doc.setdefault("profile", "lab2")
    return study_spec.parse(doc, declared=DECLARED)


# ---- study files -----------------------------------------------------------------------------

def test_the_declared_names_are_the_names_of_every_resolved_profile():
    # a study names parameters exactly as the profiles (and the nodes) do
    for name in profiles.available():
        prof = profiles.load_profile(name)
        flat = {f"{n}.{k}" for n, d in resolved_dict(prof).items() for k in _flat(d)}
        assert flat == set(DECLARED)


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def test_unknown_name_is_refused_with_near_matches():
    with pytest.raises(ConfigError) as e:
        parse(axes={"controller.l1.gamma": [1.0, 2.0]})
    assert "unknown parameter 'controller.l1.gamma'" in str(e.value)
    assert "controller.l1.gamma_w" in str(e.value)
    with pytest.raises(ConfigError) as e:
        parse(fixed={"controler.law": "npnv"})
    assert "controller.law" in str(e.value)
    with pytest.raises(ConfigError) as e:
        parse(axes={"boat.speed": [1.0]})
    assert "plant" in str(e.value)


def test_values_are_checked_against_the_parameters_ranges_and_choices():
    with pytest.raises(ConfigError, match=r"controller\.l1\.l2: -1\.0 is out of range"):
        parse(axes={"controller.l1.l2": [10.0, -1.0]})
    with pytest.raises(ConfigError, match="unknown law 'l2'"):
        parse(fixed={"controller.law": "l2"})
    with pytest.raises(ConfigError, match="expected 3 values"):
        parse(axes={"controller.mrs.sat_m": {"lo": [1, 1], "hi": [2, 2]}})
    with pytest.raises(ConfigError, match="lo/hi"):
        parse(axes={"controller.law": {"lo": 0, "hi": 1}})
    with pytest.raises(ConfigError, match="unknown metric 'iea'; did you mean iae"):
        parse(metrics=["iea"])
    with pytest.raises(ConfigError, match="unknown study key"):
        parse(axis={"controller.l1.l2": [1.0]})
    with pytest.raises(ConfigError, match="repeats a seed"):
        parse(seeds=[1, 2, 1])
    with pytest.raises(ConfigError, match="same length"):
        parse(sampling="list", axes={"controller.l1.l2": [10.0, 20.0],
                                     "controller.l1.gamma_w": [1.0]})


def test_shipped_study_files_load():
    for name in study_spec.available():
        if name not in study_spec.BUILTIN:
            spec = study_spec.load(study_spec.study_path(name))
            assert study_spec.expand(spec)


# ---- sampling --------------------------------------------------------------------------------

def test_grid_is_the_cartesian_product_and_list_the_zip():
    a = {"controller.l1.l2": [10.0, 20.0, 30.0], "controller.mrs.rate_factor": {"lo": 1.0,
                                                                                "hi": 1.5, "n": 3}}
    pts = parse(axes=a).points()
    assert len(pts) == 9
    assert {(p["controller.l1.l2"], p["controller.mrs.rate_factor"]) for p in pts} == set(
        itertools.product([10.0, 20.0, 30.0], [1.0, 1.25, 1.5]))
    pts = parse(sampling="list", axes={"controller.l1.l2": [10.0, 20.0],
                                       "controller.l1.gamma_w": [1.0, 2.0]}).points()
    assert pts == [{"controller.l1.l2": 10.0, "controller.l1.gamma_w": 1.0},
                   {"controller.l1.l2": 20.0, "controller.l1.gamma_w": 2.0}]


@pytest.mark.parametrize("n", [1, 7, 40])
def test_latin_hypercube_has_one_point_per_stratum_on_every_axis(n):
    axes = {"controller.l1.l2": {"lo": 10.0, "hi": 50.0},
            "controller.l1.gamma_w": {"lo": 100.0, "hi": 10000.0, "log": True},
            "controller.mrs.sat_m": {"lo": [1.0, 1.0, 1.0], "hi": [3.0, 2.0, 1.5]}}
    spec = parse(axes=axes, sampling="lhs", samples=n, sampling_seed=3)
    pts = spec.points()
    assert len(pts) == n
    u_l2 = [(p["controller.l1.l2"] - 10.0) / 40.0 for p in pts]
    u_g = [math.log(p["controller.l1.gamma_w"] / 100.0) / math.log(100.0) for p in pts]
    u_m = [(p["controller.mrs.sat_m"][1] - 1.0) / 1.0 for p in pts]
    for us in (u_l2, u_g, u_m):
        assert sorted(int(u * n) for u in us) == list(range(n))
    # one u per vector axis: every element at the same fraction of its range
    for p in pts:
        m = p["controller.mrs.sat_m"]
        assert (m[0] - 1.0) / 2.0 == pytest.approx((m[2] - 1.0) / 0.5)
    assert spec.points() == pts                          # the seed fixes the sample
    assert parse(axes=axes, sampling="lhs", samples=n, sampling_seed=4).points() != pts or n == 1


def test_random_sampling_is_seeded_and_in_range():
    axes = {"controller.l1.l2": {"lo": 10.0, "hi": 50.0}}
    a = parse(axes=axes, sampling="random", samples=50, sampling_seed=1).points()
    b = parse(axes=axes, sampling="random", samples=50, sampling_seed=2).points()
    assert a == parse(axes=axes, sampling="random", samples=50, sampling_seed=1).points()
    assert a != b
    assert all(10.0 <= p["controller.l1.l2"] <= 50.0 for p in a + b)


def test_expand_runs_every_case_point_and_seed():
    spec = parse(axes={"controller.l1.l2": [10.0, 20.0]}, seeds=[3, 4, 5], reference=True,
                 fixed={"controller.handling": "mrs"})
    runs = study_spec.expand(spec, DECLARED)
    assert len(runs) == 2 * 3 + 3
    assert sorted((r.point.get("controller.l1.l2"), r.seed) for r in runs if r.case == "") == \
        sorted(itertools.product([10.0, 20.0], [3, 4, 5]))
    for r in runs:
        ov = r.overrides()
        assert ov["plant"]["seed"] == r.seed and ov["controller"]["handling"] == "mrs"


# ---- run keys --------------------------------------------------------------------------------

def test_run_key_follows_the_resolved_configuration_and_the_code():
    spec = parse(axes={"controller.l1.l2": [10.0, 20.0]}, seeds=[1, 2])
    runs = study_spec.expand(spec, DECLARED)
    code = code_version()
    keys = [run_key(resolve(r), 30.0, code) for r in runs]
    assert len(set(keys)) == 4                                    # every change shows
    assert keys == [run_key(resolve(r), 30.0, code) for r in runs]   # and nothing else does
    assert run_key(resolve(runs[0]), 31.0, code) != keys[0]
    assert run_key(resolve(runs[0]), 30.0, code + "x") != keys[0]
    # an override equal to the profile's own value is the same run as no override at all
    l2 = profiles.load_profile("lab2").controller.l1.l2
    same = parse(fixed={"controller.l1.l2": l2})
    base = parse()
    k1 = run_key(resolve(study_spec.expand(same, DECLARED)[0]), 30.0, code)
    k2 = run_key(resolve(study_spec.expand(base, DECLARED)[0]), 30.0, code)
    assert k1 == k2


def test_resolve_is_load_profile_with_the_overrides():
    spec = parse(axes={"controller.l1.l2": [10.0, 20.0],
                       "controller.mrs.sat_m": [[3.0, 1.5, 1.2], [2.0, 1.0, 1.0]]},
                 fixed={"controller.law": "ii", "guidance.size_m": 0.5,
                        "plant.mocap.faults.freeze_rate": 0.1, "pipeline.feedback": "truth"},
                 seeds=[1, 7])
    for run in study_spec.expand(spec, DECLARED):
        direct = profiles.load_profile(run.profile, **run.overrides())
        assert resolved_dict(resolve(run)) == resolved_dict(direct)
        assert resolve(run) == direct
    with pytest.raises(ConfigError, match="node controller"):
        resolve(study_spec.RunSpec("", {}, 1, "lab2", {"controller.ii.phi_ratio": [2.0, 3.0]}))


# ---- the result table ------------------------------------------------------------------------

def _row(key, **kw):
    return {"key": key, "case": "c,1", "seed": 1, "iae": 0.1 + 0.2, "status": "ok",
            "wall_s": 1.0 / 3.0, "worker": "w", "error": "", **kw}


def test_table_round_trips_floats_exactly_and_keeps_one_row_per_key(tmp_path):
    cols = study_table.columns(["controller.mrs.sat_m"], ["iae"])
    t = study_table.ResultTable(tmp_path / "r.csv", cols)
    rng = random.Random(5)
    vals = [rng.uniform(-1e6, 1e6) * 10 ** rng.randint(-12, 3) for _ in range(50)]
    for i, v in enumerate(vals):
        assert t.append(_row(f"k{i}", iae=v, **{"controller.mrs.sat_m": [v, 1.0, 2.0]}))
    assert not t.append(_row("k3", iae=0.0))
    assert t.append_many([_row("k3"), _row("n1"), _row("n2", status="error",
                                                       error="Traceback\n  line\nBoom: x")]) == 2
    rows = study_table.read_rows(tmp_path / "r.csv")
    assert [r["key"] for r in rows] == [f"k{i}" for i in range(50)] + ["n1", "n2"]
    assert [r["iae"] for r in rows[:50]] == vals
    assert rows[7]["controller.mrs.sat_m"] == [vals[7], 1.0, 2.0]
    assert rows[-1]["error"] == "Traceback\n  line\nBoom: x" and rows[0]["case"] == "c,1"
    again = study_table.ResultTable(tmp_path / "r.csv", cols)
    assert set(again.done) == {r["key"] for r in rows}


def test_a_torn_last_row_is_cut_and_another_studys_table_refused(tmp_path):
    cols = study_table.columns([], ["iae"])
    p = tmp_path / "r.csv"
    t = study_table.ResultTable(p, cols)
    t.append(_row("a"))
    t.append(_row("b"))
    whole = p.read_bytes()
    p.write_bytes(whole + b"c,x,1,0.3,o")               # killed inside a write
    t2 = study_table.ResultTable(p, cols)
    assert set(t2.done) == {"a", "b"} and p.read_bytes() == whole
    t2.append(_row("c"))
    assert [r["key"] for r in study_table.read_rows(p)] == ["a", "b", "c"]
    with pytest.raises(ConfigError, match="another study"):
        study_table.ResultTable(p, study_table.columns(["controller.l1.l2"], ["iae"]))


def test_forget_drops_rows_and_they_can_be_written_again(tmp_path):
    cols = study_table.columns([], ["iae"])
    p = tmp_path / "r.csv"
    t = study_table.ResultTable(p, cols)
    t.append_many([_row("a"), _row("b", status="error", error="Traceback\nX"), _row("c")])
    assert t.forget(["b", "zz"]) == 1
    assert [r["key"] for r in study_table.read_rows(p)] == ["a", "c"]
    assert t.append(_row("b", iae=2.5))
    rows = study_table.read_rows(p)
    assert [(r["key"], r["status"], r["iae"]) for r in rows] == [
        ("a", "ok", 0.1 + 0.2), ("c", "ok", 0.1 + 0.2), ("b", "ok", 2.5)]
    assert set(study_table.ResultTable(p, cols).done) == {"a", "b", "c"}


# ---- Pareto front ----------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(5))
def test_pareto_front_is_exactly_the_non_dominated_points(seed):
    rng = random.Random(seed)
    pts = [tuple(rng.choice([rng.random(), round(rng.random(), 1)]) for _ in range(3))
           for _ in range(60)]
    pts += pts[:3]                                       # duplicates dominate neither
    front = set(study_pareto.pareto_front(pts))
    for i, p in enumerate(pts):
        dominated = any(all(q[k] <= p[k] for k in range(3)) and q != p for q in pts)
        assert (i in front) == (not dominated)
    for i in set(range(len(pts))) - front:               # every other point is beaten by one
        assert any(study_pareto.dominates(pts[j], pts[i]) for j in front)


def _cfg(case, point, seeds, metrics_per_seed, completed=True):
    c = study_pareto.Config(case, point, "lab2", {})
    c.seeds = list(seeds)
    c.rows = [{"iae": a, "iaew": b, "iadc": d, "completed": completed, "status": "ok"}
              for a, b, d in metrics_per_seed]
    return c


def test_analyse_averages_over_seeds_and_picks_the_best_on_the_front():
    cfgs = [
        _cfg("thesis", {}, [1, 2], [(10, 100, 10), (12, 100, 10)]),          # mean 11, 100, 10
        _cfg("", {"a": 1}, [1, 2], [(9, 90, 9), (9, 90, 9)]),                # dominates thesis
        _cfg("", {"a": 2}, [1, 2], [(5, 300, 30), (5, 300, 30)]),            # front, worse sum
        _cfg("", {"a": 3}, [1, 2], [(1, 1, 1)], completed=True),             # a seed missing
        _cfg("", {"a": 4}, [1, 2], [(1, 1, 1), (1, 1, 1)], completed=False),  # did not finish
    ]
    out = study_pareto.analyse(cfgs, mark_label="thesis", weights={"iae": 1, "iaew": 1,
                                                                    "iadc": 1})
    assert out.usable == [0, 1, 2]
    assert out.points[0] == (11, 100, 10)
    assert {out.usable[k] for k in out.front} == {1, 2}
    assert out.mark == 0 and out.best == 1 and out.scale == (11, 100, 10)
    out = study_pareto.analyse(cfgs, mark_label="thesis", weights={"iae": 1})
    assert out.best == 2                               # IAE alone: the lowest IAE on the front


def test_best_profile_file_loads_with_its_overrides(tmp_path):
    base = profiles.profile_path("lab2")
    flat = {"controller.l1.l2": 22.5, "controller.mrs.sat_m": [3.0, 1.5, 1.2],
            "controller.law": "l1", "guidance.size_m": 1.0}
    p = study_pareto.write_profile(tmp_path / "best.yaml", base, flat, "a header\nline 2")
    text = p.read_text()
    assert text.startswith("# a header\n# line 2\n")
    prof = profiles.load_profile(str(p))
    assert prof.controller.l1.l2 == 22.5 and prof.controller.mrs.sat_m == (3.0, 1.5, 1.2)
    assert prof.guidance.size_m == 1.0
    ref = profiles.load_profile("lab2", controller={"l1.l2": 22.5, "mrs.sat_m": [3.0, 1.5, 1.2]},
                                guidance={"size_m": 1.0})
    assert resolved_dict(prof) == resolved_dict(ref)
    assert json.dumps(resolved_dict(prof), sort_keys=True)


# ---- the command and the workers' guard --------------------------------------------------------

def test_the_command_refuses_a_bad_study_with_the_reason(tmp_path, capsys):
    from csad_bringup import study
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(
        {"profile": "lab2", "axes": {"controller.mrs.satm": [[1, 1, 1]]}}))
    assert study.main(["--study", str(tmp_path / "bad.yaml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'controller.mrs.satm'" in err and "controller.mrs.sat_m" in err
    assert study.main(["--study", "no_such_study"]) == 2
    assert "expected one of" in capsys.readouterr().err and not (tmp_path / "results.csv").exists()


def test_a_worker_with_other_sources_refuses_to_run():
    from csad_bringup.study_run import CodeVersionMismatch, execute
    run = study_spec.expand(parse(max_time_s=1.0), DECLARED)[0]
    with pytest.raises(CodeVersionMismatch, match="the workspaces differ"):
        execute([("k", resolve(run), 1.0)], ["iae"], "src-000000000000")
    rows = execute([("k", resolve(run), 1.0)], ["iae", "completed"], code_version())
    assert rows[0]["status"] == "ok" and rows[0]["completed"] is False and rows[0]["iae"] > 0


def test_log_metrics_and_their_window_are_part_of_a_study_and_its_keys():
    spec = parse(metrics=["iae", "excursion_m", "recovery_s"], after_s=80.0)
    assert spec.after_s == 80.0 and spec.log_options() == {"after_s": 80.0, "paths": False}
    assert parse().log_options() is None                   # no log kept without log metrics
    with pytest.raises(ConfigError, match="after_s"):
        parse(after_s=-1.0)
    prof = resolve(study_spec.expand(spec)[0])
    keys = {run_key(prof, 900.0, "c"), run_key(prof, 900.0, "c", spec.log_options()),
            run_key(prof, 900.0, "c", {"after_s": 60.0, "paths": False})}
    assert len(keys) == 3
    assert run_key(prof, 900.0, "c", None) == run_key(prof, 900.0, "c")
