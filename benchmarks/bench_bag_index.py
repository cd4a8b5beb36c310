"""What the bag writer keeps in memory per chunk: the MCAP chunk index (the bag's summary needs
it at close), measured with tracemalloc while writing 900 messages per second of 200 bytes in
0.25 s chunks, as the recorder does. The messages themselves are not kept.
Run: python benchmarks/bench_bag_index.py [--chunks 2400]"""
import argparse
import tempfile
import tracemalloc
from pathlib import Path

from csad_common.bag import BagWriter

ap = argparse.ArgumentParser()
ap.add_argument("--chunks", type=int, default=2400, help="2400 chunks = 10 min of recording")
args = ap.parse_args()
w = BagWriter(Path(tempfile.mkdtemp()) / "bag", flush_period_s=1e9,  # flush by hand below
              split_s=None)                 # one file: its index grows with each chunk
topics = {"/csad/qualisys/pose": "geometry_msgs/msg/PoseStamped",
          "/csad/state/estimate": "nav_msgs/msg/Odometry",
          "/csad/control/tau": "geometry_msgs/msg/WrenchStamped"}
for name, type_name in topics.items():
    w.add_topic(name, type_name, [])
names = list(topics)
payload = bytes(200)
t_ns = 0


def write(n_chunks):
    global t_ns
    for _ in range(n_chunks):
        for k in range(225):                      # 0.25 s at 900 messages per second
            w.write(names[k % 3], t_ns, payload)
            t_ns += 1_111_111
        w.flush()


write(100)
tracemalloc.start()
m0 = tracemalloc.get_traced_memory()[0]
write(args.chunks)
m1 = tracemalloc.get_traced_memory()[0]
tracemalloc.stop()
w.close()
per = (m1 - m0) / args.chunks
print(f"{args.chunks} chunks ({args.chunks * 225} messages): {(m1 - m0) / 2**20:.2f} MiB kept, "
      f"{per:.0f} B per chunk = {per * 4 * 3600 / 2**20:.1f} MiB per hour at 4 chunks/s "
      f"(the messages written: {args.chunks * 225 * 200 / 2**20:.0f} MiB)")
