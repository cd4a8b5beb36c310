"""rosbag2 bags with MCAP storage, written and read with the ``mcap`` library.

A bag is a directory holding ``metadata.yaml`` (rosbag2 version 9) and ``<name>_0.mcap``,
``<name>_1.mcap``, ... (a new file every ``split_s`` of log time, as rosbag2's
``--max-bag-duration``: the writer's memory holds one file's chunk index, not the run's):
profile ``ros2``, ``ros2msg`` schemas built from the installed message definitions, ``cdr``
messages, channel metadata ``offered_qos_profiles`` (what rosbag2 needs to replay with the right
QoS). The writer flushes a finished chunk every ``flush_period_s`` and rewrites metadata.yaml, so a
killed writer loses at most that much and leaves a bag the mcap library and rosbags can read.
The reader streams records, so a truncated file is read as far as it is readable.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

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


class BagWriter:
    """Stream messages into a rosbag2/MCAP bag; ``close()`` (or a context manager) finishes it.

    ``split_s``: start a new file after this much log time (``None``: one file). Each file is
    a complete MCAP file with every schema and channel; metadata.yaml lists them all.
    """

    def __init__(self, path: str | os.PathLike, *, flush_period_s: float = 0.25,
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 split_s: float | None = 600.0):
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            raise BagError(f"bag directory {self.path} exists and is not empty")
        if split_s is not None and not split_s > 0.0:
            raise BagError(f"split_s must be positive or None, got {split_s}")
        self.path.mkdir(parents=True, exist_ok=True)
        self._comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                      "none": CompressionType.NONE}[compression]
        self._chunk_size = chunk_size
        self.split_ns = None if split_s is None else int(split_s * 1e9)
        self.topics: dict[str, _Topic] = {}
        self.files: list[dict] = []          # path, t_min, t_max, count of each file
        self.flush_period_s = flush_period_s
        self._last_flush = time.monotonic()
        self.t_min: int | None = None
        self.t_max: int | None = None
        self.count = 0
        self.closed = False
        self._open_file()
        self._write_metadata()

    @property
    def file_name(self) -> str:
        """The file being written."""
        return self.files[-1]["path"]

    def _open_file(self):
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._f = open(self.path / name, "wb")
        self._w = Writer(self._f, chunk_size=self._chunk_size, compression=self._comp)
        self._w.start(profile="ros2", library="csad-dp")
        self._schemas: dict[str, int] = {}
        self.files.append({"path": name, "t_min": None, "t_max": None, "count": 0})
        for t in self.topics.values():
            t.channel_id = self._register(t.name, t.type, t.qos)

    def _finish_file(self):
        self._w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
            self._info(), sort_keys=False)})
        self._w.finish()
        self._f.close()

    def _register(self, name, type_name, qos):
        if type_name not in self._schemas:
            self._schemas[type_name] = self._w.register_schema(
                name=type_name, encoding="ros2msg", data=definition(type_name).encode())
        return self._w.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": yaml.safe_dump(qos, sort_keys=False).strip()})

    def add_topic(self, name: str, type_name: str, qos_profiles=None) -> None:
        """Register a topic (``type_name`` as ``pkg/msg/Type``)."""
        if name in self.topics:
            return
        qos = list(qos_profiles) if qos_profiles else [qos_dict()]
        self.topics[name] = _Topic(name, type_name, self._register(name, type_name, qos), qos)

    def write(self, topic: str, t_ns: int, cdr: bytes, *, publish_ns: int | None = None):
        tp = self.topics[topic]
        t_ns = int(t_ns)
        cur = self.files[-1]
        if self.split_ns is not None and cur["t_min"] is not None and \
                t_ns - cur["t_min"] >= self.split_ns:
            self._finish_file()
            self._open_file()
            self._write_metadata()           # the new file is listed before it holds data
            cur = self.files[-1]
        self._w.add_message(channel_id=tp.channel_id, log_time=t_ns, data=bytes(cdr),
                            publish_time=int(publish_ns if publish_ns is not None else t_ns),
                            sequence=tp.count)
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
        """Finish the chunk in progress, write it out, and rewrite metadata.yaml."""
        if self.closed:
            return
        self._w.flush()
        self._f.flush()
        self._last_flush = time.monotonic()
        self._write_metadata()

    def _info(self) -> dict:
        start = self.t_min or 0
        duration = (self.t_max - self.t_min) if self.t_min is not None else 0
        return {
            "version": 9,
            "storage_identifier": "mcap",
            "relative_file_paths": [f["path"] for f in self.files],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": type_hash(t.type)},
                 "message_count": t.count} for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "files": [{"path": f["path"],
                       "starting_time": {"nanoseconds_since_epoch": f["t_min"] or 0},
                       "duration": {"nanoseconds": (f["t_max"] - f["t_min"])
                                    if f["t_min"] is not None else 0},
                       "message_count": f["count"]} for f in self.files],
            "custom_data": None,
            "ros_distro": "jazzy",
        }

    def _write_metadata(self):
        info = self._info()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        os.replace(tmp, self.path / "metadata.yaml")

    def close(self):
        if self.closed:
            return
        self._finish_file()
        self.closed = True
        self._write_metadata()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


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
                self.error = (f"{path.name} is truncated or corrupt after {self.count} "
                              f"messages ({type(exc).__name__}: {exc})")
