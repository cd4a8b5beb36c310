"""A file written whole or not at all (pure: no rclpy).

:func:`write_whole` writes into a temporary file beside the target
(``.<name>.<pid>.tmp``: the same directory, so the rename stays on one file system) and renames
it over the target (``os.replace``, atomic on POSIX): a reader sees the old file or the new
one, never half of one. On an exception the temporary file is removed; a process killed
mid-write (SIGKILL) cannot remove it, so every write first removes the temporary files of
the same target left by processes that no longer exist.

Used for a run's ``metrics.csv`` and ``summary.json`` (``summary.json`` there means the run is
complete), a bag's ``metadata.yaml`` and a study's result table.
"""
from __future__ import annotations

import os
from pathlib import Path


def temp_path(path: Path, pid: int | None = None) -> Path:
    """The temporary file of ``path`` written by process ``pid`` (default: this one)."""
    return path.with_name(f".{path.name}.{os.getpid() if pid is None else int(pid)}.tmp")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:            # another user's process: alive
        return True
    return True


def remove_stale_temps(path: Path) -> list[Path]:
    """Remove the temporary files of ``path`` whose writer no longer exists; the removed."""
    path = Path(path)
    removed = []
    prefix, suffix = f".{path.name}.", ".tmp"
    try:
        names = os.listdir(path.parent)
    except FileNotFoundError:
        return removed
    for name in names:
        if not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        pid = name[len(prefix):-len(suffix)]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        try:
            (path.parent / name).unlink()
            removed.append(path.parent / name)
        except FileNotFoundError:
            pass
    return removed


def write_whole(path, fill, *, sync: bool = False, encoding: str | None = None,
                newline: str | None = None) -> Path:
    """Write ``path`` through ``fill(file)`` (a text file opened with ``encoding`` and
    ``newline``) into its temporary file, then rename that over ``path``; ``sync``: fsync the
    data before the rename (a power cut then leaves the old file or the new one too). On any
    exception nothing of this write is left and the exception goes on. Returns ``path``."""
    path = Path(path)
    remove_stale_temps(path)
    tmp = temp_path(path)
    try:
        with open(tmp, "w", encoding=encoding, newline=newline) as f:
            fill(f)
            f.flush()
            if sync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


__all__ = ["remove_stale_temps", "temp_path", "write_whole"]
