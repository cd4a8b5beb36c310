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
