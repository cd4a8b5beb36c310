"""The result table of a study: a CSV, one row per run key, appended and fsynced as runs finish.

Lossless: floats are written with ``repr`` (they read back to the same double); a row is
written whole with one ``write`` and ``fsync``; a torn last line (the process killed inside a
write) is cut off when the table is opened again; a key is written once. No dask here.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from csad_common.atomic import write_whole
from csad_model.config import ConfigError

FIXED_HEAD = ("key", "case", "seed")
FIXED_TAIL = ("status", "wall_s", "worker", "error")


def columns(axis_names, metrics) -> list[str]:
    return [*FIXED_HEAD, *axis_names, *metrics, *FIXED_TAIL]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return json.dumps([float(x) for x in v])
    return str(v)


def parse_cell(s: str):
    """A cell back to a value: '' -> None, true/false, numbers, JSON lists, else the string."""
    if s == "":
        return None
    if s in ("true", "false"):
        return s == "true"
    if s.startswith("["):
        try:
            return json.loads(s)
        except ValueError:
            return s
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


class ResultTable:
    """Open (or create) ``path`` with ``cols``; ``done`` holds the rows already there by key."""

    def __init__(self, path: str | Path, cols: list[str]):
        self.path = Path(path)
        self.cols = list(cols)
        self.done: dict[str, dict] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists() and self.path.stat().st_size > 0:
            self._load()
        else:
            self._write_raw(self._line(self.cols))

    def _line(self, cells) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def _write_raw(self, text: str):
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    def _load(self):
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):
            # a torn last row (killed mid-write): drop it, it will be recomputed
            cut = raw.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
            raw = raw[:cut]
        rows = list(csv.reader(io.StringIO(raw.decode("utf-8"), newline="")))
        if not rows:
            self._write_raw(self._line(self.cols))
            return
        if rows[0] != self.cols:
            raise ConfigError(
                f"{self.path} has the columns {', '.join(rows[0])}; this study has "
                f"{', '.join(self.cols)}: another study wrote it (use another --out)")
        for cells in rows[1:]:
            if len(cells) != len(self.cols):
                continue
            row = dict(zip(self.cols, cells))
            self.done.setdefault(row["key"], row)

    def _cells(self, values: dict) -> list[str]:
        # the traceback as a JSON string: every row is one physical line
        return [json.dumps(values[c]) if c == "error" and values.get(c) else _cell(values.get(c))
                for c in self.cols]

    def append(self, values: dict) -> bool:
        """Write one row (a dict of column -> value); False if its key is already there."""
        key = values["key"]
        if key in self.done:
            return False
        cells = self._cells(values)
        self._write_raw(self._line(cells))
        self.done[key] = dict(zip(self.cols, cells))
        return True

    def append_many(self, rows: list[dict]) -> int:
        """Write several rows with one write and one fsync; returns how many were new."""
        text, n = [], 0
        for values in rows:
            key = values["key"]
            if key in self.done:
                continue
            cells = self._cells(values)
            text.append(self._line(cells))
            self.done[key] = dict(zip(self.cols, cells))
            n += 1
        if text:
            self._write_raw("".join(text))
        return n


    def forget(self, keys) -> int:
        """Drop the rows of ``keys`` (to run them again): the table is rewritten whole into a
        new file that replaces it atomically, so a kill meanwhile leaves the old or the new."""
        keys = set(keys) & set(self.done)
        if not keys:
            return 0
        lines = [self._line(self.cols)]
        for k, row in self.done.items():
            if k not in keys:
                lines.append(self._line([row[c] for c in self.cols]))
        write_whole(self.path, lambda f: f.write("".join(lines)), sync=True, encoding="utf-8",
                    newline="")
        for k in keys:
            del self.done[k]
        return len(keys)


def read_rows(path: str | Path) -> list[dict]:
    """Every row of a result table as parsed values."""
    with open(path, encoding="utf-8", newline="") as f:
        rows = [{k: parse_cell(v) for k, v in r.items()} for r in csv.DictReader(f)]
    for r in rows:
        if isinstance(r.get("error"), str):
            r["error"] = json.loads(r["error"])
    return rows
