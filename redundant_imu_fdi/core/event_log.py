"""
Append-only JSON-lines event log: one line per isolation event, fsync'd.

Each line is a JSON object: the :class:`~redundant_imu_fdi.core.monitor.IsolationEvent`
fields plus ``"type": "isolation"`` and ``"wall_time"`` (s since the epoch), or a reset
record ``{"type": "reset", "stamp", "wall_time"}``. What an append guarantees when it returns:

- always: the line is in the operating system's file (one unbuffered ``os.write``), so an event
  published after it is in the log even if this process is killed right after;
- ``background_sync`` False (default): it is also ``os.fsync``'d: on disk, through a power loss;
- ``background_sync`` True (the node): the fsync runs on the log's own thread, at once, off the
  caller's path (an fsync costs 0.2-5 ms here, more on a busy disk: the node's isolation event
  must not wait for it); a power loss in that window can lose the line. :meth:`wait_synced`
  waits for it, and a failed fsync is counted (:meth:`take_sync_failures`), never silent.

A crash can still leave a truncated last line; the
readers skip it (and any other line that does not parse) and count it, and a new
EventLog on that file first ends the partial line so the next event stays readable. Non-finite
floats are written as null (strict JSON).

A write that fails (a full disk, a file made immutable or read-only) raises OSError to
the caller, which must report it (fdi_node: diagnostics ERROR); a line it left
half-written is ended before the next record. :meth:`EventLog.problem` tells, without
writing, whether the next append can be expected to fail (file gone or replaced, not
writable, read-only file system, disk full), so the loss is reported before an event.
"""
from __future__ import annotations

import dataclasses
from enum import Enum
import json
import math
import os
from pathlib import Path
import threading
import time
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
    if hasattr(v, 'item') and callable(v.item):  # numpy scalar
        return _clean(v.item())
    return v


#: problem() reports a disk with less free space than this as full, bytes.
MIN_FREE_BYTES = 64 * 1024


class EventLog:
    """Append events to ``path`` (``~`` expanded; parent directories created)."""

    def __init__(self, path: str | os.PathLike, background_sync: bool = False) -> None:
        self.path = Path(os.path.expanduser(str(path)))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # unbuffered, O_APPEND: a failed write leaves nothing in a buffer to be written
        # later behind a newer record
        self._fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        self._torn = True  # a crash may have left a partial line: end it before writing
        self.background_sync = bool(background_sync)
        self._cond = threading.Condition()
        self._written = 0  # records written (in the OS's file)
        self._synced = 0  # ... of them fsync'd or failed to be
        self._sync_failed = 0  # records whose fsync failed, not yet taken
        self._sync_error = ''
        self._syncer: threading.Thread | None = None
        if self.background_sync:
            self._syncer = threading.Thread(target=self._sync_loop, name='event_log_fsync',
                                            daemon=True)
            self._syncer.start()

    def _sync_loop(self) -> None:
        """Fsync each batch of written records at once (the log's thread; the GIL released)."""
        cond = self._cond
        while True:
            with cond:
                while self._synced == self._written and self._fd >= 0:
                    cond.wait()
                if self._synced == self._written:
                    return  # closed, nothing left
                upto, fd = self._written, self._fd
            error = ''
            try:
                os.fsync(fd)
            except OSError as e:
                error = e.strerror or str(e)
            with cond:
                if error:
                    self._sync_failed += upto - self._synced
                    self._sync_error = error
                self._synced = upto
                cond.notify_all()

    def _end_partial_line(self) -> None:
        size = os.fstat(self._fd).st_size
        if size > 0 and os.pread(self._fd, 1, size - 1) != b'\n':
            self._write_all(b'\n')

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]

    def _write(self, record: Mapping[str, Any], wake: bool = True) -> None:
        line = (json.dumps(_clean(record), allow_nan=False) + '\n').encode()
        try:
            if self._torn:
                self._end_partial_line()
            self._write_all(line)
            if not self.background_sync:
                os.fsync(self._fd)
        except OSError:
            self._torn = True
            raise
        self._torn = False
        with self._cond:
            self._written += 1
            if not self.background_sync:
                self._synced = self._written
            elif wake:
                self._cond.notify_all()

    def sync_now(self) -> None:
        """
        Wake the log's thread for the records written with ``wake=False`` (background_sync).

        The caller's next step then no longer waits on it: a woken thread takes the GIL from
        the caller to reach its fsync, and on a busy machine it can lose its CPU holding it.
        """
        if self.background_sync:
            with self._cond:
                self._cond.notify_all()

    def wait_synced(self, timeout: float | None = None) -> bool:
        """Wait until every record written so far is fsync'd (or failed); False on timeout."""
        with self._cond:
            self._cond.notify_all()  # records written without waking the log's thread
            return self._cond.wait_for(lambda: self._synced >= self._written, timeout)

    def take_sync_failures(self) -> tuple[int, str]:
        """Return (records whose background fsync failed since the last call, the last error)."""
        with self._cond:
            n, self._sync_failed = self._sync_failed, 0
            return n, self._sync_error

    def problem(self) -> str:
        """Why the next append would fail ("" when none is known); no write is made."""
        try:
            st, own = os.stat(self.path), os.fstat(self._fd)
        except FileNotFoundError:
            return f'{self.path} was removed (events go to a deleted file)'
        except OSError as e:
            return f'{self.path}: {e.strerror}'
        if (st.st_dev, st.st_ino) != (own.st_dev, own.st_ino):
            return f'{self.path} was replaced (events go to the old file)'
        if not os.access(self.path, os.W_OK):
            return f'{self.path} is not writable (permissions or immutable)'
        try:
            fs = os.fstatvfs(self._fd)
        except OSError:
            return ''
        if fs.f_flag & os.ST_RDONLY:
            return f'{self.path} is on a read-only file system'
        free = fs.f_bavail * fs.f_frsize
        if fs.f_blocks and free < MIN_FREE_BYTES:
            return f'disk full ({free} bytes free for {self.path})'
        return ''

    def append(self, event: Any, wake: bool = True) -> dict:
        """
        Write one isolation event (an IsolationEvent or a mapping of its fields).

        Its fields are read one level deep (they are scalars, enums and tuples of names):
        dataclasses.asdict's deep copy was a third of an append, on the path to the publish.
        ``wake`` False (background_sync): the fsync waits for :meth:`sync_now` (the node
        publishes the event first; the record is in the file either way).
        """
        d = ({f.name: getattr(event, f.name) for f in dataclasses.fields(event)}
             if dataclasses.is_dataclass(event) else dict(event))
        record = {'type': 'isolation', **d, 'wall_time': time.time()}
        self._write(record, wake)
        return record

    def append_reset(self, stamp: float) -> dict:
        """Write a reset record: the isolations before it no longer persist."""
        record = {'type': 'reset', 'stamp': float(stamp), 'wall_time': time.time()}
        self._write(record)
        return record

    def close(self) -> None:
        """Close the file, after the fsync of every record written (background_sync)."""
        if self._fd < 0:
            return
        if self._syncer is not None:
            self.wait_synced(10.0)
        with self._cond:
            fd, self._fd = self._fd, -1
            self._cond.notify_all()
        if self._syncer is not None:
            self._syncer.join(10.0)
        os.close(fd)

    def __enter__(self) -> 'EventLog':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | os.PathLike) -> tuple[list[dict], int]:
    """(record, number of skipped lines): every line that parses as a JSON object."""
    p = Path(os.path.expanduser(str(path)))
    if not p.is_file():  # none yet, or a device (/dev/full reads zeros without end)
        return [], 0
    records, skipped = [], 0
    with open(p, encoding='utf-8', errors='replace') as f:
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
    """Return the isolations after the last reset record (what persist_isolations restores)."""
    records = read_events(path)
    last_reset = max((i for i, r in enumerate(records) if r.get('type') == 'reset'), default=-1)
    return [r for r in records[last_reset + 1:] if r.get('type') == 'isolation']
