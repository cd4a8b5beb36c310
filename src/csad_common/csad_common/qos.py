"""QoS profiles of the graph.

Data topics are reliable with a very deep history (100000 samples, about 15 min at 100 Hz):
in lockstep every message counts and nothing may be dropped by a slow subscriber (the recorder,
the metrics), which may lag and catch up. Seen here: KEEP_LAST 200 lost messages to a loaded
recorder; KEEP_ALL made the plant's publish fail once the writer's history filled. /diagnostics keeps the last few; the completion flag is latched.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
DIAG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
