"""Kind thesis with ``derivative: smoothing``: the thesis' own derivative filter, eqs. (4.4)-(4.7)
with Table 4.3's limits, inside the same fault handling as the default ``tracking``."""
import math

import numpy as np
import pytest

from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_model.config import ConfigError, build
from csad_model.model import rot
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

pytestmark = pytest.mark.core

LIMIT = np.array((0.0011, 0.000454, 0.00071))      # Table 4.3, per 100 Hz sample


def held_stream(capture_hz, t_end=40.0, seed=5):
    """A turning, accelerating ship seen at ``capture_hz`` and published at 100 Hz (each capture
    held until the next), heading through +pi, with 0.3 mm / 0.3 mrad of noise per capture (no
    faults: no freeze, jump or drop-out)."""
    rng = np.random.default_rng(seed)
    out, last_k, held = [], None, None
    for n in range(int(t_end * 100)):
        t = n * 0.01
        k = math.floor(t * capture_hz + 1e-9)
        if k != last_k:
            tc = k / capture_hz
            psi = 3.0 + 0.08 * tc + 0.05 * math.sin(0.4 * tc)
            held = (0.5 * math.sin(0.2 * tc) + 3e-4 * rng.standard_normal(),
                    0.3 * (1.0 - math.cos(0.15 * tc)) + 3e-4 * rng.standard_normal(),
                    (psi + 3e-4 * rng.standard_normal() + math.pi) % (2 * math.pi) - math.pi)
            last_k = k
        out.append((t, held))
    return out


def eqs_4_4_to_4_7(stream, a=0.3, b=0.05, limit=LIMIT):
    """Eqs. (4.4)-(4.7) written out from the thesis, every 100 Hz sample, with the change of nu^
    per sample limited to Table 4.3 (the limited velocity is the filter's derivative state)."""
    out = []
    t_prev = None
    for t, (x, y, psi_in) in stream:
        if t_prev is None:
            psi_u = psi_in
            eta_f, deta_f, nu = np.array([x, y, psi_in]), np.zeros(3), np.zeros(3)
        else:
            h = t - t_prev
            psi_u += (psi_in - psi_prev + math.pi) % (2 * math.pi) - math.pi    # unwrapped
            eta_f_new = a * np.array([x, y, psi_u]) + (1 - a) * eta_f        # (4.4)
            deta = (eta_f_new - eta_f) / h                                   # (4.5)
            deta_f = b * deta + (1 - b) * deta_f                             # (4.6)
            R = rot(eta_f_new[2])                                            # R(psi_f)
            nu_raw = R.T @ deta_f                                            # (4.7)
            lim = limit * h * 100.0
            nu = nu + np.clip(nu_raw - nu, -lim, lim)                        # Table 4.3
            deta_f = R @ nu
            eta_f = eta_f_new
        t_prev, psi_prev = t, psi_in
        out.append((t, eta_f.copy(), nu.copy()))
    return out


def faulty_episode(seed=3, capture=20.0, t_end=60.0):
    """A moving ship (constant thrust, turning) seen by the emulated Qualisys with freezes,
    2 cm jumps and drop-outs."""
    p = Plant(build(PlantConfig, {"seed": seed, "mocap": {
        "capture_rate_hz": capture, "noise": {"pos_filtered": [1e-10] * 3,
                                              "pos_added": [1e-10] * 3},
        "faults": {"freeze_rate": 0.1, "freeze_min_s": 0.1, "freeze_max_s": 3.0,
                   "jump_rate": 0.1, "jump_size_m": 0.02, "dropout_rate": 0.05}}}))
    out = []
    for _ in range(int(t_end * 100)):
        m, _ = p.measure()
        if m is not None:
            out.append((p.t, m.eta_ned, p.nu))
        p.command((2.0, 0.6, 0.3), p.t)
        p.advance()
    return out


def run(overrides, data):
    est = make_estimator(build(EstimatorConfig, overrides))
    errs, steps, prev = [], [], None
    for t, meas, nu in data:
        e = est.step(t, meas)
        v = np.array(e.nu_body)
        if t > 10.0:
            errs.append(np.abs(v - np.array(nu)))
            if prev is not None:                # the change per 100 Hz sample
                steps.append(np.abs(v - prev[1]) * 0.01 / (t - prev[0]))
        prev = (t, v)
    return est, np.max(errs, axis=0), np.max(steps, axis=0)


@pytest.mark.parametrize("capture_hz", [20.0, 50.0, 100.0])
def test_smoothing_is_eqs_4_4_to_4_7_on_a_stream_without_faults(capture_hz):
    stream = held_stream(capture_hz)
    est = make_estimator(build(EstimatorConfig, {"derivative": "smoothing"}))   # no other flags
    ref = eqs_4_4_to_4_7(stream)
    nu_s, nu_r = [], []
    for (t, m), (_, eta_r, nr) in zip(stream, ref):
        e = est.step(t, m)
        assert e.accepted and e.answered and not e.flagged
        wrapped = (eta_r[2] + math.pi) % (2 * math.pi) - math.pi
        assert e.eta_ned[:2] == pytest.approx(tuple(eta_r[:2]), abs=1e-9)
        assert math.cos(e.eta_ned[2] - wrapped) == pytest.approx(1.0, abs=1e-12)
        nu_s.append(e.nu_body)
        nu_r.append(nr)
    nu_s, nu_r = np.array(nu_s), np.array(nu_r)
    assert np.max(np.abs(nu_s - nu_r)) < 1e-9
    assert est.counters.freezes == 0 and est.counters.jumps_refused == 0
    assert est.capture_hz == pytest.approx(capture_hz, rel=0.05)       # learned, shared
    steps = np.abs(np.diff(nu_r, axis=0))
    if capture_hz < 100.0:
        # the held repeats make the raw derivative spiky: Table 4.3's limits bind
        assert np.any(steps[:, 1] > 0.999 * LIMIT[1])
    # the default derivative is another filter: its output differs
    tr = make_estimator(EstimatorConfig())
    nu_t = np.array([tr.step(t, m).nu_body for t, m in stream])
    assert np.max(np.abs(nu_t - nu_s)) > 1e-3


def test_smoothing_shares_the_fault_handling_of_the_default():
    data = faulty_episode()
    est_s, err_s, step_s = run({"derivative": "smoothing"}, data)
    est_t, _, _ = run({}, data)
    _, err_p, step_p = run({"kind": "plain"}, data)
    # the freeze test and the learned capture rate are the frame's: the same for both
    assert est_s.counters.freezes == est_t.counters.freezes > 0
    assert est_s.capture_hz == est_t.capture_hz == pytest.approx(20.0, rel=0.05)
    assert est_s.counters.jumps_refused > 0 and est_s.counters.dead_reckoning_s > 1.0
    assert np.all(step_s <= LIMIT + 1e-12)                                # Table 4.3
    # the plain filter jumps by far more at a recovery or a reflection jump
    assert np.all(step_p[:2] > 5 * LIMIT[:2])
    assert err_s[0] < 0.5 * err_p[0] and err_s[1] < 0.5 * err_p[1]
    assert est_s.diagnostics()["derivative"] == "smoothing"
    assert est_t.diagnostics()["derivative"] == "tracking"


def test_derivative_option_default_and_refusal():
    assert EstimatorConfig().derivative == "tracking"
    assert EstimatorConfig().kind == "thesis"
    with pytest.raises(ConfigError, match="derivative"):
        build(EstimatorConfig, {"derivative": "ewma"})
