"""Append-only JSON-lines event log: one line per isolation event, fsync'd (issue 5).

Each line is a JSON object: the :class:`~redundant_imu_fdi.core.monitor.IsolationEvent`
fields plus ``"type": "isolation"`` and ``"wall_time"`` (s since the epoch), or a reset
record ``{"type": "reset", "stamp", "wall_time"}``. Every append is flushed and
``os.fsync``'d before it returns, so an event that was published is on disk even if
the process is killed right after. A crash can still leave a truncated last line; the
readers skip it (and any other line that does not parse) and count it, and a new
EventLog on that file first ends the partial line so the next event stays readable. Non-finite
floats are written as null (strict JSON).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from enum import Enum
from pathlib import Path
from typing import Any, Mapping


def _clean(v: Any) -> Any:
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, (tuple, list)):
        return [_clean(x) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _clean(x) for k, x in v.items()}
    if hasattr(v, "item") and callable(v.item):  # numpy scalar
        return _clean(v.item())
    return v


class EventLog:
    """Append events to ``path`` (``~`` expanded; parent directories created)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(os.path.expanduser(str(path)))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "a+b")
        if self._file.tell() > 0:  # a crash may have left a partial line: end it
            self._file.seek(-1, os.SEEK_END)
            if self._file.read(1) != b"\n":
                self._file.write(b"\n")

    def _write(self, record: Mapping[str, Any]) -> None:
        self._file.write((json.dumps(_clean(record), allow_nan=False) + "\n").encode())
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, event: Any) -> dict:
        """Write one isolation event (an IsolationEvent or a mapping of its fields)."""
        d = dataclasses.asdict(event) if dataclasses.is_dataclass(event) else dict(event)
        record = {"type": "isolation", **d, "wall_time": time.time()}
        self._write(record)
        return record

    def append_reset(self, stamp: float) -> dict:
        """Write a reset record: the isolations before it no longer persist."""
        record = {"type": "reset", "stamp": float(stamp), "wall_time": time.time()}
        self._write(record)
        return record

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "EventLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | os.PathLike) -> tuple[list[dict], int]:
    """(records, number of skipped lines): every line that parses as a JSON object."""
    p = Path(os.path.expanduser(str(path)))
    if not p.exists():
        return [], 0
    records, skipped = [], 0
    with open(p, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                skipped += 1
                continue
            if isinstance(r, dict):
                records.append(r)
            else:
                skipped += 1
    return records, skipped


def read_events(path: str | os.PathLike) -> list[dict]:
    """All records (isolations and resets) in file order; unparsable lines skipped."""
    return read_log(path)[0]


def isolated_since_reset(path: str | os.PathLike) -> list[dict]:
    """The isolation events after the last reset record (what persist_isolations restores)."""
    records = read_events(path)
    last_reset = max((i for i, r in enumerate(records) if r.get("type") == "reset"), default=-1)
    return [r for r in records[last_reset + 1 :] if r.get("type") == "isolation"]
