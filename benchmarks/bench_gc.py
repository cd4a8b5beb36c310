"""What a full garbage collection costs the real-time plant process, before and after
gc.freeze() (csad_common.realtime's CSAD_RT_GC=freeze): the objects of the start-up (rclpy,
numpy, the node) leave the collector, so a generation-2 collection in the run scans only what
the run made. In the 10-minute real-time runs the largest latency was the plant's one
generation-2 collection (16-31 ms, at t = 82 s).

Run: python benchmarks/bench_gc.py

``--plant-rss``: the plant's memory over 40 simulated minutes of six-thruster samples (the core
alone, measure + advance at 100 Hz, as fast as it runs): where the real-time plant's RSS growth
(0.24-0.32 MiB a minute over the first 10 minutes, outside what tracemalloc sees) comes from.
"""
import gc
import os
import sys
import time

os.environ.setdefault("ROS_DOMAIN_ID", "231")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402


def full_ms() -> float:
    t = time.perf_counter()
    gc.collect()
    return (time.perf_counter() - t) * 1e3


def main():
    rclpy.init()
    from csad_plant.node import PlantNode
    node = PlantNode(parameter_overrides=[Parameter("node.mode", value="realtime")])
    try:
        before = [full_ms() for _ in range(5)]
        tracked = len(gc.get_objects())
        gc.freeze()
        after = [full_ms() for _ in range(5)]
        print(f"real-time plant node built: {tracked} objects tracked by the collector; a full "
              f"collection {min(before):.1f}-{max(before):.1f} ms")
        print(f"after gc.freeze(): {len(gc.get_objects())} tracked; a full collection "
              f"{min(after):.2f}-{max(after):.2f} ms; load {os.getloadavg()[0]:.2f}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def rss_mib() -> float:
    with open("/proc/self/status") as fh:
        return next(int(x.split()[1]) for x in fh if x.startswith("VmRSS:")) / 1024.0


def plant_rss(minutes: int = 40, every_min: int = 5):
    from csad_model.config import build
    from csad_plant.config import PlantConfig
    from csad_plant.core import Plant
    p = Plant(build(PlantConfig, {"thrusters": {"model": "six"},
                                  "mocap": {"capture_rate_hz": 100.0}}))
    r0 = rss_mib()
    steps = int(every_min * 60 / p.dt)
    out = []
    for _ in range(minutes // every_min):
        for _ in range(steps):
            p.measure()
            p.advance()
        out.append(rss_mib() - r0)
    print(f"plant core (six thrusters, noise on, 100 Hz): RSS growth from the start after each "
          f"{every_min} simulated minutes: " + " ".join(f"{x:+.2f}" for x in out) + " MiB; "
          f"load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    plant_rss() if "--plant-rss" in sys.argv[1:] else main()
