"""What a full garbage collection costs the real-time plant process, before and after
gc.freeze() (csad_common.realtime's CSAD_RT_GC=freeze): the objects of the start-up (rclpy,
numpy, the node) leave the collector, so a generation-2 collection in the run scans only what
the run made. In the 10-minute real-time runs the largest latency was the plant's one
generation-2 collection (16-31 ms, at t = 82 s).

Run: python benchmarks/bench_gc.py
"""
import gc
import os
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


if __name__ == "__main__":
    main()
