"""A recorded run read back from its bag: the time series the plots draw and the metrics
``evaluate`` recomputes (with the same join and core as the live node). Where the bag holds the
allocator's ``thrusters/command``, the join takes it too (per-thruster figures, as the live node
with ``node.thrusters``); its series ``thrusters`` holds (thrust 1..6, azimuth 1..6)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from csad_common.bag import BagError, BagReader

from .join import MetricsJoin

TOPICS = {
    "estimate": "state/estimate", "truth": "state/truth", "target": "guidance/target",
    "tau": "control/tau", "tau_desired": "control/tau_desired",
    "reference": "guidance/reference", "pose": "qualisys/pose",
    "thrusters": "thrusters/command",
}


def _deser(data, cls):
    from rclpy.serialization import deserialize_message
    return deserialize_message(data, cls)


@dataclass
class RunLog:
    name: str
    series: dict = field(default_factory=dict)    # key -> (t_ns array, values array)
    join: MetricsJoin | None = None
    summary: dict | None = None                   # summary.json of the run, when present
    error: str | None = None

    def get(self, key):
        return self.series.get(key, (np.zeros(0), np.zeros((0, 3))))


def find_bag(path: Path) -> Path:
    if (path / "metadata.yaml").is_file() or list(path.glob("*.mcap")):
        return path
    for sub in ("bag", "rosbag"):
        if (path / sub).is_dir():
            return path / sub
    cands = [p for p in path.iterdir() if p.is_dir() and (p / "metadata.yaml").is_file()]
    if cands:
        return cands[0]
    raise BagError(f"{path} is neither a bag nor a run directory with one")


def load_run(path, *, namespace: str | None = None, propeller=None) -> RunLog:
    """Read a bag (or a run directory holding ``bag/`` and ``summary.json``).

    The join gets each message's log time as its clock (the recorder's clock at receipt, or on
    simulated time the message's stamp when it lies within the recorder's stamp window ahead
    of that clock: csad_metrics.logtime), so a message stamped ahead of it is refused as the
    live metrics node refused it.
    ``propeller`` (csad_thrusters.config.PropellerConfig) of the shaft power: default the one
    the run's summary.json names (``metrics.thrusters.propeller``), else the thrusters'
    defaults (the live node's default)."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from csad_thrusters.msgs import command_from_msg

    from csad_common.msgs import odom_to_state, pose_to_eta, stamp_to_ns, target_from_msg, \
        wrench_to_tau

    path = Path(path)
    summary = None
    if path.is_dir() and (path / "summary.json").is_file():
        summary = json.loads((path / "summary.json").read_text())
    if propeller is None and summary is not None:
        named = summary.get("metrics", {}).get("thrusters", {}).get("propeller")
        if named is not None:
            from csad_model.config import build
            from csad_thrusters.config import PropellerConfig
            propeller = build(PropellerConfig, named)
    bag = find_bag(path) if path.is_dir() else path
    reader = BagReader(bag)
    msgs = list(reader.messages())
    names = {m.topic for m in msgs}

    def full(rel):
        for cand in ([f"{namespace.rstrip('/')}/{rel}"] if namespace else []) + \
                [f"/csad/{rel}", f"/{rel}"]:
            if cand in names:
                return cand
        ends = [n for n in names if n.endswith("/" + rel)]
        return ends[0] if ends else None

    topics = {k: full(v) for k, v in TOPICS.items()}
    if topics["estimate"] is None and topics["pose"] is None:
        raise BagError(f"{bag}: no state/estimate or qualisys/pose topic (topics: "
                       f"{', '.join(sorted(names)) or 'none'})")
    by_topic = {v: k for k, v in topics.items() if v}
    expect_truth = topics["truth"] is not None
    expect_ref = topics["reference"] is not None
    # as the live node did: with the command in the bag, unless the run's summary shows the
    # node ran without node.thrusters (its samples then never waited for a command)
    expect_thrusters = topics["thrusters"] is not None and (
        summary is None or "thrusters" in summary.get("metrics", {}))
    join = MetricsJoin(expect_truth=expect_truth, expect_reference=expect_ref,
                       expect_thrusters=expect_thrusters, propeller=propeller)
    acc = {k: ([], []) for k in TOPICS}
    classes = {"estimate": Odometry, "truth": Odometry, "target": MultiDOFJointTrajectory,
               "tau": WrenchStamped, "tau_desired": WrenchStamped,
               "reference": MultiDOFJointTrajectory, "pose": PoseStamped,
               "thrusters": JointState}
    for m in msgs:
        key = by_topic.get(m.topic)
        if key is None:
            continue
        msg = _deser(m.data, classes[key])
        ns = stamp_to_ns(msg.header.stamp)
        if key in ("estimate", "truth"):
            eta, nu, _ = odom_to_state(msg)
            acc[key][0].append(ns)
            acc[key][1].append((*eta, *nu))
            if key == "estimate":
                join.add_estimate(ns, eta, nu, now_ns=m.t_ns)
            else:
                join.add_truth(ns, eta, nu, now_ns=m.t_ns)
        elif key in ("target", "reference"):
            eta, _d, _dd, leg, done = target_from_msg(msg)
            acc[key][0].append(ns)
            acc[key][1].append((*eta, leg))
            if key == "target":
                join.add_target(ns, eta, leg, done, now_ns=m.t_ns)
            else:
                join.add_reference(ns, eta, now_ns=m.t_ns)
        elif key in ("tau", "tau_desired"):
            tau = wrench_to_tau(msg)
            acc[key][0].append(ns)
            acc[key][1].append(tau)
            if key == "tau":
                join.add_tau(ns, tau, now_ns=m.t_ns)
        elif key == "pose":
            acc[key][0].append(ns)
            acc[key][1].append(pose_to_eta(msg.pose))
        elif key == "thrusters":
            try:
                thrust, alpha = command_from_msg(msg)
            except ValueError as exc:          # refused and counted, as the live node does
                join.refuse_invalid("thrusters", str(exc))
                continue
            acc[key][0].append(ns)
            acc[key][1].append((*thrust, *alpha))
            join.add_thrusters(ns, thrust, alpha, now_ns=m.t_ns)
    series = {k: (np.array(t, dtype=np.int64), np.array(v, dtype=float))
              for k, (t, v) in acc.items() if t}
    return RunLog(name=path.name, series=series, join=join, summary=summary, error=reader.error)
