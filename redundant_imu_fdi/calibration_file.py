"""
The stored calibration.

One YAML file per sensor set, written at the end of every calibration and read at configure, so
that a vehicle booting at rest monitors from its first sample. The node and ``replay`` share this
module (no ROS import).

File (a YAML mapping): ``format`` (1), ``written_at`` (UTC, ISO 8601) and
``written_unix`` (s) of the wall clock at the write, ``stamp`` (data time, s, of the epoch
that ended the calibration), ``sample_rate`` (Hz), then ``Monitor.calibration_state()``:
``digest`` (hash of the sensor names and axes), ``names``, ``noise_estimate`` and
``noise_std`` (rad/s), the KF state ``x``, ``b`` and covariance ``P``, ``motion`` (the
variance model's coefficients and their normal equations); with accelerometers
(``FdiPipeline.calibration_state()``) the same for them under ``accel``, with
their ``positions``. ``load_into`` takes a Monitor or an FdiPipeline (gyros' names and
axes checked here, the accelerometers' part by the pipeline); a file without ``accel``
is a gyros-only calibration, as before.

Write: a temporary file in the same directory, flushed and fsynced, renamed over the
file (``os.replace``, atomic on POSIX), then the directory fsynced: a crash or a power cut
leaves the old file or the new one, never a part of one.

Read (:meth:`CalibrationStore.load_into`), never raising; the reasons are the
diagnostics' words:

- no file: a first start, not a warning ("none"): calibrate;
- unreadable, not YAML, not a mapping, another ``format``, a key missing: "corrupt";
- another sensor set (digest or names), another ``sample_rate`` (the noise per sample
  and the motion model are per rate), or arrays the Monitor refuses: "mismatch";
- older than ``calibration_max_age`` s of wall clock (0 = no limit): "stale". A file
  written "in the future" (the clock is behind it: a vehicle without a real-time clock
  boots in 1970 until it has GPS or NTP time) is not judged by its age.

Each of the last three is a WARN in the diagnostics and a fresh calibration, whose end
overwrites the file (the WARN then clears).
"""
from __future__ import annotations

from dataclasses import dataclass
import datetime as _dt
import math
import os
from pathlib import Path
import tempfile
import threading
import time
from typing import Any

import yaml

from .core.monitor import geometry_digest

FORMAT = 1
#: keys of Monitor.calibration_state() the Monitor needs back
STATE_KEYS = ('digest', 'names', 'noise_estimate', 'noise_std', 'x', 'b', 'P', 'motion')
WARNINGS = ('corrupt', 'mismatch', 'stale')

try:  # libyaml when present: P of 24 channels is 9216 floats
    _Dumper: Any = yaml.CSafeDumper
    _Loader: Any = yaml.CSafeLoader
except AttributeError:  # pragma: no cover - PyYAML without libyaml
    _Dumper, _Loader = yaml.SafeDumper, yaml.SafeLoader


class CalibrationFileError(ValueError):
    """A stored calibration that cannot be used; ``kind`` is corrupt, mismatch or stale."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(f'{kind}: {reason}')
        self.kind = kind
        self.reason = reason


def document(state: dict, stamp: float, sample_rate: float, now: float | None = None) -> dict:
    """Build the file's mapping for ``Monitor.calibration_state()`` ended at ``stamp``."""
    now = time.time() if now is None else float(now)
    written = _dt.datetime.fromtimestamp(now, _dt.timezone.utc).isoformat(timespec='seconds')
    doc = {
        'format': FORMAT,
        'written_at': written,
        'written_unix': now,
        'stamp': float(stamp) if math.isfinite(stamp) else None,
        'sample_rate': float(sample_rate),
    }
    doc.update(state)
    return doc


def write(path: str | os.PathLike, doc: dict) -> Path:
    """
    Write ``doc`` as YAML at ``path`` atomically (module docstring).

    The directory is created if needed. Raises OSError.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = yaml.dump(doc, Dumper=_Dumper, default_flow_style=None, sort_keys=False, width=100)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            f.write('# redundant_imu_fdi stored calibration (written by the node / replay; '
                    'SI units)\n')
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # some file systems refuse a directory open: the rename is done
        return path
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)
    return path


def read(
    path: str | os.PathLike,
    sample_rate: float | None = None,
    max_age: float = 0.0,
    now: float | None = None,
    digest: str | None = None,
    names: list[str] | None = None,
) -> dict:
    """
    Return the file's mapping, checked for the module docstring's corrupt, mismatch, stale.

    Checked in this order: corrupt, mismatch (``digest`` and ``names`` of the sensor set,
    ``sample_rate``; None = not checked) and stale. Raises FileNotFoundError or
    CalibrationFileError.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationFileError('corrupt', f'cannot read it ({_one_line(e)})') from e
    try:
        doc = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as e:
        raise CalibrationFileError('corrupt', f'not YAML ({_one_line(e)})') from e
    if not isinstance(doc, dict):
        raise CalibrationFileError('corrupt', 'not a YAML mapping')
    if doc.get('format') != FORMAT:
        raise CalibrationFileError('corrupt', f"format {doc.get('format')!r}, expected {FORMAT}")
    missing = [k for k in STATE_KEYS + ('written_unix', 'sample_rate') if k not in doc]
    if missing:
        raise CalibrationFileError('corrupt', f"no {', '.join(missing)}")
    try:
        written = float(doc['written_unix'])
        rate = float(doc['sample_rate'])
    except (TypeError, ValueError) as e:
        raise CalibrationFileError('corrupt', 'written_unix / sample_rate are not numbers') from e
    if names is not None and list(doc['names'] or []) != list(names):
        raise CalibrationFileError(
            'mismatch', f"for sensors {doc['names']}, these are {list(names)}"
        )
    if digest is not None and doc['digest'] != digest:
        raise CalibrationFileError(
            'mismatch',
            'for other sensor axes (the sensor names and axes hash '
            f"{doc['digest']!r}, these {digest!r})",
        )
    if sample_rate is not None and not math.isclose(rate, sample_rate, rel_tol=1e-9):
        raise CalibrationFileError(
            'mismatch', f'learned at {rate:g} Hz, sample_rate is {sample_rate:g} Hz'
        )
    now = time.time() if now is None else float(now)
    age = now - written
    if max_age > 0 and age > max_age:
        raise CalibrationFileError(
            'stale',
            f"written {doc.get('written_at', written)}, {age / 86400:.1f} days "
            f'ago (calibration_max_age {max_age / 86400:g} days)',
        )
    return doc


def _one_line(e: BaseException) -> str:
    return ' '.join(str(e).split())


@dataclass(frozen=True)
class LoadResult:
    """
    What :meth:`CalibrationStore.load_into` did.

    ``status``: loaded, none (no file), off (calibration_file ""), corrupt, mismatch or stale.
    """

    status: str
    message: str
    written_at: str = ''

    @property
    def loaded(self) -> bool:
        return self.status == 'loaded'

    @property
    def warning(self) -> bool:
        return self.status in WARNINGS


class CalibrationStore:
    """
    One calibration_file for one pipeline.

    Load at configure, save at each end of calibration, and the status line the diagnostics show
    (:attr:`status`, :attr:`warning`).
    """

    def __init__(self, path: str, sample_rate: float, max_age: float = 0.0) -> None:
        self.path = Path(os.path.expanduser(path)) if path else None
        self.sample_rate = float(sample_rate)
        self.max_age = float(max_age)
        self.status = 'off' if self.path is None else 'no stored calibration'
        self.warning = ''  # why the stored calibration was not used / could not be stored
        self.source = ''  # "loaded" or "calibrated": where the calibration in force came from
        self.saved = 0  # files written
        self._lock = threading.Lock()
        self._seq = 0
        self._written_seq = 0

    def load_into(
        self, monitor, now: float | None = None, path: str | os.PathLike | None = None
    ) -> LoadResult:
        """
        Read the file into :meth:`Monitor.load_calibration`; never raises.

        ``path`` (replay's --calibration) reads that file instead.
        """
        path = self.path if path is None else Path(os.path.expanduser(str(path)))
        if path is None:
            return LoadResult('off', 'calibration_file is off')
        touched = False
        try:
            digest = geometry_digest(monitor.names, monitor.geometry0.axes)
            doc = read(path, self.sample_rate, self.max_age, now, digest, list(monitor.names))
            state = {k: doc[k] for k in STATE_KEYS}
            if 'accel' in doc:  # the accelerometers' part (FdiPipeline.load_calibration)
                state['accel'] = doc['accel']
            touched = True
            monitor.load_calibration(state)
        except FileNotFoundError:
            res = LoadResult('none', f'no stored calibration at {path} (first start): calibrating')
        except CalibrationFileError as e:
            res = LoadResult(e.kind, f'stored calibration {path} not used ({e.kind}: {e.reason}); '
                             'calibrating afresh')
        except (ValueError, TypeError, KeyError, IndexError) as e:  # the Monitor refused it
            kind = 'mismatch' if 'match' in str(e) else 'corrupt'
            res = LoadResult(kind, f'stored calibration {path} not used ({kind}: {_one_line(e)}); '
                             'calibrating afresh')
        else:
            written = str(doc.get('written_at', ''))
            self.status = f'loaded {path} (written {written})'
            self.warning = ''
            self.source = 'loaded'
            return LoadResult('loaded', f'stored calibration {path} loaded (written {written}): '
                              'monitoring from the first sample', written)
        self.status = res.message
        self.warning = res.message if res.warning else ''
        if touched:  # the Monitor may be half-loaded by a state it refused: start afresh
            monitor.reset()
        return res

    def snapshot(self, monitor, stamp: float, now: float | None = None) -> dict | None:
        """
        Return the document for the calibration that just ended.

        None if the Monitor has no full-set calibration: a sensor was isolated during it.
        """
        self.source = 'calibrated'
        state = monitor.calibration_state()
        if state is None:
            self.status = 'calibrated with a sensor isolated: not stored'
            return None
        return document(state, stamp, self.sample_rate, now)

    def save(self, doc: dict | None, background: bool = False) -> threading.Thread | None:
        """
        Write ``doc`` (from :meth:`snapshot`).

        With ``background`` in a thread (an fsync on an SD card can take 100 ms: not on the input
        path). Returns the thread.
        """
        if self.path is None or doc is None:
            return None
        with self._lock:
            self._seq += 1
            seq = self._seq
        if not background:
            self._write(doc, seq)
            return None
        t = threading.Thread(
            target=self._write, args=(doc, seq), name='calibration_file', daemon=True
        )
        t.start()
        return t

    def _write(self, doc: dict, seq: int) -> None:
        with self._lock:
            if seq < self._written_seq:  # a newer calibration was stored first
                return
            try:
                write(self.path, doc)
            except OSError as e:
                self.warning = self.status = (
                    f'cannot store the calibration in {self.path}: {_one_line(e)}'
                )
                return
            self._written_seq = seq
            self.saved += 1
            self.warning = ''
            self.status = f"stored {self.path} ({doc.get('written_at', '')})"
