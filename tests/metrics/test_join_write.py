"""The end of a run: the metrics node writes metrics.csv and then summary.json, each under its
name only when whole, so that summary.json there means the run's files are complete
(scripts/run_4corner.sh stops the graph a few seconds after summary.json appears; a 1-hour run's
metrics.csv took 5.7 s to write when it came second)."""
import json
import math
import os

import pytest

from csad_metrics.join import MetricsJoin, RowSpool

pytestmark = pytest.mark.core

N = 300


def _join():
    j = MetricsJoin(rows=RowSpool())
    for k in range(N):
        ns = k * 10_000_000
        t = k * 0.01
        j.add_estimate(ns, (0.1 * math.sin(t), 0.05 * t, 0.01), (0.0, 0.0, 0.0))
        j.add_target(ns, (0.2, 0.0, 0.0), 0, k == N - 1)
        j.add_tau(ns, (1.0, -0.5, 0.1 * math.cos(t)))
    assert len(j.rows) == N
    return j


def test_summary_json_appears_only_when_metrics_csv_is_complete(tmp_path, monkeypatch):
    """A watcher on every rename: the moment summary.json takes its name, metrics.csv is
    there with every row, and summary.json did not exist before (no other way of writing it)."""
    seen = []
    real_replace = os.replace

    def watch(src, dst):
        dst = os.fspath(dst)
        if os.path.basename(dst) == "summary.json":
            assert not os.path.exists(dst), "summary.json was written before its rename"
            lines = (tmp_path / "metrics.csv").read_text().splitlines()
            assert len(lines) == N + 1 and lines[-1].count(",") == lines[0].count(",")
            assert json.loads(open(src).read())["completed"] is True
        seen.append(os.path.basename(dst))
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", watch)          # csad_common.atomic renames with it
    _join().write(tmp_path)
    assert seen == ["metrics.csv", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.csv", "summary.json"]


def test_a_failure_while_writing_the_rows_leaves_no_summary_and_no_temporary_file(tmp_path):
    j = _join()

    def broken():
        yield from [(0.0,) * 25] * 10
        raise OSError("disk full")

    j.rows = type("Rows", (), {"__iter__": lambda self: broken(), "__getitem__":
                               lambda self, i: (0.0,) * 25, "__bool__": lambda self: True})()
    with pytest.raises(OSError, match="disk full"):
        j.write(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_rewritten_run_directory_gets_whole_files(tmp_path):
    (tmp_path / "summary.json").write_text("{half")
    (tmp_path / "metrics.csv").write_text("t_s,old\n")
    s = _join().write(tmp_path, extra={"note": 1})
    assert json.loads((tmp_path / "summary.json").read_text()) == s and s["note"] == 1
    assert len((tmp_path / "metrics.csv").read_text().splitlines()) == N + 1
