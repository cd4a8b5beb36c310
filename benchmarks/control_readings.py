"""The figures behind the control readings of README's campaign section (issue 12.3-12.5),
with the offline twin on lab2, seed 1 (and seeds 1-3 for the demand):

- MRS: the held reading of d(tau_c) against the spread one (IADC against NP-NV's);
- CG: Table 4.6's rows read as (K_a, K_b) against swapped (run time, IAE against eta_i);
- I&I's demand against the plant's limit (sway tau_desired rms, peak, share above the limit);
- issue 17, ``--attained`` (only this section): six thrusters (tests/thrusters/lab2_six.yaml),
  L1 and I&I with MRS closing on the applied force against the attained one
  (``attained.source``), with all thrusters and with the bow thruster (1) lost at 20 s.

    python benchmarks/control_readings.py [--attained]
"""
import sys
from pathlib import Path

import numpy as np

from csad_bringup.twin import LOG_COLUMNS, run

SWAY_LIMIT_N = 1.979    # the lab2 plant's sway limit (Section 4.3.2)


def headline(r):
    t = r.metrics["total"]
    return f"IAE {t['iae']:.1f} IAEW {t['iaew']:.1f} IADC {t['iadc']:.1f}, {r.sim_time_s:.0f} s"


def main():
    print("MRS reading (lab2, seed 1)")
    r = run("lab2", law="npnv", handling="none", seed=1, log=False)
    print(f"  NP-NV            {headline(r)}")
    r = run("lab2", law="l1", handling="none", seed=1, log=False)
    print(f"  L1 unconstrained {headline(r)}")
    for mode in ("held", "spread"):
        r = run("lab2", law="l1", handling="mrs", seed=1, log=False,
                overrides={"controller": {"mrs.tau_c_rate": mode}})
        print(f"  L1-MRS {mode:9s} {headline(r)}")

    print("CG, Table 4.6's rows (lab2, L1-CG, seed 1)")
    a, b = (0.01, 0.01, 0.05), (0.05, 0.05, 0.01)
    for name, (ka, kb) in (("first row K_a", (a, b)), ("swapped", (b, a))):
        r = run("lab2", law="l1", handling="cg", seed=1, log=False,
                overrides={"controller": {"cg.K_a": list(ka), "cg.K_b": list(kb)}})
        ref = r.metrics_reference["total"]
        print(f"  {name:14s} {headline(r)}; against eta_i IAE {ref['iae']:.1f} "
              f"IAEW {ref['iaew']:.1f}")

    print(f"Sway demand against the plant's {SWAY_LIMIT_N} N (lab2, seeds 1-3, tau_desired)")
    i = LOG_COLUMNS.index("taud_y")
    for law, h in (("ii", "none"), ("l1", "none"), ("npnv", "none"), ("ii", "mrs")):
        rms, peak, over = [], [], []
        for seed in (1, 2, 3):
            y = run("lab2", law=law, handling=h, seed=seed).log[:, i]
            rms.append(np.sqrt(np.mean(y ** 2)))
            peak.append(np.max(np.abs(y)))
            over.append(np.mean(np.abs(y) > SWAY_LIMIT_N))
        print(f"  {law}-{h:5s} rms {np.mean(rms):.2f} N, peak {np.max(peak):.1f} N, above the "
              f"limit {100 * np.mean(over):.0f} % of the time")


SIX = Path(__file__).resolve().parents[1] / "tests" / "thrusters" / "lab2_six.yaml"


def attained():
    from csad_bringup.profiles import load_profile
    print("Attained force (six thrusters, lab2_six.yaml, seed 1, MRS)")
    for failure in (None, [1, 1, 20.0, 0, 0]):
        plant = {"seed": 1}
        if failure:
            plant["azimuths.failures.scripted"] = failure
        for law in ("l1", "ii"):
            for source in ("applied", "topic"):
                ov = {"plant": plant, "controller": {"law": law, "handling": "mrs",
                                                     "attained.source": source}}
                r = run(load_profile(str(SIX), **ov), log=False)
                c = r.controller
                est = c.get("w_hat_ned") or c.get("phi_hat", ())[8:]
                print(f"  {'bow lost at 20 s' if failure else 'all thrusters':16s} {law}-mrs "
                      f"{source:7s} {headline(r)}; disturbance estimate at the end "
                      f"[{', '.join(f'{x:.2f}' for x in est)}]")


if __name__ == "__main__":
    if "--attained" in sys.argv[1:]:
        attained()
    else:
        main()
