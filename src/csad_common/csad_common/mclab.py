"""The real CSAD logs of July 2017 (``shared/data/mclab_2017``): tab-separated, decimal commas,
mm, degrees, LabVIEW time (seconds since 1904-01-01 UTC). Pure Python, no ROS."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from csad_model import ssa

#: Seconds from the LabVIEW epoch (1904-01-01) to the Unix epoch (1970-01-01).
LABVIEW_TO_UNIX_S = 2082844800.0


class LogError(ValueError):
    """A log file that cannot be read, with the reason."""


@dataclass
class LabLog:
    name: str
    t_unix_s: np.ndarray          # (n,)
    eta_ned: np.ndarray           # (n, 3): m, m, rad
    tau: np.ndarray | None        # (n, 3) applied generalized force (normalized units), if any
    tau_commanded: np.ndarray | None


def _num(s: str) -> float:
    return float(s.replace(",", "."))


def read_log(path: str | Path) -> LabLog:
    """One log: the pose columns ``x_m``, ``y_m`` (mm) and ``psi_m`` (deg) as eta_ned in m, m,
    rad (heading wrapped to [-pi, pi)), ``Absolute Time`` (LabVIEW s) as Unix seconds, and the
    force columns where the log has them. Malformed rows are skipped; a log without the pose
    columns or without one readable row raises :class:`LogError` naming what is missing."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc}") from None
    if len(lines) < 2:
        raise LogError(f"{path}: no data rows")
    head = [h.strip() for h in lines[0].split("\t")]
    need = ("x_m", "y_m", "psi_m", "Absolute Time")
    missing = [n for n in need if n not in head]
    if missing:
        raise LogError(f"{path}: missing column(s) {', '.join(missing)}; found {', '.join(head)}")
    idx = {h: i for i, h in enumerate(head)}
    rows = []
    bad = 0
    for ln in lines[1:]:
        parts = ln.split("\t")
        if len(parts) < len(head):
            bad += 1
            continue
        try:
            rows.append([_num(p) for p in parts[:len(head)]])
        except ValueError:
            bad += 1
    if not rows:
        raise LogError(f"{path}: no readable data rows ({bad} malformed)")
    a = np.array(rows)
    t = a[:, idx["Absolute Time"]] - LABVIEW_TO_UNIX_S
    eta = np.column_stack([a[:, idx["x_m"]] / 1000.0, a[:, idx["y_m"]] / 1000.0,
                           np.radians(a[:, idx["psi_m"]])])
    eta[:, 2] = ssa(eta[:, 2])

    def cols(names):
        if all(n in idx for n in names):
            return a[:, [idx[n] for n in names]]
        return None
    return LabLog(path.stem, t, eta, cols(("tau_surge", "tau_sway", "tau_psi")),
                  cols(("tau_commanded_x", "tau_commanded_y", "tau_commanded_psi")))


def identical_runs(eta: np.ndarray, tol: float = 1e-8) -> list[int]:
    """Lengths of runs of identical consecutive samples (all DOF within tol)."""
    same = np.all(np.abs(np.diff(eta, axis=0)) <= tol, axis=1)
    runs, n = [], 1
    for s in same:
        if s:
            n += 1
        else:
            runs.append(n)
            n = 1
    runs.append(n)
    return runs
