"""What the Monitor decides: isolation events and their reasons."""
from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from .geometry import Capability


class Reason(StrEnum):
    """Why a sensor left the active set (IsolationEvent.msg REASON_* in the same order)."""

    SPRT = 'sprt'  # a sequential test isolated it (the event's ``test`` says which)
    TIMEOUT = 'timeout'  # no valid sample for sensor_timeout
    INVALID_DATA = 'invalid_data'  # max_consecutive_invalid bad samples in a row
    DETECTED_NOT_ISOLABLE = 'detected_not_isolable'  # 4 sensors: a fault, not which (index -1)
    PERSISTED = 'persisted'  # isolated in an earlier run (event log)
    CLOCK = 'clock'  # its stamps disagree with the others' (assembly)
    INCONSISTENT = 'inconsistent'  # more alarms than one fault explains: nothing isolated (-1)


@dataclass(frozen=True)
class IsolationEvent:
    stamp: float
    sensor_index: int  # -1 if not isolable / inconsistent
    sensor_name: str
    reason: Reason
    llr: float
    threshold: float
    onset_stamp: float
    active_sensors: tuple[str, ...]
    capability: Capability
    device: str = ''  # the device (IMU) of the sensor; "" when not one sensor's
    kind: str = 'gyro'  # "gyro" or "accel": what sensor_index and sensor_name index
    #: "exact": ``threshold`` is the designed B; "bound": the conservative bound in force while
    #: the exact design was not ready (core/designer.py)
    threshold_source: str = 'exact'
    #: which test decided, and so what ``llr`` and ``threshold`` are: "sample" (the per-sample
    #: SPRT: its statistic and B), "block" (the low-frequency test, core/block_test.py: its
    #: S and B_b); "" when no test decided (timeout, invalid data, clock, persisted)
    test: str = ''


#: the per-sample test decided (IsolationEvent.test)
SAMPLE_TEST = 'sample'
#: the low-frequency test decided (IsolationEvent.test)
BLOCK_TEST = 'block'
