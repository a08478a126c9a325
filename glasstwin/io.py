"""Atomic file writes (a reader, or a resumed job, never sees half a file) and the cache of measured tables."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Write through ``write(tmp_path)`` beside ``path``, then rename it into place in one step."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    return atomic_write(path, lambda p: p.write_bytes(data))


def cache_root() -> Path:
    """Where measured tables are kept between runs: ``$GLASSTWIN_CACHE``, default ``~/.cache/glasstwin``."""
    return Path(os.environ.get("GLASSTWIN_CACHE", Path.home() / ".cache" / "glasstwin"))


def load_or_make(path: Path, read: Callable[[str], T], make: Callable[[], T], dump: Callable[[T], str]) -> T:
    """What ``path`` holds (``read`` of its text), or ``make()`` written there the first time.

    Processes that need the same entry at once (sweep workers, parallel tests) take turns on a lock file
    beside it: the first makes it, the others wait and read what it wrote. An entry ``read`` refuses
    (``ValueError``, ``KeyError``: stale or damaged) is made again.
    """

    def cached() -> T | None:
        if not path.exists():
            return None
        try:
            return read(path.read_text(encoding="utf-8"))
        except (ValueError, KeyError):
            return None

    value = cached()
    if value is not None:
        return value
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "a+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            value = cached()  # made by another process while this one waited
            if value is None:
                value = make()
                atomic_write_text(path, dump(value))
            return value
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
