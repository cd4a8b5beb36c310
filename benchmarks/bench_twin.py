"""Real-time factor of the offline twin: the full 4-corner test, L1 with MRS on lab2.
Run: python benchmarks/bench_twin.py"""
from csad_bringup import twin

for law, h in (("l1", "mrs"), ("npnv", "none")):
    r = twin.run("lab2", law=law, handling=h, log=False)
    print(f"{law} {h}: {r.sim_time_s:.1f} s simulated in {r.wall_time_s:.2f} s, real-time "
          f"factor {r.rtf:.0f}x")
