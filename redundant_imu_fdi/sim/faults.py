"""
Fault specifications for the simulator (the f of eq. (8) and data faults).

Sizes are in units of the faulty sensor's nominal ``noise_std`` (the paper's F/N), so a
fault spec means the same thing at any noise level. A fault is active for stamps
onset <= t < end (``end=None``: to the end of the run); when it ends the sensor returns
to nominal (a ramp's drift disappears, a stuck output resumes).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import operator

FAULT_KINDS = ('bias', 'ramp', 'stuck', 'noise', 'scale', 'dropout', 'spikes', 'nan')

_DOC = {
    'bias': 'step of size * noise_std (size = F/N)',
    'ramp': 'drift of size * noise_std per second from onset',
    'stuck': 'output frozen at its value at onset',
    'noise': 'noise std multiplied by size',
    'scale': 'true-rate term multiplied by (1 + size)',
    'dropout': 'no sample at all (missing)',
    'spikes': '+-size * noise_std with the given probability per sample',
    'nan': 'NaN with the given probability per sample',
}


class FaultError(ValueError):
    """An invalid fault specification; the message starts with the field's name."""


@dataclass(frozen=True)
class Fault:
    """
    One fault on sensor ``sensor`` (0-based index) from ``onset`` (s, stamp time).

    kinds: bias, ramp, stuck, noise, scale, dropout, spikes, nan (see FAULT_KINDS);
    ``probability`` is used by spikes and nan only (per sample, 1 = every sample).
    """

    sensor: int
    kind: str
    onset: float
    size: float = 0.0
    end: float | None = None
    probability: float = 0.01

    def __post_init__(self) -> None:
        try:
            if isinstance(self.sensor, bool):
                raise TypeError
            object.__setattr__(self, 'sensor', operator.index(self.sensor))
        except TypeError:
            raise FaultError(f'sensor: expected an integer index, got {self.sensor!r}') from None
        if self.sensor < 0:
            raise FaultError(f'sensor: index must be >= 0, got {self.sensor}')
        if self.kind not in FAULT_KINDS:
            raise FaultError(
                f'kind: unknown fault kind {self.kind!r}, expected one of {FAULT_KINDS}'
            )
        onset = _number(self.onset, 'onset')
        if onset < 0.0:
            raise FaultError(f'onset: must be >= 0 s, got {onset}')
        object.__setattr__(self, 'onset', onset)
        size = _number(self.size, 'size')
        if self.kind == 'noise' and size < 0.0:
            raise FaultError(f'size: a noise fault multiplies the std, must be >= 0, got {size}')
        if self.kind == 'scale' and size <= -1.0:
            raise FaultError(
                f'size: a scale fault multiplies by (1 + size), must be > -1, got {size}'
            )
        object.__setattr__(self, 'size', size)
        if self.end is not None:
            end = _number(self.end, 'end')
            if end <= onset:
                raise FaultError(f'end: must be after onset ({onset} s), got {end}')
            object.__setattr__(self, 'end', end)
        p = _number(self.probability, 'probability')
        if not 0.0 <= p <= 1.0:
            raise FaultError(f'probability: must be in [0, 1], got {p}')
        object.__setattr__(self, 'probability', p)

    def describe(self) -> str:
        until = '' if self.end is None else f' until {self.end:g} s'
        return (f'sensor {self.sensor}: {self.kind} ({_DOC[self.kind]}), size {self.size:g}, from '
                f'{self.onset:g} s{until}')


def _number(value: object, name: str) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FaultError(f'{name}: expected a number, got {value!r}') from None
    if not math.isfinite(v):
        raise FaultError(f'{name}: must be finite, got {value!r}')
    return v


def parse_fault(text: str) -> Fault:
    """
    Fault from ``kind:sensor:onset[:size[:end[:probability]]]``, e.g. ``bias:2:100:10``.

    For the CLI; an empty field keeps the default (``ramp:0:50:0.5::`` has no end).
    """
    parts = text.strip().split(':')
    if len(parts) < 3 or len(parts) > 6:
        raise FaultError(
            f'fault: expected kind:sensor:onset[:size[:end[:probability]]], got {text!r}'
        )
    kind, sensor = parts[0].strip(), parts[1].strip()
    try:
        index = int(sensor)
    except ValueError:
        raise FaultError(f'sensor: expected an integer index, got {sensor!r}') from None
    kw: dict[str, object] = {}
    for name, val in zip(('size', 'end', 'probability'), parts[3:]):
        if val.strip():
            kw[name] = _number(val, name)
    onset = _number(parts[2], 'onset')
    return Fault(sensor=index, kind=kind, onset=onset, **kw)  # type: ignore[arg-type]
