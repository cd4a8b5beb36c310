"""Bad single samples (issue 10, items 1-3): a heading outlier leaves no offset, impossible
quaternions are refused with the reason, huge but finite values never reach the estimate."""
import math
from pathlib import Path

import numpy as np
import pytest

from csad_common.bag import BagReader
from csad_common.cdr import pose_stamped
from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_model import ssa
from csad_model.config import build
from csad_model.frames import quat_to_yaw, yaw_to_quat

pytestmark = pytest.mark.core

ROOT = Path(__file__).resolve().parents[2]
KINDS = ["thesis", "observer"]


def steady(kind, psi=0.3, capture=50.0):
    """A ship at rest at (1, 2, psi), seen at ``capture`` Hz with a small deterministic jitter."""
    est = make_estimator(build(EstimatorConfig, {"kind": kind}))
    per = int(round(100 / capture))

    def pose(k):
        c = k // per                            # the capture this sample holds
        j = 1e-4 * math.sin(0.7 * c)
        return (1.0 + j, 2.0 - j, psi + 0.5 * j)
    return est, pose


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("glitch", ["plus_0.1_rad", "zero_quaternion", "heading_pi"])
def test_one_heading_outlier_leaves_no_offset(kind, glitch):
    est, pose = steady(kind)
    k_bad = 500
    for k in range(2500):                       # 25 s; the glitch at 5 s
        t = k * 0.01
        x, y, psi = pose(k)
        if k == k_bad:
            if glitch == "zero_quaternion":
                e = est.step_pose(t, x, y, 0.0, 0.0, 0.0, 0.0)
                assert not e.accepted and "quaternion norm" in e.reason
                continue
            psi = psi + (0.1 if glitch == "plus_0.1_rad" else math.pi)
        e = est.step_pose(t, x, y, *yaw_to_quat(psi))
        if k == k_bad:
            assert not e.accepted
    # 20 s after the glitch the heading is the true one (it was 0.400 or 0.000 before the fix)
    assert abs(ssa(e.eta_ned[2] - 0.3)) < 1e-3
    assert est.counters.jumps_accepted == 0


def test_the_real_heading_glitch_at_11_29_s_leaves_no_growing_offset():
    """bags/mclab_2017-07-25_17-33-53: a heading jump at 11.29 s is refused; the estimate
    follows the measured heading afterwards (the offset was 0.24 deg to the end)."""
    est = make_estimator(build(EstimatorConfig, {}))
    offs = []
    t0 = None
    for m in BagReader(ROOT / "bags" / "mclab_2017-07-25_17-33-53").messages():
        if not m.topic.endswith("qualisys/pose"):
            continue
        sec, nsec, x, y, _z, qx, qy, qz, qw = pose_stamped(m.data)
        t = sec + nsec * 1e-9
        t0 = t if t0 is None else t0
        e = est.step_pose(t, x, y, qx, qy, qz, qw)
        if t - t0 > 15.0 and e.mode == "normal":
            offs.append(abs(ssa(e.eta_ned[2] - quat_to_yaw(qx, qy, qz, qw))))
    assert est.counters.jumps_refused >= 1
    assert np.mean(offs) < math.radians(0.1)


def test_quaternions_zero_non_unit_and_tilted():
    est = make_estimator(EstimatorConfig())
    q = yaw_to_quat(0.5)
    assert est.step_pose(0.0, 0.0, 0.0, *q).accepted
    e = est.step_pose(0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not e.accepted and "quaternion norm 0" in e.reason
    e = est.step_pose(0.02, 0.0, 0.0, *(1.5 * v for v in q))          # non-unit: normalised
    assert e.accepted and est.counters.quaternion_normalised == 1
    assert e.eta_ned[2] == pytest.approx(0.5, abs=1e-9)
    s = math.sin(math.radians(30) / 2)                                 # 30 deg of roll
    e = est.step_pose(0.03, 0.0, 0.0, s, 0.0, 0.0, math.sqrt(1 - s * s))
    assert not e.accepted and "tilted 30.0 deg" in e.reason
    e = est.step_pose(0.04, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0)
    assert not e.accepted and est.counters.refused_quaternion == 3


@pytest.mark.parametrize("kind", KINDS)
def test_huge_but_finite_values_are_refused_and_never_published(kind):
    est, pose = steady(kind)
    outs = []
    for k in range(2000):
        t = k * 0.01
        x, y, psi = pose(k)
        if k == 300:
            x = 1e300
        if k == 400:
            y = 50.0                        # in the basin's bound but a 48 m jump
        if 600 <= k < 610:
            x = x + (40.0 if k % 2 else -30.0)     # more outliers of tens of metres
        e = est.step(t, (x, y, psi))
        if e.accepted or e.reason == "jump":
            outs.append((e.eta_ned, e.nu_body))
        if k == 300:
            assert not e.accepted and "outside the basin" in e.reason
    assert est.counters.refused_implausible == 1
    arr = np.array([(*a, *b) for a, b in outs])
    assert np.all(np.isfinite(arr))
    assert np.all(np.abs(arr[:, 0] - 1.0) < 0.01) and np.all(np.abs(arr[:, 1] - 2.0) < 0.01)
    assert math.isfinite(est.variance.ema) and not est.variance.failed
    assert est.counters.jumps_accepted == 0


def test_observer_force_beyond_the_bound_is_clamped_and_non_finite_refused():
    est, pose = steady("observer")
    est.set_applied_force((1e6, 0.0, 0.0))
    est.set_applied_force((float("nan"), 0.0, 0.0))
    assert est.counters.force_clamped == 1 and est.counters.refused_force == 1
    assert est.tau_body == (est.config.max_force[0], 0.0, 0.0)
    for k in range(300):
        e = est.step(k * 0.01, pose(k))
    assert all(math.isfinite(v) for v in (*e.eta_ned, *e.nu_body))


@pytest.mark.parametrize("kind", KINDS)
def test_bad_samples_are_answered_dead_reckoned_and_leave_no_gap(kind):
    """A second of mixed bad samples (NaN, zero quaternion, 1e300, tilted) at valid stamps:
    every stamp is answered (no gap), flagged dead reckoning once longer than silence_s, and
    10 s later the estimate is within 3 mm / 3 mrad of the pose."""
    est, pose = steady(kind)
    answered, modes = [], set()
    bad = [(float("nan"), 0.0, 0.0, 0.0, 0.0, 1.0), (1.0, 2.0, 0.0, 0.0, 0.0, 0.0),
           (1e300, 2.0, 0.0, 0.0, 0.0, 1.0), (1.0, 2.0, 0.7, 0.0, 0.0, 0.7)]
    for k in range(2600):
        t = k * 0.01
        x, y, psi = pose(k)
        if 500 <= k < 600:
            e = est.step_pose(t, *bad[k % 4])
            assert not e.accepted
            modes.add(e.mode)
        else:
            e = est.step_pose(t, x, y, *yaw_to_quat(psi))
        if e.answered:
            assert e.t_s == pytest.approx(t)
            answered.append(t)
    assert np.max(np.diff(answered)) < 0.011               # every sample answered
    assert "dead_reckoning" in modes
    x, y, psi = pose(2599)
    assert abs(e.eta_ned[0] - x) < 3e-3 and abs(e.eta_ned[1] - y) < 3e-3
    assert abs(ssa(e.eta_ned[2] - psi)) < 3e-3
    c = est.counters
    assert c.refused_nonfinite == 25 and c.refused_quaternion == 50 and c.refused_implausible == 25


def _run(est, stamps_poses):
    """The estimates (stamp, pose, velocity, mode, answered) of ``est`` over the samples."""
    out = []
    for t, p in stamps_poses:
        e = est.step(t, p) if len(p) == 3 else est.step_pose(t, *p)
        out.append((e.t_s, e.eta_ned, e.nu_body, e.mode, e.answered))
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_one_future_stamp_in_a_stream_is_refused_without_a_gap(kind):
    """Issue 10 item 4 in the core (offline replay has no clock): one pose stamped 10 s ahead
    is refused (taken provisionally, undone by the next sample, which continues the old
    timeline); the true samples after it are estimated (before: refused as old for 10 s), and
    bit for bit as if the future stamp had never come."""
    est, pose = steady(kind)
    answered = []
    for k in range(1500):
        t = k * 0.01
        e = est.step(t + (10.0 if k == 500 else 0.0), pose(k))
        if k != 500 and e.answered:
            answered.append(t)
    assert est.counters.refused_stamp_jump == 1 and est.counters.refused_old_stamp == 0
    assert est.counters.refused() == 1 and est.counters.silences == 0
    assert np.max(np.diff(answered)) < 0.025
    with_it, pose = steady(kind)
    without, _ = steady(kind)
    ks = range(1000)
    got = _run(with_it, [(k * 0.01 + (10.0 if k == 500 else 0.0), pose(k)) for k in ks])
    ref = _run(without, [(k * 0.01, pose(k)) for k in ks if k != 500])
    assert got[:500] + got[501:] == ref


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("gap_s", [1.5, 2.0, 4.0])
def test_the_first_sample_after_a_long_drop_out_is_used(kind, gap_s):
    """A drop-out longer than max_stamp_jump_s (1 s): the first sample after it is used and
    answered, not refused (before: refused as a stamp jump, answered from the second on; in
    lockstep the plant then waited its timeout). It is a silence recovery like any shorter
    drop-out: the estimates equal, bit for bit, those of an estimator whose max_stamp_jump_s
    covers the gap; counted resumed_after_gap and silences, no refusal."""
    est, pose = steady(kind)
    ref = make_estimator(build(EstimatorConfig, {"kind": kind, "max_stamp_jump_s": 10.0}))
    n_gap = int(round(gap_s * 100))
    ks = list(range(500)) + list(range(500 + n_gap, 900 + n_gap))
    got = _run(est, [(k * 0.01, pose(k)) for k in ks])
    want = _run(ref, [(k * 0.01, pose(k)) for k in ks])
    first = got[500]
    assert first[0] == pytest.approx((500 + n_gap) * 0.01) and first[4]
    assert first[3] == "recovering"
    assert got == want
    c = est.counters
    assert c.refused() == 0 and c.refused_stamp_jump == 0
    assert c.resumed_after_gap == 1 and c.silences == 1
    assert est.diagnostics()["resumed_after_gap"] == 1


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_single_future_stamps_anywhere_leave_no_trace_and_drop_outs_lose_no_sample(kind, seed):
    """A property over random streams: drop-outs of 0.1-3 s and single poses stamped 1.5-20 s
    ahead (where the stream goes on after them). Every true sample is answered at its own
    stamp, and the estimates are bit for bit those of the same stream without the future
    stamps; each future stamp is counted refused_stamp_jump, nothing else is refused."""
    rng = np.random.default_rng(seed)
    est, pose = steady(kind)
    ref, _ = steady(kind)
    ks, k = [], 0
    while k < 3000:
        ks.append(k)
        k += 1 + (int(rng.integers(10, 300)) if rng.random() < 0.01 else 0)   # a drop-out
    regular = [i for i in range(len(ks) - 1) if ks[i + 1] == ks[i] + 1 and i > 10]
    ahead = set(rng.choice(regular, size=8, replace=False).tolist())
    got, want = [], []
    for i, k in enumerate(ks):
        want.append(_run(ref, [(k * 0.01, pose(k))])[0])
        got += _run(est, [(k * 0.01, pose(k))])
        if i in ahead:
            _run(est, [(k * 0.01 + float(rng.uniform(1.5, 20.0)), pose(k))])
    assert got == want
    assert all(g[4] and g[0] == k * 0.01 for g, k in zip(got, ks))
    c = est.counters
    assert c.refused_stamp_jump == len(ahead) and c.refused() == len(ahead)
    assert c.resumed_after_gap == ref.counters.resumed_after_gap


@pytest.mark.parametrize("kind", KINDS)
def test_a_bad_sample_first_after_a_long_drop_out_is_answered_and_counted_once(kind):
    """The first sample after a 2 s drop-out has a zero quaternion: refused for its content,
    answered dead-reckoned at its stamp like any such sample (before: not answered, and counted
    twice, refused_quaternion and refused_stamp_jump); the next good sample recovers. A bad
    sample with a single future stamp is undone as a good one is, counted once."""
    est, pose = steady(kind)
    for k in range(500):
        est.step_pose(k * 0.01, pose(k)[0], pose(k)[1], *yaw_to_quat(pose(k)[2]))
    e = est.step_pose(7.0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0)
    assert e.answered and not e.accepted and e.t_s == 7.0 and e.flagged
    x, y, psi = pose(701)
    e = est.step_pose(7.01, x, y, *yaw_to_quat(psi))
    assert e.answered and e.accepted and e.mode == "recovering"
    c = est.counters
    assert c.refused() == 1 and c.refused_quaternion == 1 and c.refused_stamp_jump == 0
    est, pose = steady(kind)
    for k in range(500):
        est.step(k * 0.01, pose(k))
    est.step_pose(15.0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0)
    e = est.step(5.0, pose(500))
    assert e.answered and e.accepted and e.mode == "normal" and e.t_s == 5.0
    c = est.counters
    assert c.refused() == 1 and c.refused_quaternion == 1 and c.silences == 0


def _moving(t):
    """A slow circle-like path: the truth of the burst tests (x, y in m, psi in rad)."""
    return (0.5 * math.sin(0.05 * t), 0.3 * (1.0 - math.cos(0.04 * t)),
            0.5 + 0.2 * math.sin(0.03 * t))


@pytest.mark.parametrize("kind", KINDS)
def test_a_heading_flipped_by_pi_for_a_second_leaves_no_offset(kind):
    """A rigid body flipped by pi for 1 s (every sample: accepted as a persisting jump) and
    back: the heading comes back through +-pi, 2 pi away in the unwrapped heading. That is no
    offset; before the fix the published heading turned once round at the recovery rate (an
    error of 2-3 rad 10 s later)."""
    est = make_estimator(build(EstimatorConfig, {"kind": kind}))
    held = None
    for k in range(4000):                       # 40 s at 100 Hz, 50 Hz capture
        t = k * 0.01
        if k % 2 == 0:
            held = _moving(t)
        x, y, psi = held
        if 2000 <= k < 2100:
            psi += math.pi
        e = est.step_pose(t, x, y, *yaw_to_quat(psi))
        if t >= 31.0:                           # 10 s after the last flipped sample
            truth = _moving(t)
            assert abs(ssa(e.eta_ned[2] - truth[2])) < 3e-3, (t, e.eta_ned[2], truth[2])
            assert abs(e.eta_ned[0] - truth[0]) < 3e-3 and abs(e.eta_ned[1] - truth[1]) < 3e-3


def test_a_burst_of_future_stamps_does_not_stop_the_estimates():
    """One second of poses stamped 10 s ahead (offline replay has no clock, so consecutive
    future stamps confirm each other): when the stream comes back on its true time, the
    estimator starts again from it instead of refusing 9 s of true samples as old."""
    est = make_estimator(build(EstimatorConfig, {}))
    held = None
    answered_true = []
    for k in range(4000):
        t = k * 0.01
        if k % 2 == 0:
            held = _moving(t)
        stamp = t + 10.0 if 2000 <= k < 2100 else t
        e = est.step_pose(stamp, held[0], held[1], *yaw_to_quat(held[2]))
        if k >= 2100 and e.answered and abs(e.t_s - t) < 1e-9:
            answered_true.append(t)
            if t >= 31.0:
                truth = _moving(t)
                assert abs(e.eta_ned[0] - truth[0]) < 3e-3
                assert abs(e.eta_ned[1] - truth[1]) < 3e-3
                assert abs(ssa(e.eta_ned[2] - truth[2])) < 3e-3
    assert answered_true[0] <= 21.02                 # back within two samples of the burst
    assert np.max(np.diff(answered_true)) <= 0.02    # and no gap afterwards
    assert est.counters.clock_jumps_back == 1


def _numbers(counters):
    d = counters.as_dict()
    flat = {k: v for k, v in d.items() if isinstance(v, (int, float))}
    flat.update({f"max_dnu_{i}": v for i, v in enumerate(d["max_dnu_per_sample"])})
    return flat


@pytest.mark.parametrize("kind", KINDS)
def test_the_counters_never_go_down_over_a_provisional_sample(kind):
    """Issue 15 review: a sample far ahead taken provisionally counts nothing until the next
    sample tells what it was (before: counted, then the undo took samples and
    resumed_after_gap back down, after a /diagnostics could have shown them). Undone: only
    refused_stamp_jump; a resume confirmed: resumed_after_gap then."""
    est, pose = steady(kind)
    ks = list(range(500)) + ["ahead"] + list(range(500, 700)) + list(range(900, 1000))
    seen = _numbers(est.counters)
    for k in ks:
        if k == "ahead":
            est.step(5.0 + 10.0, pose(500))
            assert est.counters.resumed_after_gap == 0
        else:
            est.step(k * 0.01, pose(k))
        now = _numbers(est.counters)
        assert all(now[name] >= seen[name] for name in seen), k
        seen = now
        if k == 900:                             # the first sample after the 2 s drop-out
            assert est.counters.resumed_after_gap == 0      # provisional: not yet known
        if k == 901:
            assert est.counters.resumed_after_gap == 1      # confirmed by the next
    c = est.counters
    assert c.refused_stamp_jump == 1 and c.refused() == 1 and c.silences == 1
    assert c.samples == 800


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("between", ["duplicate", "nan", "old"])
def test_a_sample_that_says_nothing_of_the_timeline_leaves_the_provisional_pending(kind,
                                                                                    between):
    """Issue 15 review: a future stamp followed by a duplicate of the last stamp, a NaN stamp
    or an old one (none after the horizon before the future stamp): the future stamp stays
    provisional (before: it stood, and the true samples after it were refused as old), the
    next true sample undoes it. The true samples' estimates equal those of the same stream
    without the future stamp."""
    bad_t = {"duplicate": 4.99, "nan": float("nan"), "old": 4.5}[between]
    est, pose = steady(kind)
    ref, _ = steady(kind)
    got, want = [], []
    for k in range(800):
        t = k * 0.01
        got += _run(est, [(t, pose(k))])
        want += _run(ref, [(t, pose(k))])
        if k == 499:
            _run(est, [(t + 10.0, pose(k)), (bad_t, pose(k))])
            _run(ref, [(bad_t, pose(k))])
    assert got == want
    c = est.counters
    assert c.refused_stamp_jump == 1 and c.refused_old_stamp <= 1 + ref.counters.refused_old_stamp
    assert c.resumed_after_gap == 0 and c.clock_jumps_back == 0 and c.resets == 0


@pytest.mark.parametrize("kind", KINDS)
def test_a_duplicate_while_a_future_stamp_is_provisional_is_counted_a_duplicate(kind):
    """The last settled sample again, while a sample far ahead is taken provisionally: a
    duplicate of the settled timeline (before: counted refused_old_stamp, judged against the
    provisional stamp); not answered; the future stamp is then undone as before."""
    est, pose = steady(kind)
    for k in range(500):
        est.step(k * 0.01, pose(k))
    est.step(500 * 0.01 + 10.0, pose(500))            # far ahead: provisional
    e = est.step(499 * 0.01, pose(499))               # the last settled stamp again
    assert not e.answered and e.reason == "duplicate stamp"
    for k in range(501, 600):
        est.step(k * 0.01, pose(k))
    c = est.counters
    assert c.refused_duplicate_stamp == 1 and c.refused_old_stamp == 0
    assert c.refused_stamp_jump == 1 and c.refused() == 2
