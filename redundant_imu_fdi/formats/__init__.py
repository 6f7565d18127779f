"""
Importers of the formats IMU recordings come in (no ROS).

Each turns a file into an :class:`ImuRecording`, which ``redundant-imu-fdi import`` writes as a
rosbag2 plus the node's parameter file (formats.params).

A format plugs in with :func:`register`: a name, the file suffixes it usually has, a
content test on the file's first bytes (``sniff``) and a loader. :func:`detect` tries
the content tests first (a ``.bin`` may be a MIMU4444 stream or an ArduPilot log), then
the suffixes. A format may take options (``options``: their names; the CSV mapping), which
:func:`load` passes on; an option given to a format that has none is an error.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .recording import ImuRecording, ImuStream

SNIFF_BYTES = 4096


class FormatError(ValueError):
    """A file no registered format reads, or one its format refuses (one-line reason)."""


@dataclass(frozen=True)
class Format:
    name: str
    description: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes], bool]  # the file's first SNIFF_BYTES bytes -> "this is mine"
    load: Callable[..., ImuRecording]  # (path, **options) -> recording
    options: tuple[str, ...] = ()


FORMATS: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    FORMATS[fmt.name] = fmt
    return fmt


def detect(path: str | Path) -> Format:
    """
    Return the format of ``path``.

    The one whose content test accepts its first bytes, else the one whose suffix it has;
    FormatError if none or several do.
    """
    p = Path(path)
    try:
        with open(p, 'rb') as f:
            head = f.read(SNIFF_BYTES)
    except OSError as e:
        raise FormatError(f'{p}: cannot read ({e.strerror or e})') from None
    by_content = [f for f in FORMATS.values() if _safe_sniff(f, head)]
    if len(by_content) == 1:
        return by_content[0]
    by_suffix = [f for f in (by_content or FORMATS.values()) if p.suffix.lower() in f.suffixes]
    if len(by_suffix) == 1:
        return by_suffix[0]
    names = ', '.join(f.name for f in (by_suffix or by_content)) or 'none'
    raise FormatError(f'{p}: format not recognised (matching: {names}); '
                      f"give --format, one of {', '.join(FORMATS)}")


def _safe_sniff(fmt: Format, head: bytes) -> bool:
    try:
        return bool(fmt.sniff(head))
    except Exception:  # noqa: BLE001 - a content test that fails means "not mine"
        return False


def load(path: str | Path, format: str | None = None, **options) -> ImuRecording:  # noqa: A002
    """
    Read ``path`` with the named format (None or "auto".

    :func:`detect`); ``options`` that are None are not given.
    """
    if format in (None, 'auto'):
        fmt = detect(path)
    elif format in FORMATS:
        fmt = FORMATS[format]
    else:
        raise FormatError(
            f"format: unknown {format!r}; expected one of auto, {', '.join(FORMATS)}"
        )
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - set(fmt.options))
    if extra:
        raise FormatError(f'{extra[0]}: not an option of the {fmt.name} format')
    try:
        return fmt.load(Path(path), **given)
    except FormatError:
        raise
    except ValueError as e:  # the readers' own errors
        raise FormatError(' '.join(str(e).split())) from None


def _lazy(module: str, attr: str) -> Callable:
    """Return a loader importing its module on first use (pymavlink, pyulog load when used)."""
    def call(*args, **kw):
        import importlib

        return getattr(importlib.import_module(f'{__name__}.{module}'), attr)(*args, **kw)
    return call


def _register_builtin() -> None:
    from . import mimu4444

    register(Format('mimu4444', 'MIMU4444 array (8 IMUs), data.bin packet stream', ('.bin',),
                    mimu4444.looks_like, mimu4444.load_recording))
    register(
        Format(
            'ardupilot',
            'ArduPilot DataFlash log (IMU, IMU2, IMU3), pymavlink',
            ('.bin',),
            lambda head: head.startswith(b'\xa3\x95\x80'),
            _lazy('ardupilot', 'load_recording'),
        )
    )
    register(
        Format(
            'ulog',
            'PX4 ULog (sensor_gyro / sensor_accel, or sensor_combined), pyulog',
            ('.ulg',),
            lambda head: head.startswith(b'ULog\x01\x12\x35'),
            _lazy('ulog', 'load_recording'),
        )
    )
    register(
        Format(
            'ansfl_quad',
            'flight segment: IMU_1.csv ... IMU_n.csv side by side (time, Euler, Acc, Gyr)',
            (),  # by its header only: any other .csv is the mapped CSV table's
            lambda head: head.startswith(b'time,Euler_X,Euler_Y,Euler_Z,Acc_X'),
            _lazy('ansfl_quad', 'load_recording'),
        )
    )
    register(
        Format(
            'csv',
            'CSV table, time column + named channels, with a YAML mapping',
            ('.csv',),
            lambda head: False,
            _lazy('csv_table', 'load_recording'),
            options=('mapping',),
        )
    )


_register_builtin()

__all__ = [
    'FORMATS',
    'Format',
    'FormatError',
    'ImuRecording',
    'ImuStream',
    'detect',
    'load',
    'register',
]
