"""``ros2 run csad_thrusters plot <run dir or bag> [-o DIR] [--if-present]``: per-thruster
thrust and azimuth (and propeller speed, where the plant recorded it) over time,
``thrusters.png`` (in the run directory by default).

Reads ``state/thrusters`` (the plant's, sensor_msgs/JointState: position = azimuth, velocity =
shaft speed, effort = effective thrust) and ``thrusters/command`` (the allocator's: position =
commanded azimuth, effort = commanded thrust), by name in any namespace; time is the messages'
header stamp. Joints are matched by name (``config.NAMES``). With both, the commands are drawn
dashed over the effective values, one panel per thruster (a lost thruster: command and thrust
at zero). ``--if-present``: a bag without either topic (a profile with the generalized force)
is not an error: nothing is drawn, exit 0.

As a function: ``plot(run_dir_or_bag, out_dir=None) -> Path``.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from csad_common.bag import BagError, BagReader
from csad_common.cli import user_args
from csad_common.msgs import stamp_to_s

from .config import NAMES

TOPICS = ("state/thrusters", "thrusters/command")


def _bag_path(path: Path) -> Path:
    return path / "bag" if (path / "bag").is_dir() else path


def read_all(path) -> dict:
    """``{topic suffix: series}`` for each of :data:`TOPICS` in a bag or a run dir (series as
    :func:`read_thrusters`); empty if neither is there."""
    reader = BagReader(_bag_path(Path(path)))
    found = {}
    for m in reader.messages():
        for suffix in TOPICS:
            if m.topic.endswith(suffix) and m.type == "sensor_msgs/msg/JointState":
                found.setdefault(suffix, []).append(m.data)
    return {suffix: _series(suffix, found[suffix]) for suffix in TOPICS if suffix in found}


def read_thrusters(path) -> dict:
    """{'topic', 't_s', 'thrust_n', 'alpha_rad', 'n_rps' (or None)} from a bag or a run dir:
    ``state/thrusters`` if it is there, else ``thrusters/command``."""
    every = read_all(path)
    for suffix in TOPICS:
        if suffix in every:
            return every[suffix]
    raise BagError(f"{path}: no {' or '.join(TOPICS)} (sensor_msgs/JointState) in the bag")


def _series(suffix, raws) -> dict:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    t, thrust, alpha, speed = [], [], [], []
    for raw in raws:
        js = deserialize_message(raw, JointState)
        idx = {n: i for i, n in enumerate(js.name)}
        if any(n not in idx for n in NAMES):
            continue
        t.append(stamp_to_s(js.header.stamp))
        thrust.append([js.effort[idx[n]] for n in NAMES])
        alpha.append([js.position[idx[n]] for n in NAMES])
        if len(js.velocity) == len(js.name):
            speed.append([js.velocity[idx[n]] / (2.0 * math.pi) for n in NAMES])
    return {"topic": suffix, "t_s": np.array(t), "thrust_n": np.array(thrust),
            "alpha_rad": np.array(alpha),
            "n_rps": np.array(speed) if speed and len(speed) == len(t) else None}


def plot(path, out_dir=None, *, data: dict | None = None) -> Path:
    """Write ``thrusters.png`` for a run directory or bag (or the series ``data`` of
    :func:`read_all`); returns its path. Default directory: the run directory (the bag's
    directory for a run dir with ``bag/``, else the directory the bag is in)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    every = read_all(path) if data is None else data
    if not every:
        raise BagError(f"{path}: no {' or '.join(TOPICS)} (sensor_msgs/JointState) in the bag")
    state, cmd = every.get("state/thrusters"), every.get("thrusters/command")
    main_d = state if state is not None else cmd
    p = Path(path)
    out = Path(out_dir) if out_dir is not None else (p if (p / "bag").is_dir() else p.parent)
    out.mkdir(parents=True, exist_ok=True)
    cols = 3 if main_d["n_rps"] is not None else 2
    fig, ax = plt.subplots(len(NAMES), cols, figsize=(5.0 * cols, 1.9 * len(NAMES)),
                           sharex=True, squeeze=False)
    kind = "effective" if state is not None else "commanded"
    for i, name in enumerate(NAMES):
        a_f, a_al = ax[i, 0], ax[i, 1]
        a_f.plot(main_d["t_s"], main_d["thrust_n"][:, i], lw=0.8, label=kind)
        a_al.plot(main_d["t_s"], np.degrees(np.unwrap(main_d["alpha_rad"][:, i])), lw=0.8,
                  label=kind)
        if state is not None and cmd is not None:
            a_f.plot(cmd["t_s"], cmd["thrust_n"][:, i], "--", lw=0.7, label="commanded")
            a_al.plot(cmd["t_s"], np.degrees(np.unwrap(cmd["alpha_rad"][:, i])), "--", lw=0.7,
                      label="commanded")
        a_f.set_ylabel(f"{i + 1} {name}\nthrust (N)", fontsize=8)
        a_al.set_ylabel("azimuth (deg)", fontsize=8)
        if cols == 3:
            ax[i, 2].plot(main_d["t_s"], main_d["n_rps"][:, i], lw=0.8)
            ax[i, 2].set_ylabel("propeller (rev/s)", fontsize=8)
        for a in ax[i]:
            a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=7)
    for a in ax[-1]:
        a.set_xlabel("t (s)")
    fig.suptitle("thrusters: " + " and ".join(f"{k} ({'solid' if v is main_d else 'dashed'})"
                                              for k, v in every.items()))
    fig.tight_layout()
    f = out / "thrusters.png"
    fig.savefig(f, dpi=110)
    plt.close(fig)
    return f


def main(argv=None):
    ap = argparse.ArgumentParser(prog="plot", description=__doc__.split("\n\n")[0])
    ap.add_argument("path", help="run directory (with bag/) or bag")
    ap.add_argument("-o", "--out", default=None, help="output directory (default: the run's)")
    ap.add_argument("--if-present", action="store_true",
                    help="a bag without thruster topics draws nothing and exits 0")
    args = ap.parse_args(user_args(argv))
    try:
        data = read_all(args.path)
        if not data and args.if_present:
            print(f"plot: {args.path}: no thruster topics (generalized force): nothing drawn")
            return 0
        f = plot(args.path, args.out, data=data)
    except (BagError, OSError) as exc:
        print(f"plot: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
