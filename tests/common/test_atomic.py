"""csad_common.atomic: a file is written whole or not at all, and a killed writer's temporary
file is removed by the next write."""
import os

import pytest

from csad_common.atomic import remove_stale_temps, temp_path, write_whole
from rosutil import dead_pid

pytestmark = pytest.mark.core


def test_the_file_is_replaced_whole_and_no_temporary_is_left(tmp_path):
    p = tmp_path / "summary.json"
    p.write_text("old")
    seen = []

    def fill(f):
        f.write("new")
        seen.append(p.read_text())          # mid-write, the target is still the old file
    assert write_whole(p, fill, sync=True) == p
    assert seen == ["old"] and p.read_text() == "new"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["summary.json"]


def test_an_exception_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "metrics.csv"
    p.write_text("old")

    def fill(f):
        f.write("half")
        raise OSError(28, "No space left on device")
    with pytest.raises(OSError, match="No space"):
        write_whole(p, fill)
    assert p.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.csv"]


def test_a_dead_writers_temporary_is_removed_a_live_ones_kept(tmp_path):
    p = tmp_path / "metadata.yaml"
    dead = temp_path(p, dead_pid())
    dead.write_text("half")
    live = temp_path(p, os.getppid())          # our parent: alive
    live.write_text("being written")
    other = tmp_path / ".other.yaml.1.tmp"      # another target's: not ours to touch
    other.write_text("x")
    assert remove_stale_temps(p) == [dead]
    assert not dead.exists() and live.exists() and other.exists()
    dead.write_text("half")
    write_whole(p, lambda f: f.write("k: 1\n"))
    assert not dead.exists() and live.exists() and p.read_text() == "k: 1\n"
