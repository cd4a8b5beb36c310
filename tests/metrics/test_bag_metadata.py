"""The bag writer rewrites metadata.yaml when a topic was added, else at most every
metadata_period_s (issue 15: the rewrite at every 0.25 s flush took 13 % of the recorder's
Python thread under load); every flush still writes its chunk (what a SIGKILL keeps:
tests/metrics/test_bags.py, test_reindex.py), and close writes a true metadata.yaml."""
import pytest
import yaml

from csad_common import bag as bagmod
from csad_common.bag import BagReader, BagWriter

pytestmark = pytest.mark.core


def _meta(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_metadata_is_rewritten_on_a_new_topic_and_at_most_every_period(tmp_path, monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(bagmod.time, "monotonic", lambda: clock[0])
    writes = []
    real = bagmod.write_metadata
    monkeypatch.setattr(bagmod, "write_metadata",
                        lambda path, info: (writes.append(info["message_count"]),
                                            real(path, info)))
    bag = tmp_path / "b"
    w = BagWriter(bag, flush_period_s=1e9, split_s=None)
    assert writes == [0]                                  # the empty bag is listed at once
    w.add_topic("/a", "std_msgs/msg/String")
    w.flush()                                             # a new topic: at once
    assert len(writes) == 2
    n = 0
    for k in range(8):                                    # 8 flushes 0.25 s apart
        clock[0] += 0.25
        w.write("/a", k, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00")
        n += 1
        w.flush()
        on_disk = sum(1 for _ in BagReader(bag).messages())
        assert on_disk == n                               # every flush: its chunk on disk
    # 2 s of flushes: metadata twice (each at 1 s since the last), not 8 times
    assert writes[2:] == [4, 8]
    clock[0] += 5.0
    w.flush()                                             # nothing new: no rewrite
    assert len(writes) == 4
    w.add_topic("/b", "std_msgs/msg/String")
    w.flush()
    assert len(writes) == 5 and {t["topic_metadata"]["name"] for t in
                                 _meta(bag)["topics_with_message_count"]} == {"/a", "/b"}
    w.write("/a", 9, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00")
    w.close()                                             # close: true counts
    assert _meta(bag)["message_count"] == 9
