"""``ros2 run csad_bringup campaign [--seeds N] [--jobs J] [--out DIR] [--tables T ...]``: the
thesis campaign.

Runs, with the offline twin, Monte Carlo over N seeds, every table of Saeterdal (2018):

* Table 3.3 (simulation, profile ``thesis_sim``): NP-NV, L1, L1-MRS, I&I, I&I-MRS;
* Table 4.2 (lab session 1, profile ``lab1``): NP-NV, L1, L1 LP (low-pass on the control
  input, 100 Hz), L1-MRS with the rate limits factored by 1.2 and 1.5, I&I, I&I-MRS;
* Table 4.5 (the L2 gain study, profile ``lab2``): unconstrained L1 with L2 = 4.8 pi and
  14.4 pi;
* Table 4.7 (lab session 2, profile ``lab2``, estimator in the loop, lab-like mocap faults):
  NP-NV, L1, L1-MRS, L1-MRS with high limits [5, 5, 3], L1-CG (against the target, the
  headline, and against the governed reference);

and writes ``campaign.md`` and ``campaign.csv`` (mean and standard deviation) beside the
thesis' figures, every ordering claim of the thesis' text with "holds" or "does not hold" and
why (:data:`CLAIMS`, evaluated by :func:`check_claims`), and a comparison plot. Uses J
processes (default: the cores).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple

from csad_common.cli import user_args

PI = math.pi


class Case(NamedTuple):
    """One case of the campaign: a row of one of the thesis' tables."""

    table: str                 # "3.3", "4.2", "4.5", "4.7"
    label: str                 # the row's name in the table
    profile: str               # the profile it runs on
    law: str                   # controller.law
    handling: str              # controller.handling
    controller: dict           # further controller overrides (dotted below controller.)
    thesis: tuple              # the thesis' (IAE, IAEW, IADC) of the row


_CASES = [
    ("3.3", "NP-NV", "thesis_sim", "npnv", "none", {}, (101, 1149, 43)),
    ("3.3", "L1 unconstr.", "thesis_sim", "l1", "none", {}, (85, 1352, 62)),
    ("3.3", "L1 MRS", "thesis_sim", "l1", "mrs", {}, (86, 1442, 41)),
    ("3.3", "I&I unconstr.", "thesis_sim", "ii", "none", {}, (70, 1410, 61)),
    ("3.3", "I&I MRS", "thesis_sim", "ii", "mrs", {}, (75, 2052, 46)),
    ("4.2", "NP-NV", "lab1", "npnv", "none", {}, (93, 410, 96)),
    ("4.2", "L1 unconstr.", "lab1", "l1", "none", {}, (81, 915, 256)),
    ("4.2", "L1 LP", "lab1", "l1", "none", {"l1.lp_cutoff_hz": 100.0}, (81, 982, 282)),
    ("4.2", "L1 MRS1.2", "lab1", "l1", "mrs", {"mrs.rate_factor": 1.2}, (83, 762, 130)),
    ("4.2", "L1 MRS1.5", "lab1", "l1", "mrs", {"mrs.rate_factor": 1.5}, (85, 831, 115)),
    ("4.2", "I&I unconstr.", "lab1", "ii", "none", {}, (106, 509, 261)),
    ("4.2", "I&I MRS", "lab1", "ii", "mrs", {}, (92, 490, 92)),
    ("4.5", "L2 4.8 pi", "lab2", "l1", "none", {"l1.l2": 4.8 * PI}, (76, 1231, 253)),
    ("4.5", "L2 14.4 pi", "lab2", "l1", "none", {"l1.l2": 14.4 * PI}, (77, 722, 155)),
    ("4.7", "NP-NV", "lab2", "npnv", "none", {}, (79, 505, 107)),
    ("4.7", "L1 unconstr.", "lab2", "l1", "none", {}, (76, 614, 127)),
    ("4.7", "L1 MRS", "lab2", "l1", "mrs", {}, (81, 562, 97)),
    ("4.7", "L1 MRS high", "lab2", "l1", "mrs", {"mrs.sat_m": [5.0, 5.0, 3.0]}, (78, 729, 115)),
    ("4.7", "L1 CG", "lab2", "l1", "cg", {}, (23, 64, 153)),
]
CASES = [Case(*c) for c in _CASES]

TABLES = ("3.3", "4.2", "4.5", "4.7")
TITLES = {"3.3": "Table 3.3: simulation (thesis_sim)",
          "4.2": "Table 4.2: lab session 1 (lab1)",
          "4.5": "Table 4.5: the L2 gain study (lab2, unconstrained L1)",
          "4.7": "Table 4.7: lab session 2 (lab2)"}


def _one(args):
    idx, seed, max_time = args
    from .twin import run
    c = CASES[idx]
    r = run(c.profile, law=c.law, handling=c.handling, seed=seed, max_time_s=max_time,
            log=False, overrides={"controller": dict(c.controller)} if c.controller else None)
    t = r.metrics["total"]
    ref = r.metrics_reference["total"] if r.metrics_reference else None
    return {"idx": idx, "seed": seed, "completed": r.completed, "time_s": r.sim_time_s,
            "iae": t["iae"], "iaew": t["iaew"], "iadc": t["iadc"],
            "iae_ref": ref["iae"] if ref else None, "iaew_ref": ref["iaew"] if ref else None,
            "wall_s": r.wall_time_s}


# --------------------------------------------------------------------------- the claims
KEYS = ("iae", "iaew", "iadc", "time_s", "iae_ref", "iaew_ref")


def means(results) -> dict:
    """{table: {label: {metric: mean over seeds}}} of a campaign's per-run results."""
    out: dict = {}
    for i in sorted({r["idx"] for r in results}):
        table, label = CASES[i].table, CASES[i].label
        rs = [r for r in results if r["idx"] == i]
        m = {}
        for k in KEYS:
            vals = [r[k] for r in rs if r.get(k) is not None]
            m[k] = statistics.mean(vals) if vals else None
        m["completed"] = all(r["completed"] for r in rs)
        m["n"] = len(rs)
        out.setdefault(table, {})[label] = m
    return out


@dataclass(frozen=True)
class Claim:
    """One ordering claim of the thesis' text about a table.

    ``check(m)`` takes the table's means ({label: {metric: value}}) and returns (holds,
    the numbers that decide it). ``why`` explains a claim that does not hold in our
    reproduction (shown only then); ``where`` cites the thesis. ``expect`` is our
    reproduction's verdict (3 seeds), asserted by tests/bringup/test_campaign.py; None where
    the margin is within the spread across seeds (not asserted).
    """

    table: str
    text: str
    where: str
    check: Callable
    why: str = ""
    expect: bool | None = None


def _name(key):
    return "time (s)" if key == "time_s" else key.upper()


def _f(x):
    return "-" if x is None else (f"{x:.0f}" if abs(x) >= 100 else f"{x:.1f}")


def lower(a, b, key):
    """a's metric below b's."""
    def check(m):
        x, y = m[a][key], m[b][key]
        return x < y, f"{_name(key)} {a} {_f(x)} {'<' if x < y else '>='} {b} {_f(y)}"
    return check


def lowest(a, key, among=None):
    """a's metric the lowest of the table (or of ``among``)."""
    def check(m):
        labels = among or list(m)
        best = min(labels, key=lambda k: m[k][key])
        return best == a, (f"lowest {key.upper()}: {best} {_f(m[best][key])}"
                           + ("" if best == a else f" ({a}: {_f(m[a][key])})"))
    return check


def similar(a, b, key, rel):
    """a's metric within ``rel`` (fraction) of b's."""
    def check(m):
        x, y = m[a][key], m[b][key]
        d = (x - y) / y
        return abs(d) <= rel, f"{key.upper()} {a} {_f(x)} vs {b} {_f(y)} ({100 * d:+.0f} %, " \
                              f"similar: within {100 * rel:.0f} %)"
    return check


def change(a, b, key, lo, hi):
    """(a - b) / b, the relative change from b to a, between lo and hi."""
    def check(m):
        x, y = m[a][key], m[b][key]
        d = (x - y) / y
        return lo <= d <= hi, (f"{key.upper()} {a} {_f(x)} vs {b} {_f(y)}: {100 * d:+.0f} % "
                               f"(claim: {100 * lo:+.0f} to {100 * hi:+.0f} %)")
    return check


def every(*checks):
    def check(m):
        res = [c(m) for c in checks]
        return all(r[0] for r in res), "; ".join(r[1] for r in res)
    return check


def rel_effect_smaller(a_on, a_off, b_on, b_off, key):
    """|a_on / a_off - 1| below |b_on / b_off - 1| (a suffers less from the change)."""
    def check(m):
        da = m[a_on][key] / m[a_off][key] - 1.0
        db = m[b_on][key] / m[b_off][key] - 1.0
        return abs(da) < abs(db), (f"{key.upper()} change {a_on} vs {a_off} {100 * da:+.0f} %, "
                                   f"{b_on} vs {b_off} {100 * db:+.0f} %")
    return check


def change_ref(a, b, key, lo, hi):
    """As :func:`change` with a's metric against the governed reference (key + "_ref")."""
    def check(m):
        x, y = m[a][key + "_ref"], m[b][key]
        d = (x - y) / y
        return lo <= d <= hi, (f"{key.upper()} {a} vs eta_i {_f(x)} vs {b} {_f(y)}: "
                               f"{100 * d:+.0f} % (claim: {100 * lo:+.0f} to {100 * hi:+.0f} %)")
    return check


SIX_LAB2 = ("lab2 runs CSAD's six thrusters (issue 17): a thruster is at its limit in about "
            "16 % of the control ticks (the accelerations and brakings of every leg) for each "
            "law, so the legs are flown at what the thrusters give and the lab-2 runs end "
            "within a few seconds and a few per cent of IAE of one another")

NOISE_42_SHORT = ("the lab-1 set-up's 20 Hz capture makes L1's predictor turn the velocity "
                  "estimate into a noisy force (see the first claim of this table).")
NOISE_42 = ("the lab-1 set-up's 20 Hz capture makes the thesis estimator's velocity a "
            "staircase that L1's high-gain predictor (L2 = 4.8 pi) turns into a noisy force: "
            "L1's IADC is about three times NP-NV's and its run is longer, by an amount that "
            "varies much from seed to seed (the ship dithers at the corners and the legs "
            "settle late). With truth feedback the same L1 run (seed 1) has IADC 38 and "
            "lasts 275 s, against 1658 and 549 s with the estimator. The thesis' lab L1 was "
            "noisy too (IADC 256 against NP-NV's 96) but not slowed.")

ADAPTIVE_33 = ("L1 unconstr.", "L1 MRS", "I&I unconstr.", "I&I MRS")

CLAIMS = [
    # ---------------------------------------------------------------- Table 3.3
    Claim("3.3", "I&I unconstrained has the lowest IAE (bold in Table 3.3)", "Table 3.3",
          lowest("I&I unconstr.", "iae")),
    Claim("3.3", "All the adaptive controllers reduce the overall control error (IAE below "
          "NP-NV)", "Section 3.3",
          every(*[lower(a, "NP-NV", "iae") for a in ADAPTIVE_33]),
          why="the unconstrained laws do (L1 -17 %, I&I -28 %), the MRS variants do not: "
              "Table 3.2's rate limits (1.9, 1.1, 0.8 per s) on a plant with rho 0.8 and "
              "sigma 2 hold them to about NP-NV's IAE (within 2 %)."),
    Claim("3.3", "... but at the cost of energy efficiency (IAEW above NP-NV)", "Section 3.3",
          every(*[lower("NP-NV", a, "iaew") for a in ADAPTIVE_33])),
    Claim("3.3", "L1 is faster around the 4-corner test than NP-NV, with higher IAEW and IADC",
          "Section 3.2.1",
          every(lower("L1 unconstr.", "NP-NV", "time_s"), lower("NP-NV", "L1 unconstr.", "iadc"),
                lower("NP-NV", "L1 unconstr.", "iaew"))),
    Claim("3.3", "Adding the MRS does not reduce L1's path tracking (IAE similar)",
          "Section 3.2.1", similar("L1 MRS", "L1 unconstr.", "iae", 0.10),
          why="Table 3.2's rate limits slow L1's corrections on a plant that gives only "
              "rho = 0.8 of the command against twice the damping: L1-MRS's IAE is about "
              "NP-NV's. The MRS does what the thesis says of wear (IADC -74 %)."),
    Claim("3.3", "The MRS significantly reduces L1's IADC", "Sections 3.2.1, 3.3",
          lower("L1 MRS", "L1 unconstr.", "iadc")),
    Claim("3.3", "I&I completes the test in shorter time than NP-NV, with higher energy and "
          "control rate", "Section 3.2.2",
          every(lower("I&I unconstr.", "NP-NV", "time_s"),
                lower("NP-NV", "I&I unconstr.", "iaew"), lower("NP-NV", "I&I unconstr.", "iadc"))),
    Claim("3.3", "I&I's IADC is less affected by the measurement noise than L1's (I&I IADC "
          "below L1's)", "Section 3.2.2", lower("I&I unconstr.", "L1 unconstr.", "iadc"),
          why="I&I's beta = Gamma Phi^T M z2 adds about 0.3 M z2 of velocity feedback (the "
              "thesis notes it in 3.2.2) and thesis_sim feeds the controller the noisy "
              "measured velocity directly: that feedback passes the noise to the force, while "
              "L1's w^ is filtered by its predictor."),
    Claim("3.3", "In the simulations the MRS leads to a higher IAEW than unconstrained (L1 "
          "and I&I)", "Section 4.2.3",
          every(lower("L1 unconstr.", "L1 MRS", "iaew"), lower("I&I unconstr.", "I&I MRS", "iaew"))),
    Claim("3.3", "L1 is less affected by the MRS in IAE and IAEW than I&I, which suffers "
          "relatively more", "Section 3.3",
          every(rel_effect_smaller("L1 MRS", "L1 unconstr.", "I&I MRS", "I&I unconstr.", "iae"),
                rel_effect_smaller("L1 MRS", "L1 unconstr.", "I&I MRS", "I&I unconstr.",
                                   "iaew")),
          why="in IAE it holds (L1 +23 %, I&I +40 %); in IAEW both rise by about the same "
              "8 %: a tie, not an ordering."),
    # ---------------------------------------------------------------- Table 4.2
    Claim("4.2", "L1 performs the 4-corner test faster than NP-NV with lower IAE and "
          "significantly higher energy", "Section 4.2.1",
          every(lower("L1 unconstr.", "NP-NV", "time_s"), lower("L1 unconstr.", "NP-NV", "iae"),
                lower("NP-NV", "L1 unconstr.", "iaew")),
          why=NOISE_42),
    Claim("4.2", "Unconstrained L1 has the lowest IAE of lab session 1", "Section 4.2.3",
          lowest("L1 unconstr.", "iae", among=["NP-NV", "L1 unconstr.", "L1 MRS1.2",
                                               "L1 MRS1.5", "I&I unconstr.", "I&I MRS"]),
          why="I&I has it here: " + NOISE_42_SHORT + " Our I&I (its update derived anew, "
              "without the noise drift, phi^ bounded) reduces NP-NV's IAE."),
    Claim("4.2", "The LP filter did not reduce L1's tracking precision (IAE similar)",
          "Section 4.2.1", similar("L1 LP", "L1 unconstr.", "iae", 0.05)),
    Claim("4.2", "The LP filter did not reduce the noise in the control signal (IADC not "
          "lower by more than 5 %)", "Section 4.2.1",
          change("L1 LP", "L1 unconstr.", "iadc", -0.05, 1.0)),
    Claim("4.2", "L1-MRS (rate x1.2) follows the reference better than NP-NV, not as well as "
          "unconstrained L1", "Section 4.2.1",
          every(lower("L1 MRS1.2", "NP-NV", "iae"), lower("L1 unconstr.", "L1 MRS1.2", "iae")),
          why="L1-MRS is worse than NP-NV here: " + NOISE_42_SHORT),
    Claim("4.2", "L1-MRS is faster than NP-NV but with higher IAEW and IADC", "Section 4.2.1",
          every(lower("L1 MRS1.2", "NP-NV", "time_s"), lower("NP-NV", "L1 MRS1.2", "iaew"),
                lower("NP-NV", "L1 MRS1.2", "iadc")),
          why="L1-MRS is slower than NP-NV here: " + NOISE_42_SHORT),
    Claim("4.2", "The MRS reduces IAEW compared with unconstrained L1", "Section 4.2.1",
          lower("L1 MRS1.2", "L1 unconstr.", "iaew")),
    Claim("4.2", "Rate x1.5 gives an IAE similar to rate x1.2", "Section 4.2.1",
          similar("L1 MRS1.5", "L1 MRS1.2", "iae", 0.05),
          why="within 5 % on two seeds of three: the lab-1 set-up's runs spread widely."),
    Claim("4.2", "Rate x1.5 reduces IADC by about 11 % against x1.2", "Section 4.2.1",
          change("L1 MRS1.5", "L1 MRS1.2", "iadc", -0.25, -0.03),
          why="a larger rate limit lets more of L1's noisy force through the MRS (the "
              "held reading clips each law update at sat_r), so on average the wear does not "
              "fall with it, as the MRS model implies; the thesis' fall compares two single "
              "lab runs, and ours varies from seed to seed."),
    Claim("4.2", "I&I deteriorates the tracking against NP-NV (IAE above) and is slower "
          "(by almost 150 s)", "Section 4.2.2",
          every(lower("NP-NV", "I&I unconstr.", "iae"), lower("NP-NV", "I&I unconstr.", "time_s")),
          why="our I&I (its update derived anew per ERRATA, discretised without the noise "
              "drift of issue 12.1, phi^ bounded) adapts on the lab-1 set-up: it is more "
              "accurate than NP-NV and, on average, not slower. The thesis attributes its "
              "failure to the gain tuning."),
    Claim("4.2", "I&I-MRS lowers IADC below NP-NV's", "Section 4.2.2",
          lower("I&I MRS", "NP-NV", "iadc")),
    Claim("4.2", "I&I-MRS still has a higher energy consumption than NP-NV", "Section 4.2.2",
          lower("NP-NV", "I&I MRS", "iaew")),
    Claim("4.2", "In the experiments the MRS reduces the IAEW (L1 and I&I)", "Section 4.2.3",
          every(lower("L1 MRS1.2", "L1 unconstr.", "iaew"), lower("I&I MRS", "I&I unconstr.", "iaew"))),
    # ---------------------------------------------------------------- Table 4.5
    Claim("4.5", "No significant difference in overall pose error (IAE within 5 %)",
          "Section 4.3.3", similar("L2 14.4 pi", "L2 4.8 pi", "iae", 0.05)),
    Claim("4.5", "The up-scaled L2 reduces IAEW by 41 % (claim checked: a fall of 20 to "
          "60 %)", "Section 4.3.3", change("L2 14.4 pi", "L2 4.8 pi", "iaew", -0.60, -0.20),
          why="the energy is the same with both gains: " + SIX_LAB2 + "; L2 shapes L1's "
              "response to its predictor error, not the force the saturated thrusters give. "
              "(With the generalized force, before issue 17, it fell by about a third.)"),
    Claim("4.5", "The up-scaled L2 reduces IADC by 38 % (claim checked: a fall of 20 to "
          "60 %)", "Section 4.3.3", change("L2 14.4 pi", "L2 4.8 pi", "iadc", -0.60, -0.20),
          why="the wear falls, by less than in the thesis: with the rewritten estimator of "
              "session 2 our L1's IADC comes mostly from the law's response to the corners, "
              "which L2 does not change, and less from predictor noise."),
    # ---------------------------------------------------------------- Table 4.7
    Claim("4.7", "Unconstrained L1 is more accurate than NP-NV (IAE) and faster, at higher "
          "IAEW and IADC", "Section 4.4.1",
          every(lower("L1 unconstr.", "NP-NV", "iae"), lower("L1 unconstr.", "NP-NV", "time_s"),
                lower("NP-NV", "L1 unconstr.", "iaew"), lower("NP-NV", "L1 unconstr.", "iadc")),
          why="unconstrained L1 and NP-NV are level in IAE, time and energy (within 0.3 %, "
              "the order changes from seed to seed): " + SIX_LAB2 + ". L1's IADC stays "
              "higher."),
    Claim("4.7", "L1-MRS has a lower IADC than NP-NV", "Section 4.4.1",
          lower("L1 MRS", "NP-NV", "iadc")),
    Claim("4.7", "The MRS reduces L1's energy (IAEW below unconstrained L1)", "Section 4.5",
          lower("L1 MRS", "L1 unconstr.", "iaew")),
    Claim("4.7", "With limits [5, 5, 3] the ship tracks better than with Table 4.6's (IAE "
          "below L1-MRS) and than NP-NV", "Section 4.4.1",
          every(lower("L1 MRS high", "L1 MRS", "iae"), lower("L1 MRS high", "NP-NV", "iae")),
          why="better than L1-MRS, but not than NP-NV (about 1.5 % above it): " + SIX_LAB2
              + "."),
    Claim("4.7", "The higher allowance increases IAEW by 22 % against L1-MRS (claim checked: "
          "+5 to +50 %)", "Section 4.4.1", change("L1 MRS high", "L1 MRS", "iaew", 0.05, 0.50),
          why="the energy is the same with both allowances (within 1 %): " + SIX_LAB2 + "; "
              "a larger MRS allowance asks for force the thrusters do not give."),
    Claim("4.7", "With limits [5, 5, 3] the IADC is similar to NP-NV's (within 20 %)",
          "Section 4.4.1", similar("L1 MRS high", "NP-NV", "iadc", 0.20),
          why="our MRS (the held reading of d(tau_c), actuators.py) removes more of the "
              "law's rate than the thesis' did, so with high limits L1-MRS can stay well "
              "below NP-NV's wear."),
    Claim("4.7", "L1-CG has far lower IAE (-70 %) and IAEW (-87 %) than NP-NV (against the "
          "governed reference eta_i; ERRATA)", "Section 4.4.1",
          every(change_ref("L1 CG", "NP-NV", "iae", -1.0, -0.40),
                change_ref("L1 CG", "NP-NV", "iaew", -1.0, -0.40)),
          why="IAEW = IAE x energy (eq. 2.90), and the governed run, over twice as long, uses "
              "more energy than NP-NV's: the IAEW's fall is smaller than the IAE's. Against "
              "the target (the headline) both are higher."),
    Claim("4.7", "L1-CG lengthens the run by about 200 s (claim checked: +100 to +400 s "
          "against NP-NV)", "Section 4.4.1", None,
          why="the governed run is about 400 s longer than NP-NV's, at the edge of the "
              "range (inside it on some seeds): the governor holds the reference back while "
              "the thrusters saturate."),
    Claim("4.7", "L1 has consistently lower run times than NP-NV (every L1 variant without "
          "CG)", "Section 4.5",
          every(*[lower(a, "NP-NV", "time_s") for a in ("L1 unconstr.", "L1 MRS",
                                                         "L1 MRS high")]),
          why="unconstrained L1 is level with NP-NV (273 s), the MRS variants are 1-2 % "
              "slower (their rate limits hold the force back at the corners): " + SIX_LAB2
              + "."),
]


def _cg_time(m):
    d = m["L1 CG"]["time_s"] - m["NP-NV"]["time_s"]
    return 100.0 <= d <= 400.0, f"time L1 CG {_f(m['L1 CG']['time_s'])} s vs NP-NV " \
                                f"{_f(m['NP-NV']['time_s'])} s: {d:+.0f} s"


CLAIMS = [c if c.check is not None else Claim(c.table, c.text, c.where, _cg_time, c.why,
                                                          c.expect)
          for c in CLAIMS]


#: Our reproduction's verdict per claim (by the start of its text) where it is the same on
#: each of seeds 1, 2, 3 and on their mean (campaign --seeds 3 of 2026-12-14 02:20 UTC,
#: lab2 with six thrusters and the attained force, docs/campaign.md); the others are left
#: None. Flipped by issue 17 (six thrusters on lab2): "The up-scaled L2 reduces IAEW" and
#: "The higher allowance increases IAEW" (True -> False), "L1-CG has far lower IAE" (False ->
#: True); seed-dependent now: "Unconstrained L1 is more accurate than NP-NV" and "L1-CG
#: lengthens the run" (True -> None).
EXPECT = {
    "I&I unconstrained has the lowest IAE": True,
    "All the adaptive controllers reduce": False,
    "... but at the cost of energy": True,
    "L1 is faster around the 4-corner test": True,
    "Adding the MRS does not reduce": False,
    "The MRS significantly reduces L1's IADC": True,
    "I&I completes the test in shorter time": True,
    "I&I's IADC is less affected": False,
    "In the simulations the MRS leads": True,
    "Unconstrained L1 has the lowest IAE of lab session 1": False,
    "The LP filter did not reduce L1's tracking": True,
    "The LP filter did not reduce the noise": True,
    "L1-MRS (rate x1.2) follows": False,
    "L1-MRS is faster than NP-NV": False,
    "The MRS reduces IAEW compared": True,
    "I&I deteriorates the tracking": False,
    "I&I-MRS lowers IADC": True,
    "I&I-MRS still has a higher energy": True,
    "In the experiments the MRS reduces": True,
    "No significant difference in overall pose": True,
    "The up-scaled L2 reduces IAEW": False,
    "The up-scaled L2 reduces IADC": False,
    "L1-MRS has a lower IADC than NP-NV": True,
    "The MRS reduces L1's energy": True,
    "With limits [5, 5, 3] the ship tracks": False,
    "The higher allowance increases IAEW": False,
    "With limits [5, 5, 3] the IADC": True,
    "L1-CG has far lower IAE": True,
    "L1 has consistently lower run times": False,
}


def _expect(c):
    hits = [v for k, v in EXPECT.items() if c.text.startswith(k)]
    assert len(hits) <= 1, c.text
    return Claim(c.table, c.text, c.where, c.check, c.why, hits[0] if hits else None)


CLAIMS = [_expect(c) for c in CLAIMS]


def check_claims(table_means: dict, table: str | None = None) -> list[tuple[Claim, bool, str]]:
    """Evaluate every claim whose table (and every case it names) is in ``table_means``.
    Returns (claim, holds, the numbers) in the order of :data:`CLAIMS`."""
    out = []
    for c in CLAIMS:
        if (table is not None and c.table != table) or c.table not in table_means:
            continue
        try:
            ok, detail = c.check(table_means[c.table])
        except (KeyError, TypeError, ZeroDivisionError):
            continue                        # a case of the claim was not run
        out.append((c, bool(ok), detail))
    return out


def spread(results, idx, key="iaew") -> float | None:
    """Standard deviation over mean of a case's metric across seeds."""
    vals = [r[key] for r in results if r["idx"] == idx]
    if len(vals) < 2:
        return None
    return statistics.stdev(vals) / statistics.mean(vals)


# --------------------------------------------------------------------------- the report
def _ms(vals):
    vals = [v for v in vals if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return f"{vals[0]:.1f}"
    return f"{statistics.mean(vals):.1f} ± {statistics.stdev(vals):.1f}"


def report(results, seeds, idxs) -> str:
    """campaign.md: the four tables beside the thesis', their ordering claims, the spread."""
    lines = [f"Monte Carlo over seeds {', '.join(map(str, seeds))} (mean ± standard deviation); "
             "thesis values in parentheses. Metrics against the target; with the governor "
             "also against the governed reference eta_i (ERRATA).", ""]
    tm = means(results)
    for table in TABLES:
        rows = [i for i in idxs if CASES[i].table == table]
        if not rows:
            continue
        lines += [f"### {TITLES[table]}", "",
                  "| controller | completed | time (s) | IAE | IAEW | IADC | IAE vs eta_i | "
                  "IAEW vs eta_i |", "|---|---|---|---|---|---|---|---|"]
        for i in rows:
            c = CASES[i]
            rs = [r for r in results if r["idx"] == i]
            done = sum(r["completed"] for r in rs)
            th = c.thesis
            lines.append(
                f"| {c.label} | {done}/{len(rs)} | {_ms([r['time_s'] for r in rs])} | "
                f"{_ms([r['iae'] for r in rs])} ({th[0]}) | {_ms([r['iaew'] for r in rs])} "
                f"({th[1]}) | {_ms([r['iadc'] for r in rs])} ({th[2]}) | "
                f"{_ms([r['iae_ref'] for r in rs])} | {_ms([r['iaew_ref'] for r in rs])} |")
        lines.append("")
        verdicts = check_claims(tm, table)
        if verdicts:
            n_ok = sum(ok for _, ok, _ in verdicts)
            lines += [f"Ordering claims of the text ({n_ok} of {len(verdicts)} hold):", ""]
            for c, ok, detail in verdicts:
                v = "holds" if ok else "**does not hold**"
                why = f" Why: {c.why}" if (not ok and c.why) else ""
                lines.append(f"- {v}: {c.text} ({c.where}). {detail}.{why}")
            lines.append("")
    ii = [i for i in idxs if CASES[i].table == "3.3" and CASES[i].label == "I&I unconstr."]
    if ii and spread(results, ii[0]) is not None:
        lines += [f"I&I's IAEW spread across seeds on thesis_sim: "
                  f"{100 * spread(results, ii[0]):.1f} % (standard deviation / mean).", ""]
    return "\n".join(lines)


def run_campaign(seeds, jobs, out: Path, max_time=1500.0, cases=None, progress=print):
    out.mkdir(parents=True, exist_ok=True)
    idxs = cases if cases is not None else list(range(len(CASES)))
    work = [(i, s, max_time) for i in idxs for s in seeds]
    results = []
    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = [ex.submit(_one, w) for w in work]
        for n, f in enumerate(as_completed(futs), 1):
            r = f.result()
            results.append(r)
            c = CASES[r["idx"]]
            progress(f"[{n}/{len(work)}] Table {c.table} {c.label:14s} seed {r['seed']}: IAE "
                     f"{r['iae']:.1f} IAEW {r['iaew']:.1f} IADC {r['iadc']:.1f} "
                     f"({'complete' if r['completed'] else 'INCOMPLETE'}, {r['time_s']:.0f} s) "
                     f"[{time.monotonic() - t0:.0f} s]")
    with open(out / "campaign.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["table", "controller", "profile", "law", "handling", "seed", "completed",
                    "time_s", "iae", "iaew", "iadc", "iae_vs_eta_i", "iaew_vs_eta_i"])
        for r in sorted(results, key=lambda r: (r["idx"], r["seed"])):
            c = CASES[r["idx"]]
            w.writerow([c.table, c.label, c.profile, c.law, c.handling, r["seed"], r["completed"],
                        f"{r['time_s']:.2f}", f"{r['iae']:.4f}", f"{r['iaew']:.4f}",
                        f"{r['iadc']:.4f}", r["iae_ref"] or "", r["iaew_ref"] or ""])
    md = report(results, seeds, idxs)
    (out / "campaign.md").write_text(md)
    _plot(results, out)
    return md


def _plot(results, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(16, 4.8))
    idxs = sorted({r["idx"] for r in results})
    labels = [f"{CASES[i].table} {CASES[i].label}" for i in idxs]
    for ax, key, k in zip(axs, ("iae", "iaew", "iadc"), range(3)):
        ours = [statistics.mean([r[key] for r in results if r["idx"] == i]) for i in idxs]
        theirs = [CASES[i].thesis[k] for i in idxs]
        x = range(len(idxs))
        ax.bar([v - 0.2 for v in x], ours, 0.4, label="csad-dp (mean)")
        ax.bar([v + 0.2 for v in x], theirs, 0.4, label="thesis")
        ax.set_xticks(list(x))
        ax.set_xticklabels(labels, rotation=70, ha="right", fontsize=7)
        ax.set_title(key.upper())
        ax.grid(True, axis="y", alpha=0.3)
    axs[0].legend()
    fig.tight_layout()
    fig.savefig(out / "campaign.png", dpi=110)
    plt.close(fig)


def main(argv=None):
    argv = user_args(argv)
    if any(a == "--study" or a.startswith("--study=") for a in argv):
        # campaign --study NAME [--scheduler tcp://HOST:PORT] ...: the study engine (dask)
        from .study import main as study_main
        return study_main(argv)
    ap = argparse.ArgumentParser(prog="campaign", description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=int, default=5, help="Monte Carlo seeds (1..N)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="runs/campaign")
    ap.add_argument("--max-time", type=float, default=1500.0)
    ap.add_argument("--tables", nargs="+", choices=TABLES, default=list(TABLES),
                    help="the tables to run (default: all)")
    ap.add_argument("--study", metavar="NAME", help="run a study (thesis, l2, or a file of "
                    "config/studies) on the Dask study engine instead: "
                    "`ros2 run csad_bringup study --help` lists its options (--scheduler ...)")
    args = ap.parse_args(argv)
    idxs = [i for i, c in enumerate(CASES) if c.table in args.tables]
    md = run_campaign(list(range(1, args.seeds + 1)), args.jobs, Path(args.out), args.max_time,
                      cases=idxs)
    print()
    print(md)
    print(f"written: {args.out}/campaign.md, campaign.csv, campaign.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
