"""The study engine on real dask clusters: a worker killed mid-study by PID, a study killed and
resumed, a run that raises, the thesis campaign as a study, the end of a study (front, best
profile). Every study is short (a 0.5 m square, 60 s runs)."""
import json
import os
import signal
import subprocess

import pytest
import yaml
from study_helpers import by_key, complete_rows, small_study, study_cmd, wait_for

pytestmark = pytest.mark.system

N_RUNS = 4 * 4 + 4          # 4 L2 values x 4 seeds, and the reference (the profile's L2) x 4


@pytest.fixture(scope="module")
def serial(tmp_path_factory, pinned_env):
    """The small study run serially (no dask): the table the others must reproduce. In a fresh
    process, as the others: the code they import is the tree's as it is now."""
    tmp = tmp_path_factory.mktemp("serial")
    study = small_study(tmp / "small.yaml")
    r = subprocess.run(study_cmd(study, tmp / "out", "--serial"), env=pinned_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((tmp / "out" / "study.json").read_text())
    assert s["complete"] and s["computed"] == N_RUNS and s["failed"] == 0
    return study, by_key(tmp / "out" / "results.csv")


def test_a_worker_killed_mid_study_loses_no_run(tmp_path, cluster, serial, pinned_env):
    from distributed import Client
    study, expected = serial
    addr = cluster.scheduler()
    cluster.worker("w1")
    victim = cluster.worker("w2")
    names = cluster.wait_workers(2)
    out = tmp_path / "out"
    client = subprocess.Popen(study_cmd(study, out, "--scheduler", addr), env=pinned_env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with Client(addr, timeout="30s") as c:
            # mid-study: rows written, and the victim busy with runs of its own
            in_flight = wait_for(lambda: len(complete_rows(out / "results.csv")) >= 2 and (
                c.processing().get(names["w2"]) or None), 120, "rows and a busy worker w2")
            os.kill(victim.pid, signal.SIGKILL)
            rows_at_kill = len(complete_rows(out / "results.csv"))
        stdout, _ = client.communicate(timeout=300)
    finally:
        if client.poll() is None:
            client.kill()
            client.wait()
    assert victim.wait(timeout=10) == -signal.SIGKILL
    assert in_flight and rows_at_kill < N_RUNS, "the worker was killed after the study ended"
    assert client.returncode == 0, stdout + cluster.log("scheduler.log")
    got = by_key(out / "results.csv")              # every run present once (by_key checks)
    assert len(complete_rows(out / "results.csv")) == N_RUNS
    assert got == expected                         # the numbers of the serial run, exactly
    summary = json.loads((out / "study.json").read_text())
    assert summary["computed"] == N_RUNS and summary["lost"] == 0


def test_a_killed_study_resumes_without_recomputing(tmp_path, serial, pinned_env):
    study, expected = serial
    out = tmp_path / "out"
    cmd = study_cmd(study, out, "--jobs", "2")
    # the client and its LocalCluster in a session of their own: SIGKILL takes them all
    p = subprocess.Popen(cmd, env=pinned_env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for(lambda: len(complete_rows(out / "results.csv")) >= 4 or p.poll() is not None,
                 180, "four rows")
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=10)

    def group_gone():
        try:
            os.killpg(p.pid, 0)
            return False
        except ProcessLookupError:
            return True
    wait_for(group_gone, 30, "every process of the killed study to end")
    done = len(complete_rows(out / "results.csv"))
    assert 4 <= done < N_RUNS, f"{done} rows: the study was not killed mid-way"
    r = subprocess.run(cmd, env=pinned_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{done} already in" in r.stdout
    summary = json.loads((out / "study.json").read_text())
    assert summary["skipped"] == done and summary["computed"] == N_RUNS - done
    assert by_key(out / "results.csv") == expected
    # and once more: nothing at all to do
    r = subprocess.run(cmd + ["--serial"], env=pinned_env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and f"{N_RUNS} already in" in r.stdout and "0 to run" in r.stdout


def test_a_run_that_raises_is_recorded_and_the_study_goes_on(tmp_path, pinned_env):
    doc = {"name": "bad", "profile": "lab2", "max_time_s": 5.0, "seeds": [1, 2],
           "fixed": {"guidance.size_m": 0.5},
           "axes": {"controller.vessel": ["lab2_table44", "no_such_vessel"]}}
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(doc))
    r = subprocess.run(study_cmd(tmp_path / "bad.yaml", tmp_path / "out", "--jobs", "1"),
                       env=pinned_env, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    from csad_bringup.study_table import read_rows
    rows = read_rows(tmp_path / "out" / "results.csv")
    assert len(rows) == 4
    bad = [x for x in rows if x["controller.vessel"] == "no_such_vessel"]
    good = [x for x in rows if x["controller.vessel"] == "lab2_table44"]
    assert [x["status"] for x in bad] == ["error"] * 2 and all(
        "Traceback" in x["error"] and "no_such_vessel" in x["error"] for x in bad)
    assert [x["status"] for x in good] == ["ok"] * 2 and all(x["iae"] > 0 for x in good)
    s = json.loads((tmp_path / "out" / "study.json").read_text())
    assert s["failed"] == 2 and s["complete"]
    # the same command keeps them; --retry-failed runs (only) them again
    r = subprocess.run(study_cmd(tmp_path / "bad.yaml", tmp_path / "out", "--serial"),
                       env=pinned_env, capture_output=True, text=True, timeout=180)
    assert "4 already in" in r.stdout and "0 to run" in r.stdout
    r = subprocess.run(study_cmd(tmp_path / "bad.yaml", tmp_path / "out", "--serial",
                                 "--retry-failed"),
                       env=pinned_env, capture_output=True, text=True, timeout=180)
    assert "2 already in" in r.stdout and "2 to run" in r.stdout, r.stdout + r.stderr
    assert len(read_rows(tmp_path / "out" / "results.csv")) == 4


def test_thesis_study_gives_the_campaigns_numbers(tmp_path, pinned_env):
    from csad_bringup import campaign
    from csad_bringup.study_table import read_rows
    from csad_bringup.study_thesis import _fields
    r = subprocess.run(["ros2", "run", "csad_bringup", "study", "--study", "thesis", "--only",
                        "4.7 L1 MRS", "--seeds", "1", "--max-time", "30", "--jobs", "1",
                        "--out", str(tmp_path / "study"), "--no-progress", "--no-plots"],
                       env=pinned_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {x["case"]: x for x in read_rows(tmp_path / "study" / "results.csv")}
    idxs = [i for i, c in enumerate(campaign.CASES)
            if f"{_fields(c)[0]} {_fields(c)[1]}".startswith("4.7 L1 MRS")]
    assert len(rows) == len(idxs) >= 1
    campaign.run_campaign([1], 1, tmp_path / "campaign", max_time=30.0, cases=idxs,
                          progress=lambda *a: None)
    with open(tmp_path / "campaign" / "campaign.csv") as f:
        import csv
        theirs = list(csv.DictReader(f))
    assert len(theirs) == len(idxs)
    for t in theirs:
        ours = rows[f"{t['table']} {t['controller']}"]
        for m in ("iae", "iaew", "iadc"):             # campaign.csv prints 4 decimals
            assert f"{ours[m]:.4f}" == t[m], (t["controller"], m)
        assert f"{ours['sim_time_s']:.2f}" == t["time_s"]
        assert str(ours["completed"]) == t["completed"]


def test_the_end_of_a_study_front_figures_and_a_best_profile(tmp_path, pinned_env):
    from csad_bringup import twin
    from csad_bringup.study_table import read_rows
    study = small_study(tmp_path / "s.yaml", values=(11.3, 45.0, 90.0), seeds=(1,),
                        max_time_s=400.0, name="end")
    out = tmp_path / "out"
    r = subprocess.run(study_cmd(study, out, "--serial", plots=True), env=pinned_env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "study.json").read_text())
    assert s["usable"] == 4, "every run should complete the 0.5 m square"
    for f in ("pareto.png", "sensitivity_controller.l1.l2.png", "best_profile.yaml"):
        assert (out / f).stat().st_size > 1000 or f.endswith(".yaml")
    rows = read_rows(out / "results.csv")
    pts = {x["key"]: (x["iae"], x["iaew"], x["iadc"]) for x in rows}
    best = (s["best"]["iae"], s["best"]["iaew"], s["best"]["iadc"])
    assert best in pts.values()
    assert not any(all(q[k] <= best[k] for k in range(3)) and q != best for q in pts.values())
    # the profile file runs the best configuration: the twin gives the table's numbers
    header = (out / "best_profile.yaml").read_text().splitlines()[:3]
    assert any("scripts/run_4corner.sh --profile" in h for h in header)
    # run_4corner.sh sets law and handling itself: the command names the study's
    args = s["best"]["run_4corner"]
    assert args[args.index("--controller") + 1] == "l1"
    assert args[args.index("--handling") + 1] == "mrs" and args[args.index("--seed") + 1] == "1"
    res = twin.run(str(out / "best_profile.yaml"), seed=1, max_time_s=400.0, log=False)
    assert (res.metrics["total"]["iae"], res.metrics["total"]["iaew"],
            res.metrics["total"]["iadc"]) == best


def test_l2_study_is_table_4_5_of_the_campaign(tmp_path, pinned_env):
    import csv

    from csad_bringup import campaign
    from csad_bringup.study_table import read_rows
    from csad_bringup.study_thesis import _fields
    idxs = [i for i, c in enumerate(campaign.CASES) if _fields(c)[0] == "4.5"]
    r = subprocess.run(study_cmd("l2", tmp_path / "study", "--serial", "--seeds", "1,2",
                                 "--max-time", "20"),
                       env=pinned_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = read_rows(tmp_path / "study" / "results.csv")
    ours = {round(x["controller.l1.l2"], 9): x for x in rows if not x["case"] and x["seed"] == 2}
    wanted = {round(_fields(campaign.CASES[i])[5]["l1.l2"], 9): i for i in idxs}
    assert set(ours) == set(wanted)
    assert len(rows) == 2 * len(idxs)          # the reference (14.4 pi) is one of them: no row
    campaign.run_campaign([1, 2], 1, tmp_path / "campaign", max_time=20.0, cases=idxs,
                          progress=lambda *a: None)
    with open(tmp_path / "campaign" / "campaign.csv") as f:
        theirs = [t for t in csv.DictReader(f) if t["seed"] == "2"]
    assert len(theirs) == len(idxs)
    for t in theirs:
        i = next(i for i in idxs if _fields(campaign.CASES[i])[1] == t["controller"])
        x = ours[round(_fields(campaign.CASES[i])[5]["l1.l2"], 9)]
        assert x["seed"] == 2
        for m in ("iae", "iaew", "iadc"):
            assert f"{x[m]:.4f}" == t[m], (t["controller"], m)


def test_campaign_delegates_a_study_to_the_engine(tmp_path, pinned_env):
    from csad_bringup.study_table import read_rows
    r = subprocess.run(["ros2", "run", "csad_bringup", "campaign", "--study", "l2", "--seeds",
                        "1", "--max-time", "10", "--serial", "--out", str(tmp_path / "o"),
                        "--no-progress", "--no-plots"],
                       env=pinned_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "study l2: 3 runs (2 distinct)" in r.stdout
    assert len(read_rows(tmp_path / "o" / "results.csv")) == 2
