"""``ros2 run csad_thrusters plot <run dir or bag> [-o DIR]``: per-thruster thrust and azimuth
(and propeller speed, where the plant recorded it) over time, ``thrusters.png``.

Reads ``state/thrusters`` (the plant's, sensor_msgs/JointState: position = azimuth, velocity =
shaft speed, effort = effective thrust) or, without it, ``thrusters/command`` (the allocator's:
position = commanded azimuth, effort = commanded thrust), by name in any namespace; time is the
messages' header stamp. Joints are matched by name (``config.NAMES``).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from csad_common.bag import BagError, BagReader

from .config import NAMES

TOPICS = ("state/thrusters", "thrusters/command")


def _bag_path(path: Path) -> Path:
    return path / "bag" if (path / "bag").is_dir() else path


def read_thrusters(path) -> dict:
    """{'topic', 't_s', 'thrust_n', 'alpha_rad', 'n_rps' (or None)} from a bag or a run dir."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    reader = BagReader(_bag_path(Path(path)))
    found = {}
    for m in reader.messages():
        for suffix in TOPICS:
            if m.topic.endswith(suffix) and m.type == "sensor_msgs/msg/JointState":
                found.setdefault(suffix, []).append(m.data)
    for suffix in TOPICS:
        if suffix in found:
            break
    else:
        raise BagError(f"{path}: no {' or '.join(TOPICS)} (sensor_msgs/JointState) in the bag")
    t, thrust, alpha, speed = [], [], [], []
    for raw in found[suffix]:
        js = deserialize_message(raw, JointState)
        idx = {n: i for i, n in enumerate(js.name)}
        if any(n not in idx for n in NAMES):
            continue
        t.append(js.header.stamp.sec + js.header.stamp.nanosec * 1e-9)
        thrust.append([js.effort[idx[n]] for n in NAMES])
        alpha.append([js.position[idx[n]] for n in NAMES])
        if len(js.velocity) == len(js.name):
            speed.append([js.velocity[idx[n]] / (2.0 * math.pi) for n in NAMES])
    return {"topic": suffix, "t_s": np.array(t), "thrust_n": np.array(thrust),
            "alpha_rad": np.array(alpha),
            "n_rps": np.array(speed) if speed and len(speed) == len(t) else None}


def plot(path, out_dir=None) -> Path:
    """Write ``thrusters.png`` for a run directory or bag; returns its path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    d = read_thrusters(path)
    out = Path(out_dir) if out_dir is not None else (
        Path(path) if Path(path).is_dir() and (Path(path) / "bag").is_dir() else Path("."))
    out.mkdir(parents=True, exist_ok=True)
    rows = 3 if d["n_rps"] is not None else 2
    fig, ax = plt.subplots(rows, 1, figsize=(10, 2.6 * rows), sharex=True)
    for i, name in enumerate(NAMES):
        ax[0].plot(d["t_s"], d["thrust_n"][:, i], lw=0.8, label=f"{i + 1} {name}")
        ax[1].plot(d["t_s"], np.degrees(np.unwrap(d["alpha_rad"][:, i])), lw=0.8)
        if rows == 3:
            ax[2].plot(d["t_s"], d["n_rps"][:, i], lw=0.8)
    kind = "effective" if d["topic"] == "state/thrusters" else "commanded"
    ax[0].set_ylabel(f"{kind} thrust (N)")
    ax[1].set_ylabel("azimuth (deg)")
    if rows == 3:
        ax[2].set_ylabel("propeller (rev/s)")
    ax[-1].set_xlabel("t (s)")
    ax[0].legend(ncol=3, fontsize=7)
    ax[0].set_title(f"thrusters ({d['topic']})")
    for a in ax:
        a.grid(alpha=0.3)
    f = out / "thrusters.png"
    fig.savefig(f, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return f


def main(argv=None):
    ap = argparse.ArgumentParser(prog="plot", description=__doc__.split("\n\n")[0])
    ap.add_argument("path", help="run directory (with bag/) or bag")
    ap.add_argument("-o", "--out", default=None, help="output directory")
    args = ap.parse_args(argv)
    try:
        f = plot(args.path, args.out)
    except (BagError, OSError) as exc:
        print(f"plot: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
