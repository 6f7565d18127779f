"""/diagnostics for the gyro set: a pure function of the node's state (testable without DDS).

One DiagnosticStatus per gyro (name ``"<node>: <gyro>"``, hardware_id = its topic) and
one for the set (``"<node>: gyro set"``), so diagnostic_aggregator groups them by the node's
name (``redundant_imu_fdi`` by default; a second cluster's node gets its own prefix).

Per-gyro level, first match wins (the decision where the issue is silent):
ERROR when isolated (the reason is in the message; an isolation is the stronger statement
than silence, so it beats STALE); STALE when no message arrived for ``stale_timeout`` s of
node clock (or none ever); WARN when llr > warn_fraction * B; OK otherwise.
Set level: ERROR with capability none (no FDI left), WARN when a gyro is isolated or only
detection is left, STALE when every gyro is stale, OK otherwise (calibrating included).
A failing event log (a record not written, or the log found unwritable) makes the set
ERROR whatever the rest says, with the reason first in the message (issue 11): an
isolation that is not on disk is not restored by persist_isolations.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

PREFIX = "redundant_imu_fdi"
#: Levels as ints (the message constants are bytes).
OK, WARN, ERROR, STALE = (ord(DiagnosticStatus.OK), ord(DiagnosticStatus.WARN),
                          ord(DiagnosticStatus.ERROR), ord(DiagnosticStatus.STALE))


@dataclass
class SensorState:
    """What the node knows of one gyro at publication time."""

    llr: float = 0.0
    parity: float = 0.0
    modified_parity: float = 0.0
    samples: int = 0                      # samples received (valid or not)
    rejected: Mapping[str, int] = field(default_factory=dict)   # reason -> count
    active: bool = True
    isolation_reason: str = ""            # "" while active
    last_stamp: float = float("nan")      # stamp of the last sample (s)
    silent_for: float = float("inf")      # node-clock s since the last message (inf: never)


@dataclass
class SetState:
    mode: str = "calibrating"
    capability: str = "isolation"
    method: str = "advanced"
    threshold: float = 0.0
    epochs: int = 0
    sensitivity: float = 1.0  # Monitor.sensitivity: < 1 when calibration left X unknown
    fault_detected: bool = False  # latched "detected, not isolable"
    bad_messages: int = 0  # input messages that could not be read
    internal_errors: int = 0  # exceptions caught in the per-message path
    event_log: str = "off"  # "ok", "off", or why it fails ("" is never used)
    event_log_failures: int = 0  # records (isolations, resets) that did not reach the disk
    persist_isolations: str = "off"  # "on", "off" or "broken" (an isolation is not on disk)
    incomplete_sets: int = 0  # sets emitted without an active gyro's sample (lost, late, wait over)
    missing_sets: int = 0  # sets of which no sample came at all (gaps in the set stamps)


#: The set status WARNs below this test sensitivity (Monitor.sensitivity).
LOW_SENSITIVITY = 0.5


def sensor_level(s: SensorState, threshold: float, warn_fraction: float, stale_timeout: float) -> int:
    if not s.active:
        return ERROR
    if s.silent_for > stale_timeout:
        return STALE
    if threshold > 0.0 and s.llr > warn_fraction * threshold:
        return WARN
    return OK


def diagnostic_array(now_stamp: Time, names: Sequence[str], hardware_ids: Sequence[str],
                     sensors: Sequence[SensorState], set_state: SetState, config,
                     prefix: str = PREFIX) -> DiagnosticArray:
    """DiagnosticArray for ``now_stamp``; ``config`` gives warn_fraction and stale_timeout.
    Statuses are named "<prefix>: <gyro>" with the node's name as prefix, so two FDI nodes
    (two gyro clusters) on one /diagnostics stay apart."""
    wf, stale = float(config.warn_fraction), float(config.stale_timeout)
    arr = DiagnosticArray()
    arr.header.stamp = now_stamp
    levels = []
    for name, hw, s in zip(names, hardware_ids, sensors):
        level = sensor_level(s, set_state.threshold, wf, stale)
        levels.append(level)
        if level == ERROR:
            message = f"isolated ({s.isolation_reason or 'unknown'})"
        elif level == STALE:
            message = ("no message received" if s.silent_for == float("inf")
                       else f"no message for {s.silent_for:.1f} s")
        elif level == WARN:
            message = f"llr {s.llr:.3g} above {wf:g} of threshold {set_state.threshold:.3g}"
        else:
            message = "ok"
        rejected_total = sum(s.rejected.values())
        values = [
            ("llr", _f(s.llr)), ("threshold", _f(set_state.threshold)),
            ("parity", _f(s.parity)), ("modified_parity", _f(s.modified_parity)),
            ("samples", str(s.samples)), ("rejected", str(rejected_total)),
        ]
        values += [(f"rejected_{reason}", str(n)) for reason, n in sorted(s.rejected.items())]
        values += [("active", str(s.active).lower()), ("last_stamp", _f(s.last_stamp, ".9f"))]
        if not s.active:
            values.append(("isolation_reason", s.isolation_reason))
        arr.status.append(_status(level, f"{prefix}: {name}", hw, message, values))

    active = sum(1 for s in sensors if s.active)
    isolated = len(sensors) - active
    if set_state.capability == "none":
        level, message = ERROR, f"{active} gyros active: fused rate only, no FDI"
    elif levels and all(lv == STALE for lv in levels):
        level, message = STALE, "no gyro is publishing"
    elif set_state.fault_detected:
        level, message = ERROR, f"fault detected, not isolable ({active} active)"
    elif isolated or set_state.capability == "detection_only":
        level = WARN
        message = f"{isolated} isolated, {active} active, capability {set_state.capability}"
    elif set_state.sensitivity < LOW_SENSITIVITY:
        level = WARN
        message = (f"sensitivity {set_state.sensitivity:.2f}: calibration saw too little motion to "
                   f"learn the misalignment; call ~/reset while moving")
    else:
        level, message = OK, f"{set_state.mode}, {active} active"
    if set_state.event_log not in ("ok", "off"):
        log_msg = (f"event log failing ({set_state.event_log}): {set_state.event_log_failures} record(s) "
                   "not on disk" + ("; persist_isolations broken" if set_state.persist_isolations == "broken"
                                    else ""))
        message = log_msg if level == OK else f"{log_msg}; {message}"
        level = ERROR
    values = [("mode", set_state.mode), ("active", str(active)), ("capability", set_state.capability),
              ("method", set_state.method), ("threshold", _f(set_state.threshold)),
              ("epochs", str(set_state.epochs)), ("sensitivity", _f(set_state.sensitivity, ".3f")),
              ("fault_detected", str(set_state.fault_detected).lower()),
              ("bad_messages", str(set_state.bad_messages)),
              ("internal_errors", str(set_state.internal_errors)),
              ("incomplete_sets", str(set_state.incomplete_sets)), ("missing_sets", str(set_state.missing_sets)),
              ("event_log", set_state.event_log), ("event_log_failures", str(set_state.event_log_failures)),
              ("persist_isolations", set_state.persist_isolations)]
    arr.status.append(_status(level, f"{prefix}: gyro set", prefix, message, values))
    return arr


def _status(level: int, name: str, hw: str, message: str, values) -> DiagnosticStatus:
    st = DiagnosticStatus(level=bytes([level]), name=name, hardware_id=hw, message=message)
    st.values = [KeyValue(key=k, value=v) for k, v in values]
    return st


def _f(x: float, fmt: str = ".6g") -> str:
    return format(float(x), fmt)
