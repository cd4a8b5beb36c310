"""csad_plant core: reproducibility, open-loop steady state, faults with their statistics."""
import math

import numpy as np
import pytest

import csad_model
from csad_model.config import ConfigError, build
from csad_plant.config import PlantConfig
from csad_plant.core import Draws, Plant, normals, simulate_open_loop, uniforms

pytestmark = pytest.mark.core


def plant(**kw):
    return Plant(build(PlantConfig, kw))


def stream(p, n, tau=(1.0, 0.5, 0.2)):
    out = []
    p.command(tau, 0.0)
    for _ in range(n):
        m, _ = p.measure()
        out.append(None if m is None else m.eta_ned)
        p.command(tau, p.t)
        p.advance()
    return out


def test_same_seed_same_inputs_bit_identical_stream():
    faults = {"freeze_rate": 0.5, "jump_rate": 0.5, "dropout_rate": 0.5}
    a = stream(plant(seed=4, mocap={"faults": faults}), 3000)
    b = stream(plant(seed=4, mocap={"faults": faults}), 3000)
    c = stream(plant(seed=5, mocap={"faults": faults}), 3000)
    assert a == b
    assert a != c


def test_open_loop_constant_thrust_reaches_the_model_steady_state():
    p = plant(mocap={"noise_enabled": False}, thrusters={"limit": (0.0, 0.0, 0.0)})
    tau = (3.436, 0.0, 0.0)
    _, state = simulate_open_loop(p, tau, 120.0)
    model = csad_model.load("lab2")
    # the steady state of the model: C(nu) nu + D(nu) nu = tau
    assert np.allclose(model.steady_thrust(state[3:]), tau, atol=2e-3)
    assert state[3] == pytest.approx(0.4142, rel=0.005)


def test_thrust_limit_and_uncertainty_rho():
    p = plant(mocap={"noise_enabled": False}, dynamics={"rho": 0.8})
    _, state = simulate_open_loop(p, (10.0, 0.0, 0.0), 120.0)     # limited to 3.436 N
    model = csad_model.load("lab2")
    assert np.allclose(model.steady_thrust(state[3:])[0], 0.8 * 3.436, atol=2e-3)


def test_no_command_for_the_timeout_sets_thrust_to_zero():
    p = plant(mocap={"noise_enabled": False}, thrusters={"timeout_s": 0.5})
    p.command((1.0, 0.0, 0.0), 0.0)
    for _ in range(30):
        p.measure()
        p.advance()
    assert p.tau_thrust == (1.0, 0.0, 0.0) and not p.timed_out
    for _ in range(30):
        p.measure()
        p.advance()
    assert p.tau_thrust == (0.0, 0.0, 0.0) and p.timed_out


def test_non_finite_command_refused_and_last_valid_held():
    p = plant()
    p.command((1.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        p.command((float("nan"), 0.0, 0.0), 0.01)
    assert p.tau_cmd == (1.0, 0.0, 0.0)


def _runs(values):
    """Lengths of runs of identical consecutive values (None breaks a run)."""
    runs, n = [], 1
    for a, b in zip(values, values[1:]):
        if a is not None and a == b:
            n += 1
        else:
            runs.append(n)
            n = 1
    runs.append(n)
    return runs


@pytest.mark.parametrize("rate", [20.0, 50.0])
def test_sample_and_hold_at_the_capture_rate(rate):
    s = stream(plant(mocap={"capture_rate_hz": rate}), 2000)
    runs = _runs(s)
    assert max(runs) == round(100 / rate) and min(runs[1:-1]) == round(100 / rate)


def test_no_fault_when_none_configured():
    p = plant(mocap={"capture_rate_hz": 100.0})
    s = stream(p, 20000)
    assert all(m is not None for m in s)
    assert max(_runs(s)) == 1
    assert set(p.mocap.counts) == {"freeze", "jump", "dropout", "heading", "quat_zero",
                                   "quat_nonunit"}
    assert not any(p.mocap.counts.values())


def test_freezes_appear_with_the_configured_rate_and_lengths():
    p = plant(mocap={"capture_rate_hz": 100.0, "faults": {
        "freeze_rate": 0.2, "freeze_min_s": 0.1, "freeze_max_s": 3.0}})
    s = stream(p, 100000)                                # 1000 s
    n = p.mocap.counts["freeze"]
    # Poisson at 0.2/s while not frozen: 1000 s / (5 s + 1.55 s mean freeze) = 153 expected
    assert 120 < n < 190
    long_runs = [r for r in _runs(s) if r > 1]
    assert min(long_runs) >= 10 and max(long_runs) <= 301
    assert np.mean(long_runs) == pytest.approx(155, rel=0.15)   # mean of U(0.1, 3) s at 100 Hz


def test_pareto_freeze_lengths_are_mostly_short_within_the_bounds():
    """Density ~ 1/d^2 on [a, b]: median 2ab/(a+b), a tenth of them beyond 1/(0.1/a + 0.9/b)."""
    a, b = 0.02, 0.3
    p = plant(mocap={"capture_rate_hz": 100.0, "faults": {
        "freeze_rate": 0.5, "freeze_min_s": a, "freeze_max_s": b,
        "freeze_distribution": "pareto"}})
    stream(p, 200000)
    lengths = []
    # the announced truth of every freeze (as /diagnostics carries it)
    p2 = plant(mocap={"capture_rate_hz": 100.0, "faults": {
        "freeze_rate": 0.5, "freeze_min_s": a, "freeze_max_s": b,
        "freeze_distribution": "pareto"}})
    p2.command((1.0, 0.5, 0.2), 0.0)
    for _ in range(200000):
        _, started = p2.measure()
        lengths += [f.duration_s for f in started if f.kind == "freeze"]
        p2.advance()
    lengths = np.array(lengths)
    assert len(lengths) > 500 and p.mocap.counts["freeze"] == len(lengths)
    assert lengths.min() >= a and lengths.max() <= b
    assert np.median(lengths) == pytest.approx(2 * a * b / (a + b), rel=0.1)
    assert np.mean(lengths > 1.0 / (0.1 / a + 0.9 / b)) == pytest.approx(0.1, abs=0.03)
    # against uniform lengths of the same bounds: far shorter on the whole
    assert np.median(lengths) < 0.5 * (a + b) / 2


def test_pareto_needs_a_positive_shortest_freeze():
    with pytest.raises(ConfigError, match="freeze_min_s > 0"):
        plant(mocap={"faults": {"freeze_min_s": 0.0, "freeze_distribution": "pareto"}})


def test_jumps_have_the_configured_size_and_last_one_capture_frame():
    p = plant(mocap={"capture_rate_hz": 100.0, "noise_enabled": False,
                     "faults": {"jump_rate": 0.5, "jump_size_m": 0.02}})
    s = stream(p, 20000, tau=(0.0, 0.0, 0.0))
    pos = np.array(s)[:, :2]
    dev = np.linalg.norm(pos - pos[0], axis=1)
    jumped = dev > 1e-9
    assert np.sum(jumped) == p.mocap.counts["jump"] > 50
    assert np.allclose(dev[jumped], 0.02)


def test_dropouts_send_nothing():
    p = plant(mocap={"faults": {"dropout_rate": 0.5, "dropout_min_s": 0.1,
                                "dropout_max_s": 0.2}})
    s = stream(p, 20000)
    missing = sum(m is None for m in s)
    assert missing == p.mocap.dropped > 0
    assert p.mocap.counts["dropout"] > 50


def test_scripted_faults_at_given_times():
    p = plant(mocap={"capture_rate_hz": 100.0, "noise_enabled": False, "faults": {
        "scripted": (1, 2.0, 0.5, 0.0, 3, 5.0, 0.3, 0.0)}})
    s = stream(p, 800)
    assert s[200] == s[249] and s[249] != s[250]          # frozen 2.0 .. 2.5 s
    assert all(m is None for m in s[500:530]) and s[530] is not None


def test_noise_is_band_passed_near_20_hz_and_y_noisier_than_x():
    p = plant(mocap={"capture_rate_hz": 100.0,
                     "noise": {"pos_added": (0.0, 0.0, 0.0)}})
    s = np.array(stream(p, 2 ** 14, tau=(0.0, 0.0, 0.0)))
    n = s[:, :2] - s[0, :2]
    n -= n.mean(axis=0)
    spec = np.abs(np.fft.rfft(n[:, 0])) ** 2
    f = np.fft.rfftfreq(len(n), 0.01)
    assert 15.0 < f[np.argmax(spec)] < 25.0
    assert n[:, 1].std() > 1.5 * n[:, 0].std()


def test_invalid_configuration_is_refused_with_a_reason():
    from csad_model.config import ConfigError
    with pytest.raises(ConfigError, match="freeze_min_s .* must not exceed freeze_max_s"):
        build(PlantConfig, {"mocap": {"faults": {"freeze_min_s": 2.0, "freeze_max_s": 1.0}}})
    with pytest.raises(ConfigError, match="delta: .* out of range"):
        build(PlantConfig, {"dynamics": {"delta": -1.0}})
    with pytest.raises(ConfigError, match="unknown parameter"):
        build(PlantConfig, {"dynamics": {"detla": 1.0}})


# ------------------------------------------------------------------ issue 10, item 5
@pytest.mark.parametrize("profile", ["nominal", "thesis_sim"])
def test_a_huge_command_without_a_limit_never_integrates_into_non_finite_state(profile):
    """nominal and thesis_sim have no thrust limit; 1e6 N turned the state NaN in 30 ms."""
    from csad_bringup.profiles import load_profile
    cfg = load_profile(profile).plant
    assert cfg.thrusters.limit == (0.0, 0.0, 0.0)
    p = Plant(cfg)
    for k in range(3000):
        p.command((1e6, -1e6, 1e6), p.t)
        p.measure()
        p.advance()
        assert all(math.isfinite(v) for v in p.state), (k, p.state)
    assert p.diverged is None
    assert p.clamped == 3000                                  # every command counted
    assert p.tau_cmd == cfg.thrusters.max_force[:1] + (-cfg.thrusters.max_force[1],
                                                        cfg.thrusters.max_force[2])
    assert abs(p.nu[0]) < Plant.MAX_SPEED[0]


def test_a_command_within_the_bound_is_not_clamped():
    p = plant(thrusters={"limit": (0.0, 0.0, 0.0)})
    p.command((12.0, -14.0, 3.0), 0.0)
    assert p.tau_cmd == (12.0, -14.0, 3.0) and p.clamped == 0


def test_a_diverging_integration_stops_with_the_last_good_state():
    p = plant()
    for _ in range(10):
        p.command((1.0, 0.0, 0.0), p.t)
        p.advance()
    good, k = p.state, p.k
    nan = float("nan")
    p._step_fn = lambda model, st, tau, dt, unc, w: (st[0], st[1], st[2], nan, st[4], st[5])
    p.advance()
    assert p.diverged is not None and "non-finite state" in p.diverged
    assert p.state == good and p.k == k          # the bad step was not taken
    p._step_fn = lambda model, st, tau, dt, unc, w: st
    p.advance()
    assert p.k == k                              # and no step after it


def test_max_force_is_a_bounded_parameter():
    with pytest.raises(ConfigError):
        plant(thrusters={"max_force": (0.0, 1.0, 1.0)})
    with pytest.raises(ConfigError):
        plant(thrusters={"max_force": (1e300, 1.0, 1.0)})


# ------------------------------------------------------------------ issue 10, item 1 (plant)
def _meas(p, n, tau=(0.5, 0.2, 0.1)):
    out = []
    p.command(tau, 0.0)
    for _ in range(n):
        m, started = p.measure()
        out.append((m, tuple(p.state[:3]), started))
        p.command(tau, p.t)
        p.advance()
    return out


def test_heading_glitches_have_the_size_seed_and_rate_and_move_nothing_else():
    base = {"capture_rate_hz": 100.0, "noise_enabled": False,
            "faults": {"freeze_rate": 0.2, "jump_rate": 0.2}}
    glitch = dict(base, faults=dict(base["faults"], heading_rate=0.5, heading_size_rad=0.1))
    a = _meas(plant(seed=3, mocap=glitch), 60000)
    b = _meas(plant(seed=3, mocap=glitch), 60000)
    c = _meas(plant(seed=3, mocap=base), 60000)
    assert [m.eta_ned for m, _, _ in a] == [m.eta_ned for m, _, _ in b]    # seeded
    # the positions (and so the freezes and jumps) are those of the run without glitches
    assert [m.eta_ned[:2] for m, _, _ in a] == [m.eta_ned[:2] for m, _, _ in c]
    offsets = []
    for (m, _, _), (m0, _, _) in zip(a, c):
        d = csad_model.ssa(m.eta_ned[2] - m0.eta_ned[2])
        if abs(d) > 1e-12:
            offsets.append(d)
    starts = sum(1 for _, _, st in a for f in st if f.kind == "heading")
    assert 0.5 * 600 * 0.8 < starts < 0.5 * 600 * 1.2          # 0.5 per second over 600 s
    assert len(offsets) <= starts and len(offsets) > 0.8 * starts   # one capture each
    assert all(abs(abs(d) - 0.1) < 1e-9 for d in offsets)
    assert 0.3 < sum(d > 0 for d in offsets) / len(offsets) < 0.7   # both signs


def test_zero_and_non_unit_quaternions_are_emulated():
    p = plant(mocap={"capture_rate_hz": 100.0, "noise_enabled": False,
                     "faults": {"quat_zero_rate": 0.5, "quat_nonunit_rate": 0.5,
                                "quat_nonunit_scale": 0.5}})
    out = _meas(p, 30000)
    zero = [m for m, _, _ in out if m.quat is not None and not any(m.quat)]
    nonunit = [m for m, _, _ in out if m.quat is not None and any(m.quat)]
    assert p.mocap.counts["quat_zero"] > 100 and p.mocap.counts["quat_nonunit"] > 100
    # one capture each (a zero and a non-unit one starting at the same capture: the later)
    assert 0.95 * p.mocap.counts["quat_zero"] <= len(zero) <= p.mocap.counts["quat_zero"]
    assert 0.95 * p.mocap.counts["quat_nonunit"] <= len(nonunit) \
        <= p.mocap.counts["quat_nonunit"]
    assert all(m.eta_ned[2] == 0.0 for m in zero)            # what a plain decoder reads
    for m in nonunit:
        assert math.sqrt(sum(v * v for v in m.quat)) == pytest.approx(0.5)
    clean = [m for m, _, _ in out if m.quat is None]
    assert len(clean) == len(out) - len(zero) - len(nonunit)


def test_scripted_heading_and_quaternion_faults():
    p = plant(mocap={"capture_rate_hz": 100.0, "noise_enabled": False, "faults": {
        "scripted": (4, 1.0, 0.01, -0.2, 5, 2.0, 0.03, 0.0, 6, 3.0, 0.01, 2.0)}})
    out = _meas(p, 400)
    by_t = {round(m.t_s, 2): (m, truth) for m, truth, _ in out}
    m, truth = by_t[1.0]
    assert csad_model.ssa(m.eta_ned[2] - truth[2]) == pytest.approx(-0.2)
    assert by_t[0.99][0].eta_ned[2] == pytest.approx(by_t[0.99][1][2])
    assert [by_t[t][0].quat for t in (2.0, 2.01, 2.02)] == [(0.0, 0.0, 0.0, 0.0)] * 3
    assert by_t[2.03][0].quat is None
    q = by_t[3.0][0].quat
    assert math.sqrt(sum(v * v for v in q)) == pytest.approx(2.0)
    assert p.mocap.counts["heading"] == 1 and p.mocap.counts["quat_zero"] == 1 \
        and p.mocap.counts["quat_nonunit"] == 1


def test_profiles_have_the_new_faults_off():
    from csad_bringup.profiles import available, load_profile
    for name in available():
        f = load_profile(name).plant.mocap.faults
        assert f.heading_rate == f.quat_zero_rate == f.quat_nonunit_rate == 0.0, name


@pytest.mark.parametrize("make,method", [(normals, "standard_normal"), (uniforms, "random")])
def test_block_draws_equal_one_draw_at_a_time(make, method):
    """Draws (the plant's random streams) refill in blocks; the stream is the Generator's own,
    across refills (block 7, 30 draws)."""
    d = make(np.random.default_rng(3), block=7)
    assert isinstance(d, Draws)
    got = [d() for _ in range(30)]
    rng = np.random.default_rng(3)
    want = [float(getattr(rng, method)()) for _ in range(30)]
    assert got == want


def test_the_disturbance_enters_in_the_body_frame():
    """A northward NED force on a ship heading east (psi = 90 deg) acts to port: R(psi)^T (F, 0)
    = (0, -F) in the body frame (eq. 2.3 transposed), so the ship sways to port and drifts
    north."""
    p = plant(mocap={"noise_enabled": False}, dynamics={"initial_pose": (0.0, 0.0, 90.0)},
              disturbance={"constant": (1.0, 0.0, 0.0)})
    for _ in range(100):
        p.command((0.0, 0.0, 0.0), p.t)
        p.advance()
    u, v, _r = p.nu
    assert v < 0.0 and abs(v) > 10.0 * abs(u)
    assert p.eta[0] > 0.0 and abs(p.eta[1]) < 0.1 * p.eta[0]


def test_a_per_thruster_command_beyond_the_thrusters_is_counted():
    """Six thrusters: a command beyond +1.5 / -0.8 N (no allocator sends one) is saturated by
    the thruster and counted like a generalized force beyond the vessel's bound; commands at
    the limits are not."""
    from csad_bringup.profiles import load_profile
    p = Plant(load_profile("lab2").plant)
    p.command_thrusters([1.5, -0.8, 0.0, 0.0, 0.0, 0.0], [0.0] * 6, 0.0)
    assert p.clamped == 0
    p.command_thrusters([1e9] * 6, [0.0] * 6, 0.0)
    assert p.clamped == 1
    for _ in range(300):
        p.measure()
        p.advance()
    assert all(f <= 1.5 for f in p.thruster_out.thrust_n)
