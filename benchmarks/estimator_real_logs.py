"""The real 2017 logs through the estimator of kind thesis (Section 4.3.1's fault handling with
its default derivative, tracking; column "thesis"), the observer and the plain derivative filter
(the lab's original, eqs. 4.4-4.7 without limits), side by side: freezes detected, largest
velocity change per 100 Hz sample, velocity noise (std of the change per sample).
Run: python benchmarks/estimator_real_logs.py"""
import glob
from pathlib import Path

import numpy as np

from csad_estimator.config import EstimatorConfig
from csad_estimator.core import make_estimator
from csad_common.mclab import identical_runs, read_log
from csad_model.config import build

logs = sorted(glob.glob(str(Path(__file__).resolve().parents[2] / "shared/data/mclab_2017/*.tsv")))
print(f"{'log':22s} {'runs>=4':>7s} | {'freezes found':>13s} | "
      f"{'max |dnu| per sample, surge (m/s)':>36s} | {'std dnu surge (mm/s)':>24s}")
print(f"{'':22s} {'':7s} | {'thesis':>13s} | {'plain':>11s} {'thesis':>11s} {'observer':>11s} |"
      f" {'plain':>7s} {'thesis':>7s} {'obs.':>7s}")
for f in logs:
    log = read_log(f)
    runs = np.array(identical_runs(log.eta_ned))
    row = {}
    for kind in ("plain", "thesis", "observer"):
        est = make_estimator(build(EstimatorConfig, {"kind": kind, "capture_rate_hz": 50.0}))
        nus = []
        for t, eta in zip(log.t_unix_s, log.eta_ned):
            e = est.step(float(t), tuple(eta))
            nus.append(e.nu_body)
        d = np.diff(np.array(nus), axis=0)
        row[kind] = (est.counters.freezes, np.abs(d[:, 0]).max(), d[:, 0].std() * 1000)
    print(f"{log.name:22s} {int((runs >= 4).sum()):7d} | {row['thesis'][0]:13d} | "
          f"{row['plain'][1]:11.5f} {row['thesis'][1]:11.5f} {row['observer'][1]:11.5f} | "
          f"{row['plain'][2]:7.3f} {row['thesis'][2]:7.3f} {row['observer'][2]:7.3f}")
