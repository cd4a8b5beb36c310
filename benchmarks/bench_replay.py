"""Offline replay of ten minutes of 100 Hz pose data through the estimator core (bag read,
CDR decode, estimator, summary). Run: python benchmarks/bench_replay.py"""
import tempfile
import time
from pathlib import Path

from rclpy.serialization import serialize_message

from csad_common.bag import BagWriter
from csad_common.msgs import ns_to_stamp, pose_msg
from csad_estimator.config import EstimatorConfig
from csad_estimator.replay import replay_offline
from csad_model.config import build
from csad_plant.config import PlantConfig
from csad_plant.core import Plant

d = Path(tempfile.mkdtemp()) / "ten_minutes"
p = Plant(build(PlantConfig, {"mocap": {"faults": {"freeze_rate": 0.05, "jump_rate": 0.05}}}))
with BagWriter(d) as w:
    w.add_topic("/csad/qualisys/pose", "geometry_msgs/msg/PoseStamped")
    for k in range(60000):
        m, _ = p.measure()
        if m is not None:
            w.write("/csad/qualisys/pose", k * 10_000_000,
                    serialize_message(pose_msg(m.eta_ned, ns_to_stamp(k * 10_000_000))))
        p.command((1.0, 0.3, 0.1), p.t)
        p.advance()
for kind in ("thesis", "observer"):
    t0 = time.perf_counter()
    r = replay_offline(d, build(EstimatorConfig, {"kind": kind}))
    print(f"{kind:8s}: {r.samples} samples (10 min at 100 Hz) replayed in "
          f"{time.perf_counter() - t0:.2f} s")
