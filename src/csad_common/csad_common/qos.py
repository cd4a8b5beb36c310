"""QoS profiles of the graph.

Data topics are reliable and keep all: in lockstep every message counts, and nothing may be
dropped by a slow subscriber (the recorder, the metrics); a slow reader slows the writer instead
(seen: with KEEP_LAST 200 a loaded recorder lost messages). /diagnostics keeps the last few; the completion flag is latched.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

DATA = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
DIAG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
