"""How long ``reindex`` takes to make a crashed bag whole, and what it costs to check a bag
that is already whole. Writes a bag of ``--minutes`` of a 100 Hz run (900 messages per second
of 200-byte payloads in 0.25 s chunks, as the recorder writes), cuts it as a SIGKILL leaves it
(no summary, the last chunk half written), then times ``reindex`` on it and again on the whole
bag. Run: python benchmarks/bench_reindex.py [--minutes 10]"""
import argparse
import os
import tempfile
import time
from pathlib import Path

from csad_common.bag import BagWriter, reindex

ap = argparse.ArgumentParser()
ap.add_argument("--minutes", type=float, default=10.0)
args = ap.parse_args()
bag = Path(tempfile.mkdtemp()) / "bag"
w = BagWriter(bag, flush_period_s=1e9, split_s=None)
topics = {"/csad/qualisys/pose": "geometry_msgs/msg/PoseStamped",
          "/csad/state/estimate": "nav_msgs/msg/Odometry",
          "/csad/control/tau": "geometry_msgs/msg/WrenchStamped"}
for name, type_name in topics.items():
    w.add_topic(name, type_name, [])
names = list(topics)
chunks = int(args.minutes * 60 * 4)
t_ns = 0
for _ in range(chunks):
    for k in range(225):
        w.write(names[k % 3], t_ns, os.urandom(16) + bytes(184))
        t_ns += 1_111_111
    w.flush()
w.close()
f = bag / "bag_0.mcap"
data = f.read_bytes()
# a SIGKILL leaves the data section only: cut in the middle of the last chunk's record
from mcap.reader import make_reader  # noqa: E402
with open(f, "rb") as fh:
    last = make_reader(fh).get_summary().chunk_indexes[-1]
f.write_bytes(data[:last.chunk_start_offset + last.chunk_length // 2])
t0 = time.perf_counter()
rep = reindex(bag)
t1 = time.perf_counter()
rep2 = reindex(bag)
t2 = time.perf_counter()
print(f"bag: {w.count} messages, {len(data) / 2**20:.1f} MiB, {args.minutes:g} min of log time")
print(f"reindex of the crashed bag: {t1 - t0:.2f} s ({rep.line()})")
print(f"reindex of the whole bag (a check): {t2 - t1:.3f} s ({rep2.line()})")
