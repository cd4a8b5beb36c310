"""rosbag2 bags with MCAP storage, written and read with the ``mcap`` library.

A bag is a directory holding ``metadata.yaml`` (rosbag2 version 9) and ``<name>_0.mcap``,
``<name>_1.mcap``, ... (a new file every ``split_s`` of log time, as rosbag2's
``--max-bag-duration``: the writer's memory holds one file's chunk index, not the run's):
profile ``ros2``, ``ros2msg`` schemas built from the installed message definitions, ``cdr``
messages, channel metadata ``offered_qos_profiles`` (what rosbag2 needs to replay with the right
QoS). The writer flushes a finished chunk every ``flush_period_s``, so a killed writer loses at
most that much; it rewrites metadata.yaml when a topic or a file was added, else at most every
``metadata_period_s`` (1 s: a rewrite took 3.1 ms, 13 % of the recorder's Python thread under
load, at every 0.25 s flush). A killed writer's bag is read record by record as far as it is
readable (its metadata.yaml may be up to that much behind: ``reindex`` makes it true).
The reader streams records, so a truncated file is read as far as it is readable.
"""
from __future__ import annotations

import errno
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import yaml
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Message, MessageIndex,
                          Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap.writer import CompressionType, Writer

from csad_model.timebase import ns_to_s, s_to_ns

from .atomic import remove_stale_temps, temp_path, write_whole
from .msgdefs import definition, type_hash


class BagError(Exception):
    """A bag that cannot be read or written, with the reason."""


_INF = {"sec": 2147483647, "nsec": 4294967295}


def qos_dict(reliability="reliable", durability="volatile", depth=200, history="keep_last"):
    """One offered QoS profile in rosbag2 version-9 form."""
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": dict(_INF), "lifespan": dict(_INF),
            "liveliness": "automatic", "liveliness_lease_duration": dict(_INF),
            "avoid_ros_namespace_conventions": False}


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: list
    count: int = 0


class _Sink:
    """The MCAP writer's output: buffered in memory, written with ``os.write`` on ``flush``.

    Unlike a BufferedWriter it can be dropped after a failed write (disk full) without writing
    again, and ``durable`` is the length of the file that reached the file system.
    """

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.buf = bytearray()
        self.pos = 0
        self.durable = 0

    def write(self, data) -> int:
        self.buf += data
        self.pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self):
        while self.buf:
            n = _os_write(self.fd, self.buf)
            del self.buf[:n]
            self.durable += n

    def close(self, drop: bool = False):
        if self.fd is None:
            return
        try:
            if not drop:
                self.flush()
        finally:
            os.close(self.fd)
            self.fd = None


_os_write = os.write          # the write layer (a test injects ENOSPC here)
RESERVE_NAME = ".csad_disk_reserve"


class BagWriter:
    """Stream messages into a rosbag2/MCAP bag; ``close()`` (or a context manager) finishes it.

    ``split_s``: start a new file after this much log time (``None``: one file). Each file is
    a complete MCAP file with every schema and channel; metadata.yaml lists them all.

    Disk full: the writer keeps ``reserve_bytes`` of disk in a reserve file; when a write fails
    (``OSError``, e.g. ENOSPC) it drops what was not written, frees the reserve, cuts the file
    at its last complete chunk, appends the MCAP summary there, writes a true metadata.yaml and
    raises ``BagError`` with one line. ``self.failed`` then holds that line and further writes
    are refused (``BagError``) without touching the disk.
    """

    def __init__(self, path: str | os.PathLike, *, flush_period_s: float = 0.25,
                 metadata_period_s: float = 1.0,
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 split_s: float | None = 600.0, reserve_bytes: int = 2 * 1024 * 1024):
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            raise BagError(f"bag directory {self.path} exists and is not empty")
        if split_s is not None and not split_s > 0.0:
            raise BagError(f"split_s must be positive or None, got {split_s}")
        self.path.mkdir(parents=True, exist_ok=True)
        self._comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                      "none": CompressionType.NONE}[compression]
        self._chunk_size = chunk_size
        self.split_ns = None if split_s is None else s_to_ns(split_s)
        self.topics: dict[str, _Topic] = {}
        self.files: list[dict] = []          # path, t_min, t_max, count of each file
        self.flush_period_s = flush_period_s
        self._last_flush = time.monotonic()
        self.metadata_period_s = metadata_period_s
        self._meta_at = (-1, -1.0)           # (topics, monotonic time) of the last metadata.yaml
        self._meta_count = -1
        self.t_min: int | None = None
        self.t_max: int | None = None
        self.count = 0
        self.closed = False
        self.failed: str | None = None
        self._sink = None
        self._reserve = None
        try:
            self._reserve = self._make_reserve(int(reserve_bytes))
            self._open_file()
            self._write_metadata()
        except OSError as exc:
            self._fail(exc)

    @property
    def file_name(self) -> str:
        """The file being written."""
        return self.files[-1]["path"]

    def _make_reserve(self, n: int):
        if n <= 0:
            return None
        path = self.path / RESERVE_NAME
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            try:
                os.posix_fallocate(fd, 0, n)
            except OSError as exc:
                if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                    raise
                left = n
                while left:                       # no fallocate: write zeros
                    left -= os.write(fd, bytes(min(left, 1 << 20)))
        except BaseException:
            os.close(fd)
            _remove(path)
            raise
        os.close(fd)
        return path

    def _free_reserve(self):
        if self._reserve is not None:
            try:
                self._reserve.unlink()
            except FileNotFoundError:
                pass
            self._reserve = None

    def _open_file(self):
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self.files.append({"path": name, "t_min": None, "t_max": None, "count": 0})
        self._sink = _Sink(self.path / name)
        self._w = Writer(self._sink, chunk_size=self._chunk_size, compression=self._comp)
        self._w.start(profile="ros2", library="csad-dp")
        self._sink.flush()                   # a new file is never empty
        self._schemas: dict[str, int] = {}
        for t in self.topics.values():
            t.channel_id = self._register(t.name, t.type, t.qos)

    def _finish_file(self):
        self._w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            self._info(), sort_keys=False)})
        self._w.finish()
        self._sink.close()

    def _register(self, name, type_name, qos):
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(
                name=type_name, encoding="ros2msg", data=definition(type_name).encode())
        return self._w.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip()})

    def _check(self):
        if self.failed:
            raise BagError(self.failed)
        if self.closed:
            raise BagError(f"bag {self.path} is closed")

    def add_topic(self, name: str, type_name: str, qos_profiles=None) -> None:
        """Register a topic (``type_name`` as ``pkg/msg/Type``)."""
        self._check()
        if name in self.topics:
            return
        qos = list(qos_profiles) if qos_profiles else [qos_dict()]
        try:
            cid = self._register(name, type_name, qos)
        except OSError as exc:
            self._fail(exc)
        self.topics[name] = _Topic(name, type_name, cid, qos)

    def write(self, topic: str, t_ns: int, cdr: bytes, *, publish_ns: int | None = None):
        self._check()
        tp = self.topics[topic]
        t_ns = int(t_ns)
        try:
            cur = self.files[-1]
            if self.split_ns is not None and cur["t_min"] is not None and \
                    t_ns - cur["t_min"] >= self.split_ns:
                self._finish_file()
                self._open_file()
                self._write_metadata()           # the new file is listed before it holds data
                cur = self.files[-1]
            self._w.add_message(channel_id=tp.channel_id, log_time=t_ns, data=bytes(cdr),
                                publish_time=int(publish_ns if publish_ns is not None
                                                 else t_ns),
                                sequence=tp.count)
        except OSError as exc:
            self._fail(exc)
        tp.count += 1
        self.count += 1
        cur["count"] += 1
        cur["t_min"] = t_ns if cur["t_min"] is None else min(cur["t_min"], t_ns)
        cur["t_max"] = t_ns if cur["t_max"] is None else max(cur["t_max"], t_ns)
        self.t_min = t_ns if self.t_min is None else min(self.t_min, t_ns)
        self.t_max = t_ns if self.t_max is None else max(self.t_max, t_ns)
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self):
        """Finish the chunk in progress and write it out; rewrite metadata.yaml when a topic
        was added since, or when messages were and ``metadata_period_s`` has passed."""
        if self.closed or self.failed:
            return
        try:
            self._w.flush()
            now = self._last_flush = time.monotonic()
            n_topics, t_meta = self._meta_at
            if len(self.topics) != n_topics or (self.count != self._meta_count and
                                                now - t_meta >= self.metadata_period_s):
                self._write_metadata()
        except OSError as exc:
            self._fail(exc)

    def _info(self) -> dict:
        return bag_info(self.files, self.topics.values(), self.count, self.t_min, self.t_max)

    def _write_metadata(self):
        write_metadata(self.path, self._info())
        self._meta_at, self._meta_count = (len(self.topics), time.monotonic()), self.count

    def _fail(self, exc: OSError):
        """A write failed: keep what reached the disk, seal the bag there, raise one line."""
        reason = os.strerror(exc.errno) if exc.errno else str(exc)
        if self._sink is not None:
            try:
                self._sink.close(drop=True)
            except OSError:
                pass
        self._free_reserve()
        _remove(temp_path(self.path / "metadata.yaml"))
        self.closed = True
        try:
            rep = reindex(self.path)
            kept = (f"bag closed with {rep.messages} messages up to the last complete chunk "
                    f"(t = {ns_to_s(rep.t_max - rep.t_min):.2f} s), metadata.yaml true"
                    if rep.messages else "bag closed, no message reached the disk")
        except (BagError, OSError) as exc2:
            kept = ("nothing was recorded" if self.count == 0 else
                    f"the bag could not be sealed ({exc2}); after freeing space run "
                    f"`ros2 run csad_metrics reindex {self.path}`")
        self.failed = f"cannot write bag {self.path}: {reason}; {kept}"
        raise BagError(self.failed) from None

    def close(self):
        if self.closed:
            return
        try:
            self._finish_file()
            self.closed = True
            self._write_metadata()
        except OSError as exc:
            self._fail(exc)
        self._free_reserve()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def bag_info(files, topics, count, t_min, t_max) -> dict:
    """metadata.yaml's ``rosbag2_bagfile_information`` (version 9) of files and topics."""
    start = t_min or 0
    duration = (t_max - t_min) if t_min is not None else 0
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [f["path"] for f in files],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type,
                                "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos,
                                "type_description_hash": _safe_hash(t.type)},
             "message_count": t.count} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f["path"],
                   "starting_time": {"nanoseconds_since_epoch": f["t_min"] or 0},
                   "duration": {"nanoseconds": (f["t_max"] - f["t_min"])
                                if f["t_min"] is not None else 0},
                   "message_count": f["count"]} for f in files],
        "custom_data": None,
        "ros_distro": "jazzy",
    }


def _safe_hash(type_name: str) -> str:
    from .msgtypes import MessageTypeError, split_type
    try:
        split_type(type_name)
        return type_hash(type_name)
    except (MessageTypeError, OSError, ValueError, LookupError):
        return ""


def _remove(path: Path):
    try:
        path.unlink()
    except FileNotFoundError:
        pass


_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)     # libyaml: some 10x faster


def write_metadata(bag: Path, info: dict, *, sync: bool = False):
    """Write metadata.yaml atomically (csad_common.atomic: a temporary file renamed over it;
    removed on failure)."""
    text = yaml.dump({"rosbag2_bagfile_information": info}, Dumper=_DUMPER, sort_keys=False)
    write_whole(Path(bag) / "metadata.yaml", lambda f: f.write(text), sync=sync)


def _remove_metadata_temps(bag: Path):
    """The temporary metadata files of writers that no longer exist (and the name used before
    csad_common.atomic: ``metadata.yaml.tmp``)."""
    remove_stale_temps(Path(bag) / "metadata.yaml")
    _remove(Path(bag) / "metadata.yaml.tmp")


# ---------------------------------------------------------------- repair of a crashed bag

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class FileScan:
    """What one MCAP file holds that can be read, and where its readable part ends."""
    path: Path
    complete: bool = False              # a valid footer and summary: left as it is
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)      # channel id -> messages
    messages: int = 0
    t_min: int | None = None
    t_max: int | None = None
    good_end: int = 0                   # bytes kept (the rest is cut)
    size: int = 0
    chunk_indexes: list = field(default_factory=list)
    metadata_indexes: list = field(default_factory=list)
    pending_index: list = field(default_factory=list)   # MessageIndex records to append
    stop: str | None = None             # why the scan stopped before the end of the file
    sealed: bool = False                # given a summary by seal_file


def _summary_scan(f, scan: FileScan) -> bool:
    """Fill ``scan`` from a valid summary; False if the file has none."""
    from mcap.reader import make_reader
    if scan.size < 2 * len(MAGIC) + 29:
        return False
    f.seek(scan.size - len(MAGIC))
    if f.read(len(MAGIC)) != MAGIC:
        return False
    try:
        f.seek(0)
        summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - any failure: not complete, scan it record by record
        return False
    if summary is None or summary.statistics is None:
        return False
    st = summary.statistics
    scan.complete = True
    scan.schemas = dict(summary.schemas)
    scan.channels = dict(summary.channels)
    scan.counts = dict(st.channel_message_counts)
    scan.messages = st.message_count
    if st.message_count:
        scan.t_min, scan.t_max = st.message_start_time, st.message_end_time
    scan.good_end = scan.size
    return True


_REC_HEAD = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<H4xQ")


def _chunk_records(data: bytes):
    """(offset, opcode, length) of each record of an uncompressed chunk (ValueError if cut)."""
    off, n = 0, len(data)
    out = []
    unpack = _REC_HEAD.unpack_from
    while off < n:
        if off + 9 > n:
            raise ValueError("record header cut")
        op, ln = unpack(data, off)
        if off + 9 + ln > n:
            raise ValueError("record cut")
        out.append((off, op, ln))
        off += 9 + ln
    return out


def scan_file(path: Path) -> FileScan:
    """Read ``path`` record by record up to the end of its last complete, valid record."""
    scan = FileScan(path=Path(path))
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        scan.size = f.tell()
        f.seek(0)
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{path} is not an MCAP file (bad magic bytes)")
        if _summary_scan(f, scan):
            return scan
        f.seek(len(MAGIC))
        pos = len(MAGIC)
        scan.good_end = pos
        header_seen = False
        last_chunk = None            # (ChunkIndex, channel ids with messages, records)
        while True:
            head = f.read(9)
            if len(head) < 9:
                scan.stop = None if not head else "a record header is cut"
                break
            op, ln = struct.unpack("<BQ", head)
            if pos + 9 + ln > scan.size:
                scan.stop = f"a record (opcode {op:#04x}) is cut"
                break
            body = f.read(ln)
            end = pos + 9 + ln
            if not header_seen:
                if op != Opcode.HEADER:
                    scan.stop = "no MCAP header"
                    break
                header_seen = True
            elif op == Opcode.CHUNK:
                try:
                    chunk = Chunk.read(ReadDataStream(BytesIO(body)))
                    stream, n = get_chunk_data_stream(chunk, validate_crc=True)
                    data = stream.read(n) if n else b""
                    recs = _chunk_records(data)
                except Exception as exc:  # noqa: BLE001 - a damaged chunk ends the readable part
                    scan.stop = f"a damaged chunk ({type(exc).__name__})"
                    break
                index = {}
                times = []
                for off, rop, ln_ in recs:
                    if rop == Opcode.MESSAGE:      # channel id (u16), sequence, log time (u64)
                        if ln_ < 22:
                            raise_stop = "a message record too short"
                            break
                        cid, t = _MSG_HEAD.unpack_from(data, off + 9)
                        index.setdefault(cid, []).append((t, off))
                        times.append(t)
                    elif rop in (Opcode.SCHEMA, Opcode.CHANNEL):
                        rs = ReadDataStream(BytesIO(data[off + 9:off + 9 + ln_]))
                        if rop == Opcode.SCHEMA:
                            sch = Schema.read(rs)
                            scan.schemas[sch.id] = sch
                        else:
                            ch = Channel.read(rs)
                            scan.channels[ch.id] = ch
                else:
                    raise_stop = None
                if raise_stop:
                    scan.stop = raise_stop
                    break
                t0, t1 = (min(times), max(times)) if times else (None, None)
                for cid, lst in index.items():
                    scan.counts[cid] = scan.counts.get(cid, 0) + len(lst)
                    scan.messages += len(lst)
                if t0 is not None:
                    scan.t_min = t0 if scan.t_min is None else min(scan.t_min, t0)
                    scan.t_max = t1 if scan.t_max is None else max(scan.t_max, t1)
                ci = ChunkIndex(message_start_time=t0 or 0, message_end_time=t1 or 0,
                                chunk_start_offset=pos, chunk_length=9 + ln,
                                message_index_offsets={}, message_index_length=0,
                                compression=chunk.compression,
                                compressed_size=len(chunk.data),
                                uncompressed_size=chunk.uncompressed_size)
                scan.chunk_indexes.append(ci)
                last_chunk = (ci, index, end)
            elif op == Opcode.MESSAGE_INDEX and last_chunk is not None:
                ci, index, _ = last_chunk
                if ln < 2:
                    scan.stop = "a message index too short"
                    break
                (cid,) = struct.unpack_from("<H", body)          # the index's channel id
                ci.message_index_offsets[cid] = pos
                ci.message_index_length = end - (ci.chunk_start_offset + ci.chunk_length)
            elif op == Opcode.SCHEMA:
                sch = Schema.read(ReadDataStream(BytesIO(body)))
                scan.schemas[sch.id] = sch
            elif op == Opcode.CHANNEL:
                ch = Channel.read(ReadDataStream(BytesIO(body)))
                scan.channels[ch.id] = ch
            elif op == Opcode.MESSAGE:
                m = Message.read(ReadDataStream(BytesIO(body)), ln)
                scan.counts[m.channel_id] = scan.counts.get(m.channel_id, 0) + 1
                scan.messages += 1
                scan.t_min = m.log_time if scan.t_min is None else min(scan.t_min, m.log_time)
                scan.t_max = m.log_time if scan.t_max is None else max(scan.t_max, m.log_time)
            elif op == Opcode.METADATA:
                md = Metadata.read(ReadDataStream(BytesIO(body)))
                if md.name != "rosbag2":        # the rosbag2 record is written anew (indexed)
                    scan.metadata_indexes.append(MetadataIndex(offset=pos, length=9 + ln,
                                                               name=md.name))
            elif op in (Opcode.DATA_END, Opcode.FOOTER, Opcode.CHUNK_INDEX,
                        Opcode.STATISTICS, Opcode.SUMMARY_OFFSET):
                break                            # the summary starts: written anew
            if op not in (Opcode.CHUNK, Opcode.MESSAGE_INDEX, Opcode.HEADER):
                last_chunk = None
            scan.good_end = end
            pos = end
        # the last chunk's message indexes may be missing (killed between chunk and indexes)
        if last_chunk is not None:
            ci, index, _ = last_chunk
            if set(ci.message_index_offsets) != set(index):
                scan.good_end = ci.chunk_start_offset + ci.chunk_length
                ci.message_index_offsets = {}
                ci.message_index_length = 0
                scan.pending_index = [MessageIndex(channel_id=cid, records=lst)
                                      for cid, lst in index.items()]
    return scan


def seal_file(scan: FileScan, rosbag2_info: dict | None = None) -> None:
    """Cut ``scan.path`` at ``scan.good_end`` and append the message indexes still missing,
    the rosbag2 metadata record, DataEnd, the summary and the footer (what the MCAP writer's
    ``finish`` writes), so that seeking readers open it. Nothing is done to a complete file."""
    if scan.complete:
        return
    rb = RecordBuilder()
    pos = scan.good_end
    ci = scan.chunk_indexes[-1] if scan.pending_index else None
    for mi in scan.pending_index:
        ci.message_index_offsets[mi.channel_id] = pos + rb.count
        mi.write(rb)
    if ci is not None:
        ci.message_index_length = rb.count
    meta_idx = list(scan.metadata_indexes)
    if rosbag2_info is not None:
        start = pos + rb.count
        Metadata(name="rosbag2", metadata={"serialized_metadata": yaml.safe_dump(
            rosbag2_info, sort_keys=False)}).write(rb)
        meta_idx.append(MetadataIndex(offset=start, length=pos + rb.count - start,
                                      name="rosbag2"))
    DataEnd(0).write(rb)
    data_part = rb.end()
    summary_start = pos + len(data_part)
    sb = RecordBuilder()
    offsets = []

    def group(opcode, records):
        g0 = sb.count
        for r in records:
            r.write(sb)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + g0,
                                     group_length=sb.count - g0))

    group(Opcode.SCHEMA, [scan.schemas[k] for k in sorted(scan.schemas)])
    group(Opcode.CHANNEL, [scan.channels[k] for k in sorted(scan.channels)])
    group(Opcode.STATISTICS, [Statistics(
        attachment_count=0, channel_count=len(scan.channels),
        channel_message_counts=dict(scan.counts), chunk_count=len(scan.chunk_indexes),
        message_count=scan.messages, message_end_time=scan.t_max or 0,
        message_start_time=scan.t_min or 0, metadata_count=len(meta_idx),
        schema_count=len(scan.schemas))])
    group(Opcode.CHUNK_INDEX, scan.chunk_indexes)
    group(Opcode.METADATA_INDEX, meta_idx)
    summary_offset_start = summary_start + sb.count
    for o in offsets:
        o.write(sb)
    summary = sb.end()
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                 summary_offset_start), crc)
    fb = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
           summary_crc=crc).write(fb)
    tail = data_part + summary + fb.end() + MAGIC
    with open(scan.path, "r+b") as f:
        f.truncate(scan.good_end)
        f.seek(scan.good_end)
        try:
            f.write(tail)
            f.flush()
            os.fsync(f.fileno())
        except OSError:
            f.truncate(scan.good_end)        # as it was before (less the cut tail)
            raise
    scan.size = scan.good_end + len(tail)
    scan.complete = True


@dataclass
class ReindexReport:
    """What ``reindex`` found and did."""
    bag: Path
    files: list                         # FileScan of each file kept
    skipped: list                       # (file name, reason) of files left out
    messages: int = 0
    t_min: int | None = None
    t_max: int | None = None
    cut_bytes: int = 0

    def line(self) -> str:
        n = len(self.files)
        span = ns_to_s(self.t_max - self.t_min) if self.t_min is not None else 0.0
        parts = [f"{self.bag}: {self.messages} messages, {span:.2f} s in {n} file(s)"]
        sealed = [s for s in self.files if s.sealed]
        if sealed:
            parts.append(f"reindexed {len(sealed)} ({self.cut_bytes} bytes of an incomplete "
                         "record cut)" if self.cut_bytes else f"reindexed {len(sealed)}")
        else:
            parts.append("already complete")
        if self.skipped:
            parts.append("left out " + ", ".join(f"{a} ({b})" for a, b in self.skipped))
        return "; ".join(parts)


def _topic_of(channels: dict, schemas: dict, cid: int):
    ch = channels[cid]
    sch = schemas.get(ch.schema_id)
    try:
        qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "")) or []
        if not isinstance(qos, list):
            qos = []
    except yaml.YAMLError:
        qos = []
    return ch.topic, (sch.name if sch else ""), qos


def reindex(path: str | os.PathLike) -> ReindexReport:
    """Make a bag whose writer died (SIGKILL, power cut, disk full) whole again, in place.

    Each MCAP file without a valid summary is cut after its last complete, valid record (a
    chunk whose CRC checks) and given the summary, index and footer the writer would have
    written; metadata.yaml is rewritten with the counts the files really hold. Files already
    complete are not changed. Raises BagError (one line) for what is not a bag.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f"bag {bag} is not a directory" if bag.exists()
                       else f"bag {bag} does not exist")
    names = []
    old = None
    meta = bag / "metadata.yaml"
    if meta.is_file():
        try:
            info = old = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            if info.get("storage_identifier") not in (None, "mcap"):
                raise BagError(f"bag {bag} uses storage '{info.get('storage_identifier')}'; "
                               "only mcap is supported")
            names = [str(n) for n in info.get("relative_file_paths") or []]
        except (yaml.YAMLError, KeyError, TypeError, AttributeError):
            names = []                    # a damaged metadata.yaml is rebuilt from the files
    listed = set(names)
    names += [p.name for p in sorted(bag.glob("*.mcap"), key=lambda f: (len(f.name), f.name))
              if p.name not in listed]
    scans, skipped = [], []
    for name in names:
        p = bag / name
        if Path(name).name != name or not p.is_file():
            skipped.append((name, "missing"))
            continue
        try:
            scans.append(scan_file(p))
        except BagError:
            skipped.append((name, "not an MCAP file"))
        except OSError as exc:
            skipped.append((name, os.strerror(exc.errno) if exc.errno else str(exc)))
    if not scans:
        raise BagError(f"bag {bag} holds no readable MCAP file")
    topics: dict[str, _Topic] = {}
    files = []
    rep = ReindexReport(bag=bag, files=scans, skipped=skipped)
    for s in scans:
        for cid in sorted(s.channels):
            name, type_name, qos = _topic_of(s.channels, s.schemas, cid)
            t = topics.setdefault(name, _Topic(name, type_name, 0, qos or [qos_dict()]))
            t.count += s.counts.get(cid, 0)
        files.append({"path": s.path.name, "t_min": s.t_min, "t_max": s.t_max,
                      "count": s.messages})
        rep.messages += s.messages
        if s.t_min is not None:
            rep.t_min = s.t_min if rep.t_min is None else min(rep.t_min, s.t_min)
            rep.t_max = s.t_max if rep.t_max is None else max(rep.t_max, s.t_max)
    info = bag_info(files, topics.values(), rep.messages, rep.t_min, rep.t_max)
    for s in scans:
        if not s.complete:
            rep.cut_bytes += s.size - s.good_end
            seal_file(s, info)
            s.sealed = True
    if not _agrees(old, info):           # a metadata.yaml that is right is left as it is
        write_metadata(bag, info, sync=True)
    _remove_metadata_temps(bag)
    _remove(bag / RESERVE_NAME)
    return rep


def _agrees(old, new) -> bool:
    """True if metadata.yaml ``old`` lists the same files and counts as ``new``."""
    try:
        return (old["relative_file_paths"] == new["relative_file_paths"]
                and old["message_count"] == new["message_count"]
                and [f["message_count"] for f in old["files"]]
                == [f["message_count"] for f in new["files"]]
                and {t["topic_metadata"]["name"]: t["message_count"]
                     for t in old["topics_with_message_count"]}
                == {t["topic_metadata"]["name"]: t["message_count"]
                    for t in new["topics_with_message_count"]})
    except (TypeError, KeyError, AttributeError):
        return False


@dataclass
class BagMessage:
    topic: str
    type: str
    t_ns: int
    data: bytes


def bag_files(path: str | os.PathLike) -> list[Path]:
    """The MCAP files of a bag directory in order (or the file itself)."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.exists():
        raise BagError(f"bag {p} does not exist")
    meta = p / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            files = info.get("relative_file_paths") or []
            if info.get("storage_identifier") not in (None, "mcap"):
                raise BagError(f"bag {p} uses storage '{info.get('storage_identifier')}'; "
                               "only mcap is supported")
            if files:
                return [p / f for f in files]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"bag {p}: metadata.yaml is not valid ({exc})") from None
    found = sorted(p.glob("*.mcap"), key=lambda f: (len(f.name), f.name))
    if not found:
        raise BagError(f"bag {p} holds no .mcap file")
    return found


def bag_file(path: str | os.PathLike) -> Path:
    """The first MCAP file of a bag directory (or the file itself)."""
    return bag_files(path)[0]


class BagReader:
    """Read a bag's messages in file order, file after file; a truncated or corrupt file is
    read as far as it can be, and ``self.error`` then says where it stopped."""

    def __init__(self, path: str | os.PathLike):
        self.files = bag_files(path)
        self.file = self.files[0]
        self.error: str | None = None
        self.count = 0

    def topics(self) -> dict[str, str]:
        """topic -> type of the channels seen while reading the whole bag."""
        out = {}
        for m in self.messages():
            out.setdefault(m.topic, m.type)
        return out

    def messages(self, topics=None):
        self.error = None
        self.count = 0
        for path in self.files:
            yield from self._file_messages(path, topics)
            if self.error:
                return

    def _file_messages(self, path: Path, topics):
        try:
            f = open(path, "rb")
        except OSError as exc:
            raise BagError(f"cannot open {path}: {exc}") from None
        with f:
            head = f.read(8)
            if head != b"\x89MCAP0\r\n":
                raise BagError(f"{path} is not an MCAP file (bad magic bytes)")
            f.seek(0)
            # stream the records in file order (a truncated file yields what precedes the cut)
            schemas, channels = {}, {}
            try:
                for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        ch = channels.get(rec.channel_id)
                        if ch is None or (topics is not None and ch.topic not in topics):
                            continue
                        sch = schemas.get(ch.schema_id)
                        self.count += 1
                        yield BagMessage(ch.topic, sch.name if sch else "", rec.log_time,
                                         rec.data)
            except (McapError, EOFError, ValueError, OSError, Exception) as exc:  # noqa: BLE001
                why = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
                self.error = (f"{path.name} is truncated or corrupt after {self.count} "
                              f"messages ({why[:120]}), e.g. a recorder killed before it "
                              f"closed the bag; `ros2 run csad_metrics reindex "
                              f"{path.parent}` makes it whole")
