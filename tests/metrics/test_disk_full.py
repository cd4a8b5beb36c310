"""Item 10: disk full while recording. One clear line (no chained traceback), the bag closed
and readable up to its last complete chunk by rosbags and mcap's make_reader, metadata.yaml
true, no stale temporary metadata file. Injected ENOSPC at the write layer, and for real on a small
tmpfs mounted for the test (root only)."""
import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import csad_common.bag as bagmod
from csad_common.bag import RESERVE_NAME, BagError, BagReader, BagWriter


def _meta(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def _check_bag(bag, written):
    """The bag reads whole with every reader, metadata.yaml agrees, and its messages are the
    first ones written, in order. Returns how many there are."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    assert not list(bag.glob("*.tmp")) and not list(bag.glob(".*.tmp"))
    assert not (bag / RESERVE_NAME).exists()
    meta = _meta(bag)
    r = BagReader(bag)
    got = [m.data for m in r.messages()]
    assert r.error is None
    assert got == written[:len(got)]
    n = len(got)
    assert meta["message_count"] == n
    assert sum(t["message_count"] for t in meta["topics_with_message_count"]) == n
    assert sum(f["message_count"] for f in meta["files"]) == n
    k = 0
    for name in meta["relative_file_paths"]:
        with open(bag / name, "rb") as f:
            reader = make_reader(f)
            assert reader.get_summary() is not None
            k += sum(1 for _ in reader.iter_messages())
    assert k == n
    with AnyReader([bag]) as ar:
        assert sum(1 for _ in ar.messages()) == n
    return n


def _payload(k, size):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    return serialize_message(String(data=f"{k:08d}" + os.urandom(size // 2).hex()))


@pytest.mark.ros
@pytest.mark.parametrize("budget", [3000, 40_000, 77_777, 150_001])
def test_injected_enospc(tmp_path, monkeypatch, budget):
    """The write layer fails with ENOSPC after ``budget`` bytes (the last write partly done)."""
    left = {"n": budget}

    def write(fd, data):
        if left["n"] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = min(len(data), left["n"])
        left["n"] -= n
        return os.write(fd, bytes(data[:n]))

    monkeypatch.setattr(bagmod, "_os_write", write)
    bag = tmp_path / "full"
    written, durable = [], 0
    with pytest.raises(BagError) as exc:
        w = BagWriter(bag, chunk_size=4096, flush_period_s=1e9, split_s=None)
        w.add_topic("/t", "std_msgs/msg/String")
        for k in range(100000):
            data = _payload(k, 300)
            w.write("/t", k * 1_000_000, data)
            written.append(data)
            if k % 20 == 19:
                w.flush()
                durable = len(written)
    msg = str(exc.value)
    assert "\n" not in msg and "No space left on device" in msg and "metadata.yaml true" \
        in msg or "no message reached the disk" in msg
    assert exc.value.__cause__ is None and exc.value.__suppress_context__
    n = _check_bag(bag, written)
    assert n >= durable                     # all that was flushed before the failure
    if written:
        with pytest.raises(BagError, match="No space left"):
            w.write("/t", 0, written[0])    # refused, the bag stays as it is
        w.close()
        assert _check_bag(bag, written) == n


def _root_tmpfs(path: Path, size: str):
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        if os.environ.get("CI"):            # CI runs as root: a skip there would hide the test
            pytest.fail(f"cannot mount a tmpfs as root in CI: {r.stderr.strip()}")
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")


def _umount(path: Path):
    r = subprocess.run(["umount", str(path)], capture_output=True, text=True)
    if r.returncode != 0:                   # busy: detach lazily, never mask the test's error
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


@pytest.mark.system
def test_disk_full_for_real_writer(tmp_path):
    """A 3 MiB tmpfs filled by the writer (incompressible data, split files)."""
    mnt = tmp_path / "mnt"
    _root_tmpfs(mnt, "3m")
    try:
        bag = mnt / "bag"
        written = []
        with pytest.raises(BagError) as exc:
            w = BagWriter(bag, chunk_size=16384, flush_period_s=1e9, split_s=0.2)
            w.add_topic("/t", "std_msgs/msg/String")
            for k in range(100000):
                data = _payload(k, 1000)
                w.write("/t", k * 1_000_000, data)
                written.append(data)
                if k % 30 == 29:
                    w.flush()
        msg = str(exc.value)
        assert "\n" not in msg and "No space left on device" in msg, msg
        assert "metadata.yaml true" in msg, msg
        assert exc.value.__cause__ is None and exc.value.__suppress_context__
        n = _check_bag(bag, written)
        assert n > 0.9 * 1024 * 1024 / 1000          # most of the 1 MiB left after the reserve
        assert len(_meta(bag)["relative_file_paths"]) > 1
    finally:
        _umount(mnt)


_PUBLISHER = """
import os, sys, time, rclpy
from std_msgs.msg import String
from csad_common.qos import DATA
rclpy.init()
n = rclpy.create_node('filler')
p = n.create_publisher(String, '/fill', DATA)
t_wait = time.monotonic()
while p.get_subscription_count() < 1 and time.monotonic() - t_wait < 30:
    rclpy.spin_once(n, timeout_sec=0.05)
time.sleep(0.3)
t0 = time.monotonic(); k = 0
while time.monotonic() - t0 < 30:
    p.publish(String(data=f"{k:08d}" + os.urandom(1000).hex()))
    k += 1
    time.sleep(0.002)
"""


@pytest.mark.system
def test_disk_full_for_real_recorder(tmp_path):
    """The recorder on a 4 MiB tmpfs fed 1 MB/s of incompressible data: it says so in one
    line, exits 1, and leaves a whole bag."""
    mnt = tmp_path / "mnt"
    _root_tmpfs(mnt, "4m")
    rec = pub = None
    try:
        bag = mnt / "bag"
        # only the filler's topic: nothing else on the domain (a latched message another test
        # left) can reach the bag
        rec = subprocess.Popen(["ros2", "run", "csad_metrics", "record", "-o", str(bag),
                                "--topics", "/fill"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
        pub = subprocess.Popen([sys.executable, "-c", _PUBLISHER])
        out, err = rec.communicate(timeout=60)     # it ends by itself once the disk is full
        assert rec.returncode == 1, err
        lines = [ln for ln in (out + err).splitlines() if "No space left" in ln]
        assert len(lines) == 1, err
        assert "Traceback" not in err and "metadata.yaml true" in lines[0], err
        from rclpy.serialization import deserialize_message
        from std_msgs.msg import String
        msgs = [deserialize_message(m.data, String).data for m in BagReader(bag).messages()]
        ks = [int(s[:8]) for s in msgs]
        assert ks == list(range(ks[0], ks[0] + len(ks))) and len(ks) > 500
        _check_bag(bag, [m.data for m in BagReader(bag).messages()])
    finally:
        if pub is not None:
            pub.kill()
            pub.wait()
        if rec is not None and rec.poll() is None:
            os.killpg(rec.pid, signal.SIGKILL)
            rec.wait()
        _umount(mnt)
