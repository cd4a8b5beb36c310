"""The live metrics node's rows (metrics.csv) are spooled to a temporary file, so its memory
stays flat over a long run (a 1-hour lockstep run grew the node from 77 to 417 MB with rows
kept as tuples: `python benchmarks/bench_long.py --lockstep`); what comes back is the same
floats, and a join with a spool writes the same metrics.csv and summary as one with a list."""
import math
import random
import tracemalloc

import pytest

from csad_metrics.join import MetricsJoin, RowSpool

pytestmark = pytest.mark.core


def _rows(n, width, seed=3):
    rnd = random.Random(seed)
    specials = [0.0, -0.0, 1e-300, -1e300, math.pi, 5e-324]
    return [tuple(rnd.choice(specials) if rnd.random() < 0.1 else rnd.uniform(-1e3, 1e3)
                  for _ in range(width)) for _ in range(n)]


def test_a_spool_gives_back_the_same_floats_bit_for_bit():
    rows = _rows(10_000, 25)
    spool = RowSpool()
    for r in rows:
        spool.append(r)
    assert len(spool) == len(rows) and spool
    assert spool[0] == rows[0] and spool[-1] == rows[-1]
    back = list(spool)
    assert [tuple(map(repr, r)) for r in back] == [tuple(map(repr, r)) for r in rows]
    spool.append(rows[0])                    # appending after reading goes on at the end
    assert len(list(spool)) == len(rows) + 1 and spool[-1] == rows[0]


def test_a_spool_refuses_a_row_of_another_width_and_an_inner_index():
    spool = RowSpool()
    assert not spool
    spool.append((1.0, 2.0))
    with pytest.raises(ValueError):
        spool.append((1.0, 2.0, 3.0))
    spool.append((3.0, 4.0))
    spool.append((5.0, 6.0))
    with pytest.raises(IndexError):
        spool[1]


def test_a_spool_keeps_memory_flat():
    spool = RowSpool()
    row = tuple(float(i) for i in range(25))
    tracemalloc.start()
    for _ in range(2000):
        spool.append(row)
    base = tracemalloc.get_traced_memory()[0]
    for _ in range(50_000):
        spool.append(row)
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    # a list of these rows grows by several hundred bytes a row (a tuple and its floats:
    # over 10 MB here); the spool by its file buffer at most
    assert grown < 200_000


def _feed(join):
    for k in range(500):
        ns = k * 10_000_000
        t = k * 0.01
        join.add_estimate(ns, (0.1 * math.sin(t), 0.05 * t, 0.01), (0.0, 0.0, 0.0))
        join.add_target(ns, (0.2, 0.0, 0.0), 0, k == 499)
        join.add_tau(ns, (1.0, -0.5, 0.1 * math.cos(t)))


def test_a_join_with_a_spool_writes_what_a_join_with_a_list_writes(tmp_path):
    a, b = MetricsJoin(), MetricsJoin(rows=RowSpool())
    for j in (a, b):
        _feed(j)
    assert len(a.rows) == len(b.rows) > 0
    a.write(tmp_path / "a")
    b.write(tmp_path / "b")
    assert (tmp_path / "a/metrics.csv").read_text() == (tmp_path / "b/metrics.csv").read_text()
    assert (tmp_path / "a/summary.json").read_text() == (tmp_path / "b/summary.json").read_text()


def test_metrics_csv_header_names_every_column_with_six_thrusters(tmp_path):
    join = MetricsJoin(expect_thrusters=True, rows=RowSpool())
    for k in range(50):
        ns = k * 10_000_000
        join.add_estimate(ns, (0.01 * k, 0.0, 0.0), (0.0, 0.0, 0.0))
        join.add_target(ns, (0.2, 0.0, 0.0), 0, k == 49)
        join.add_tau(ns, (1.0, 0.0, 0.0))
        join.add_thrusters(ns, (0.1, 0.2, 0.3, 0.1, 0.2, 0.3), (0.0,) * 6)
    join.write(tmp_path)
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    width = len(lines[0].split(","))
    assert width > 7 and all(len(line.split(",")) == width for line in lines[1:])
