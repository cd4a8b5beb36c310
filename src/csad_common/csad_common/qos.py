"""QoS profiles of the graph.

Stream topics are reliable with a deep history: a reliable publisher keeps a sample until every
reliable subscriber has it, but KEEP_LAST overwrites it once ``depth`` newer samples are queued,
so the depth must cover the longest lag of the slowest subscriber (the recorder, the metrics),
which may stall and catch up. Data and /clock: 100000 samples (100 s at 1 kHz, about 15 min at
100 Hz); /diagnostics: 10000. Seen here: KEEP_LAST 200 lost data to a loaded recorder, and
/clock at depth 10 lost 6 stretches of a run on a loaded machine (30168 /clock against 30288
poses); KEEP_ALL made the plant's publish fail once the writer's history filled. The history
holds only unacknowledged samples, so a subscriber that keeps up costs nothing; rclpy's own
/clock subscription (use_sim_time) is best effort and takes just the newest. Latched topics
(states such as the leg or the completion flag) keep their newest value.

What the depth and the reliability cost (issue 15, ``python benchmarks/bench_delivery.py
--only suspects --reps 3``, receiving-process CPU per delivery, 1000 Odometry one every 2 ms,
medians of 3 interleaved rounds, 14 Dec 2026): nothing measurable. At load 1: DATA 62 us,
KEEP_LAST 1000 +2 us (-47..+63 over the rounds), KEEP_ALL -6 (-39..+18), best effort on both
sides +7 (-37..+15); at load 8-9: KEEP_LAST 1000 +1, KEEP_LAST 100 +13, KEEP_ALL +19 (-35..+32),
best effort +15. The history holds only what is not yet taken, so its depth is not searched
per sample; heartbeats and acknowledgements are not what a delivery costs either. What does
cost is the wake-up: one message per wake-up 55-62 us (load 1) against 28 us each when four
arrive together, or when the reader wakes every 20 ms and drains its queue (see
docs/LOCKSTEP.md, "What a delivery costs"). So the depths stay: every message is kept
(``tests/common/test_qos_lag.py``: a reader that stalls gets all 3000 of a burst in order, one
of depth 100 does not).
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
DIAG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Real-time inputs from drivers (a mocap driver, another host): best effort, shallow. A
#: best-effort subscription matches reliable and best-effort publishers alike (the sensor-data
#: profile of most mocap drivers), and a slow subscriber gets the newest samples, not a backlog.
#: Lockstep keeps the deep reliable DATA queues (there every message counts).
REALTIME_INPUT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                            reliability=ReliabilityPolicy.BEST_EFFORT,
                            durability=DurabilityPolicy.VOLATILE)
