"""The single-failure study (``campaign --study thruster-failure``, issue 17): the excursion and
recovery measures on synthetic paths with known answers, the study's cases and table, a lost bow
thruster mid-leg in the loop (never commanded afterwards, the test completes), and a short study
on the Dask engine whose table's excursion is the one computed from the run's log."""
import math
from pathlib import Path

import numpy as np
import pytest

from csad_bringup import study_failure as sf
from csad_bringup.twin import LOG_COLUMNS

SIX = str(Path(__file__).with_name("lab2_six.yaml"))
COL = {c: i for i, c in enumerate(LOG_COLUMNS)}


def _square_leg_path(bump_m=0.0, bump_at_s=5.0, dt=0.1):
    """A straight leg (0, 0) -> (2, 0) at 0.2 m/s, heading 0, with a triangular sideways bump
    of ``bump_m`` (peak at bump_at_s, 2 s wide), then holding (2, 0); leg 0 throughout."""
    t = np.arange(0.0, 15.0 + dt / 2, dt)
    x = np.minimum(0.2 * t, 2.0)
    y = bump_m * np.clip(1.0 - np.abs(t - bump_at_s), 0.0, None)
    eta = np.column_stack([x, y, np.zeros_like(t)])
    tgt = np.tile([2.0, 0.0, 0.0], (len(t), 1))
    return t, eta, tgt, np.zeros(len(t))


# ---------------------------------------------------------------------------- the measures
@pytest.mark.core
def test_track_error_of_points_against_a_segment_and_an_arc_by_hand():
    a, b = (0.0, 0.0, 0.0), (2.0, 0.0, 0.0)
    assert sf.track_error((1.0, 0.3, 0.0), a, b) == pytest.approx((0.3, 0.0))
    assert sf.track_error((2.3, 0.4, 0.0), a, b) == pytest.approx((0.5, 0.0))   # beyond b
    assert sf.track_error((-0.3, 0.0, 0.0), a, b) == pytest.approx((0.3, 0.0))  # before a
    # a turn on the spot 0 -> 45 deg: inside the arc no heading error, beyond it the overshoot
    c, d = (1.0, 1.0, 0.0), (1.0, 1.0, math.radians(45.0))
    assert sf.track_error((1.0, 1.0, math.radians(20.0)), c, d) == pytest.approx((0.0, 0.0))
    pos, head = sf.track_error((1.0, 1.2, math.radians(50.0)), c, d)
    assert pos == pytest.approx(0.2) and head == pytest.approx(math.radians(5.0))
    # the short way round across +-pi
    e, f = (0.0, 0.0, math.radians(170.0)), (0.0, 0.0, math.radians(-170.0))
    assert sf.track_error((0.0, 0.0, math.radians(180.0)), e, f)[1] == pytest.approx(0.0,
                                                                                     abs=1e-12)
    assert sf.track_error((0.0, 0.0, math.radians(160.0)), e, f)[1] == pytest.approx(
        math.radians(10.0))


@pytest.mark.core
def test_excursion_is_the_largest_bump_after_the_failure_time():
    t, eta, tgt, leg = _square_leg_path(bump_m=0.25, bump_at_s=5.0)
    m, deg = sf.excursion(t, eta, tgt, leg, t_from_s=2.0)
    assert m == pytest.approx(0.25) and deg == 0.0
    # a bump before the window does not count; nothing else leaves the track
    assert sf.excursion(t, eta, tgt, leg, t_from_s=6.5) == pytest.approx((0.0, 0.0))
    # a heading bump of 3 deg at 8 s on a leg of constant heading
    eta2 = eta.copy()
    eta2[:, 2] = math.radians(3.0) * np.clip(1.0 - np.abs(t - 8.0), 0.0, None)
    assert sf.excursion(t, eta2, tgt, leg, t_from_s=2.0)[1] == pytest.approx(3.0)


@pytest.mark.core
def test_tracks_of_several_legs_start_at_the_previous_target():
    # leg 0 to (2, 0), leg 1 to (2, 2); 0.1 m off leg 1's track (x = 2.1) counts against it, not
    # against leg 0's segment
    t = np.arange(6, dtype=float)
    eta = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2.1, 0.5, 0], [2.1, 1.5, 0], [2, 2, 0]],
                   dtype=float)
    tgt = np.array([[2, 0, 0]] * 3 + [[2, 2, 0]] * 3, dtype=float)
    leg = np.array([0, 0, 0, 1, 1, 1])
    assert sf.leg_tracks(t, tgt, leg, (0, 0, 0)) == {0: ((0, 0, 0), (2, 0, 0)),
                                                     1: ((2, 0, 0), (2, 2, 0))}
    where = {}
    assert sf.excursion(t, eta, tgt, leg, 0.0, where=where)[0] == pytest.approx(0.1)
    assert where == {"m": 2, "deg": None}                           # on leg 2 (1-based)


@pytest.mark.core
def test_recovery_is_the_time_to_get_inside_the_tolerance_of_the_legs_target():
    t, eta, tgt, leg = _square_leg_path()
    # x = 0.2 t reaches 2 - 0.1 = 1.9 m at t = 9.5 s
    assert sf.recovery_time(t, eta, tgt, leg, t_from_s=4.0) == pytest.approx(5.5)
    # with a heading error of 3 deg until 12 s, not recovered before 12 s (tolerance 2 deg)
    eta2 = eta.copy()
    eta2[t < 12.0 - 1e-9, 2] = math.radians(3.0)
    assert sf.recovery_time(t, eta2, tgt, leg, t_from_s=4.0) == pytest.approx(8.0)
    # never inside: None
    far = eta.copy()
    far[:, 0] = np.minimum(far[:, 0], 1.5)
    assert sf.recovery_time(t, far, tgt, leg, t_from_s=4.0) is None


@pytest.mark.core
def test_log_outcome_reads_the_twins_log_columns():
    t, eta, tgt, leg = _square_leg_path(bump_m=0.2)
    log = np.zeros((len(t), len(LOG_COLUMNS)))
    log[:, COL["t"]] = t
    log[:, [COL["x"], COL["y"], COL["psi"]]] = eta
    log[:, [COL["x_t"], COL["y_t"], COL["psi_t"]]] = tgt
    log[:, COL["leg"]] = leg
    out = sf.log_outcome(log, 3.0)
    assert out["excursion_m"] == pytest.approx(0.2)
    assert out["recovery_s"] == pytest.approx(6.5)
    path = sf.path_of(log)
    assert path.shape == (len(range(0, len(t), sf.PATH_EVERY)), 3)
    assert path[1, 0] == pytest.approx(t[sf.PATH_EVERY])


# ---------------------------------------------------------------------------- the study
@pytest.mark.core
def test_the_study_has_one_case_per_law_and_thruster_and_refuses_a_profile_without_six():
    from csad_bringup.study import Plan
    from csad_model.config import ConfigError
    spec = sf.failure_spec(SIX)
    assert len(spec.cases) == 3 * 7
    assert len({c.label for c in spec.cases}) == 21
    lost = [c.fixed.get(sf.FAILURE_KEY) for c in spec.cases]
    assert sum(v is None for v in lost) == 3                        # the baselines
    assert sorted(v[1] for v in lost if v) == sorted(list(range(1, 7)) * 3)
    assert all(v[0] == 1 and v[2] == sf.AT_S and v[3] == 0.0 for v in lost if v)
    assert {(c.fixed["controller.law"], c.fixed["controller.handling"])
            for c in spec.cases} == {("npnv", "none"), ("l1", "mrs"), ("ii", "mrs")}
    plan = Plan(spec)
    assert len(plan.runs) == len(plan.first) == 21                  # 21 distinct runs
    with pytest.raises(ConfigError, match="thrusters.model: six"):
        sf.failure_spec("thesis_sim")
    # the default profile lab2 has the six thrusters: the study runs on it as on lab2_six
    # (which differs from it only in the attained force)
    assert sf.failure_spec().profile == "lab2"


@pytest.mark.core
def test_the_table_has_one_row_per_law_and_thruster_worst_over_seeds():
    rows = {}
    for c in sf.cases():
        rows[c.label] = [
            {"status": "ok", "completed": True, "sim_time_s": 300.0 + c.thruster + s,
             "excursion_m": 0.1 * c.thruster + 0.01 * s, "excursion_deg": 1.0 + s,
             "recovery_s": 10.0 + s, "iae": 50.0, "energy": 7.0} for s in (1, 2)]
    rows["L1 MRS | lost 3 bow_port"][1]["recovery_s"] = None        # one seed never recovers
    summ = sf.summarise(rows)
    assert [(s["case"].law_label, s["case"].thruster) for s in summ] == [
        (lab, i) for lab, _, _ in sf.LAWS for i in range(7)]
    s3 = next(s for s in summ if s["case"].label == "L1 MRS | lost 3 bow_port")
    assert s3["excursion_m"] == pytest.approx(0.32) and s3["excursion_deg"] == 3.0
    assert s3["recovery_s"] is None and s3["time_lost_s"] == pytest.approx(3.0)
    md = sf.table_md(summ).splitlines()
    assert len(md) == 2 + 21
    assert "| L1 MRS | 3 bow_port | 2/2 |" in md[2 + 7 + 3] and "not recovered" in md[2 + 10]


@pytest.mark.system
def test_lost_bow_thruster_mid_leg_is_never_commanded_and_the_test_completes():
    """The study's case: thruster 1 (bow centre, index 0) lost for good at 80 s, mid-leg 2; the
    allocator reconfigured from the plant's report. Every per-thruster command the plant takes
    from the next sample on is zero for it, the others still work, and the test completes."""
    from csad_bringup.study import Plan
    from csad_bringup.study_run import resolve
    from csad_bringup.twin import run
    spec = sf.failure_spec(SIX)
    plan = Plan(spec)
    [i] = [k for k, r in enumerate(plan.runs) if r.case == "L1 MRS | lost 1 bow_center"]
    prof = resolve(plan.runs[i])
    sent = []

    def wrap(k, parts):
        plant = parts["plant"]
        inner = plant.command_thrusters

        def record(thrust_n, alpha_rad, t_s):
            sent.append((t_s, tuple(thrust_n)))
            return inner(thrust_n, alpha_rad, t_s)
        plant.command_thrusters = record

    r = run(prof, hooks={0: wrap}, max_time_s=spec.max_time_s)
    assert r.completed
    leg = r.log[:, COL["leg"]]
    assert leg[np.searchsorted(r.log[:, 0], sf.AT_S)] == 1          # mid-leg 2
    dt = 1.0 / prof.plant.dynamics.rate_hz
    before = [f[0] for t, f in sent if t < sf.AT_S]
    after = [f for t, f in sent if t >= sf.AT_S + dt - 1e-9]
    assert max(abs(v) for v in before) > 0.05                       # it was used before
    assert after and all(f[0] == 0.0 for f in after)               # never commanded after
    assert max(abs(v) for f in after for v in f[1:]) > 0.05
    out = sf.log_outcome(r.log, sf.AT_S)
    assert out["recovery_s"] is not None and out["excursion_m"] < 0.5


@pytest.mark.system
def test_a_short_study_on_the_dask_engine_tabulates_the_log_excursion(tmp_path, monkeypatch):
    """L1 MRS with each thruster lost, 100 s runs, one LocalCluster worker: one row per
    (law, thruster), the paths and the figure written, and a row's excursion equal to the one
    computed from the same run's log by the twin in this process."""
    from csad_bringup.study import load_study, run_study
    from csad_bringup.study_run import code_version, resolve
    from csad_bringup.twin import run
    monkeypatch.setenv("CSAD_STUDY_CODE_VERSION", code_version())  # sources edited meanwhile
    spec = load_study("thruster-failure", profile=SIX, only="L1 MRS", max_time_s=100.0)
    s = run_study(spec, tmp_path, jobs=1, show_progress=False, say=lambda *a, **k: None)
    assert s["complete"] and s["failed_total"] == 0
    assert [(r["law"], r["thruster"]) for r in s["rows"]] == [("L1 MRS", i) for i in range(7)]
    md = (tmp_path / "thruster_failure.md").read_text()
    assert md.count("| L1 MRS |") == 7
    assert (tmp_path / "thruster_failure_paths.png").stat().st_size > 10_000
    assert len(list((tmp_path / "paths").glob("*.npy"))) == 7
    plan = s["_plan"]
    [i] = [k for k, r in enumerate(plan.runs) if r.case == "L1 MRS | lost 3 bow_port"]
    r = run(resolve(plan.runs[i]), max_time_s=100.0)
    row = next(x for x in s["rows"] if x["thruster"] == 3)
    assert row["excursion_m"] == sf.log_outcome(r.log, sf.AT_S)["excursion_m"]


@pytest.mark.core
def test_the_command_refuses_a_profile_without_six_thrusters_with_the_reason(capsys):
    from csad_bringup.campaign import main
    assert main(["--study", "thruster-failure", "--profile", "thesis_sim", "--serial"]) == 2
    err = capsys.readouterr().err
    assert "thesis_sim" in err and "thrusters.model: six" in err
