"""/diagnostics for the gyro set: a pure function of the node's state (testable without DDS).

One DiagnosticStatus per gyro channel (name ``"<node>: <gyro>"``), one per device
(``"<node>: device <device>"``: the channels sharing a topic, one IMU) and one for the
set (``"<node>: gyro set"``), so diagnostic_aggregator groups them by the node's name
(``redundant_imu_fdi`` by default; a second cluster's node gets its own prefix). The
hardware_id of a channel and of its device is the device's name (``device_names``, else
the topic); channels with one hardware_id form one device.

Per-gyro level, first match wins (the decision where the issue is silent):
ERROR when isolated (the reason is in the message; an isolation is the stronger statement
than silence, so it beats STALE); STALE when no message arrived for ``stale_timeout`` s of
node clock (or none ever); WARN when llr > warn_fraction * B; WARN when its configured
noise_std is off the noise estimated from data by more than 2x (both values in the
message; until the next calibration); OK otherwise.
Device level: the worst of its channels, ERROR > STALE > WARN > OK (the channel order).
Set level, first match wins, the other conditions' messages appended: ERROR with
capability none (no FDI left); STALE when every gyro is stale; ERROR when a fault was
detected but is not isolable, or when the statistics are inconsistent (more alarms than
one fault explains: isolations held until they clear; the reason in the message); WARN
when a gyro is isolated or only detection is left, at low sensitivity, when the stored
calibration could not be used or stored (the reason), or when a noise_std is off by
more than 2x; OK otherwise (calibrating included).
A failing event log (a record not written, or the log found unwritable) makes the set
ERROR whatever the rest says, with the reason first in the message (issue 11): an
isolation that is not on disk is not restored by persist_isolations.

:func:`sensor_states` and :func:`set_state` read a Monitor: the node and the replay
build their arrays with them, so both publish the same statuses.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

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
    noise_estimate: float = float("nan")  # rad/s, from data at the end of calibration
    noise_std: float = float("nan")       # rad/s, what the test runs on
    noise_configured: float = 0.0         # rad/s, the noise_std parameter (0 = estimate)
    noise_warning: bool = False           # configured off the estimate by more than 2x
    unit: str = "rad/s"                   # of the values above: m/s^2 for an accelerometer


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
    inconsistent: bool = False  # Monitor.inconsistent: isolations held back (latched)
    inconsistent_reason: str = ""
    calibration: str = ""  # the stored calibration's status (calibration_file.CalibrationStore)
    calibration_warning: str = ""  # why it was not used / not stored ("" = nothing to say)


#: The set status WARNs below this test sensitivity (Monitor.sensitivity).
LOW_SENSITIVITY = 0.5


def sensor_level(s: SensorState, threshold: float, warn_fraction: float, stale_timeout: float) -> int:
    if not s.active:
        return ERROR
    if s.silent_for > stale_timeout:
        return STALE
    if _llr_warn(s, threshold, warn_fraction):
        return WARN
    if s.noise_warning:
        return WARN
    return OK


def _llr_warn(s: SensorState, threshold: float, warn_fraction: float) -> bool:
    return threshold > 0.0 and s.llr > warn_fraction * threshold


#: Severity of a level for the device status (ERROR > STALE > WARN > OK, as per gyro).
_SEVERITY = {OK: 0, WARN: 1, STALE: 2, ERROR: 3}


@dataclass
class AccelDiagnostics:
    """The accelerometers' part of /diagnostics (issue 10): their channels (names, the
    device name of each, their states) and their set (the accelerometers' Monitor)."""

    names: Sequence[str]
    hardware_ids: Sequence[str]
    sensors: Sequence[SensorState]
    set_state: SetState


def diagnostic_array(now_stamp: Time, names: Sequence[str], hardware_ids: Sequence[str],
                     sensors: Sequence[SensorState], set_state: SetState, config,
                     prefix: str = PREFIX, accel: AccelDiagnostics | None = None) -> DiagnosticArray:
    """DiagnosticArray for ``now_stamp``; ``config`` gives warn_fraction and stale_timeout.
    ``hardware_ids``: the device name of each channel (channels with the same one are one
    device). Statuses are named "<prefix>: <gyro>", "<prefix>: device <device>" and
    "<prefix>: gyro set" with the node's name as prefix, so two FDI nodes (two gyro
    clusters) on one /diagnostics stay apart. With ``accel``: a status per accelerometer
    channel after the gyros' ("<prefix>: <accelerometer>", the same levels and messages,
    against their own threshold), devices over both (a device's channels: its gyros, then
    its accelerometers), and "<prefix>: accel set" last (the set rules for the
    accelerometers' Monitor; the event log is the gyro set's)."""
    wf, stale = float(config.warn_fraction), float(config.stale_timeout)
    arr = DiagnosticArray()
    arr.header.stamp = now_stamp
    levels, messages = _channel_statuses(arr, prefix, names, hardware_ids, sensors, set_state, wf, stale)
    all_names, all_hw, all_sensors = list(names), list(hardware_ids[: len(sensors)]), list(sensors)
    if accel is not None:
        a_levels, a_messages = _channel_statuses(arr, prefix, accel.names, accel.hardware_ids, accel.sensors,
                                                 accel.set_state, wf, stale)
        all_names += list(accel.names)
        all_hw += list(accel.hardware_ids[: len(accel.sensors)])
        all_sensors += list(accel.sensors)
        all_levels, all_messages = levels + a_levels, messages + a_messages
    else:
        all_levels, all_messages = levels, messages

    devices: dict[str, list[int]] = {}
    for i, hw in enumerate(all_hw):
        devices.setdefault(hw, []).append(i)
    for hw, channels in devices.items():
        arr.status.append(_device_status(prefix, hw, channels, all_names, all_sensors, all_levels, all_messages))
    arr.status.append(_set_status(prefix, names, sensors, levels, set_state))
    if accel is not None:
        arr.status.append(_set_status(prefix, accel.names, accel.sensors, a_levels, accel.set_state, "accel"))
    return arr


def _channel_statuses(arr: DiagnosticArray, prefix: str, names: Sequence[str], hardware_ids: Sequence[str],
                      sensors: Sequence[SensorState], set_state: SetState, wf: float,
                      stale: float) -> tuple[list[int], list[str]]:
    """One status per channel appended to ``arr``; their (levels, messages)."""
    levels, messages = [], []
    for name, hw, s in zip(names, hardware_ids, sensors):
        level = sensor_level(s, set_state.threshold, wf, stale)
        levels.append(level)
        if level == ERROR:
            message = f"isolated ({s.isolation_reason or 'unknown'})"
        elif level == STALE:
            message = ("no message received" if s.silent_for == float("inf")
                       else f"no message for {s.silent_for:.1f} s")
        elif level == WARN and _llr_warn(s, set_state.threshold, wf):
            message = f"llr {s.llr:.3g} above {wf:g} of threshold {set_state.threshold:.3g}"
        elif level == WARN:
            message = _noise_message(s)
        else:
            message = "ok"
        messages.append(message)
        rejected_total = sum(s.rejected.values())
        values = [
            ("llr", _f(s.llr)), ("threshold", _f(set_state.threshold)),
            ("parity", _f(s.parity)), ("modified_parity", _f(s.modified_parity)),
            ("samples", str(s.samples)), ("rejected", str(rejected_total)),
        ]
        values += [(f"rejected_{reason}", str(n)) for reason, n in sorted(s.rejected.items())]
        values += [("active", str(s.active).lower()), ("last_stamp", _f(s.last_stamp, ".9f"))]
        values += [("noise_estimate", _f(s.noise_estimate)), ("noise_std", _f(s.noise_std)),
                   ("noise_configured", _f(s.noise_configured)),
                   ("noise_warning", str(s.noise_warning).lower())]
        if not s.active:
            values.append(("isolation_reason", s.isolation_reason))
        arr.status.append(_status(level, f"{prefix}: {name}", hw, message, values))
    return levels, messages


#: the set status's words per kind of sensor: (plural, what is fused, status name)
_KIND_WORDS = {"gyro": ("gyros", "fused rate", "gyro set"),
               "accel": ("accelerometers", "fused specific force", "accel set")}


def _set_status(prefix: str, names: Sequence[str], sensors: Sequence[SensorState], levels: list[int],
                set_state: SetState, kind: str = "gyro") -> DiagnosticStatus:
    """The set's status (module docstring) of the gyros or (``kind`` "accel") of the
    accelerometers."""
    plural, fused, status_name = _KIND_WORDS[kind]
    active = sum(1 for s in sensors if s.active)
    isolated = len(sensors) - active
    conditions: list[tuple[int, str]] = []  # (level, message), first = the set's level
    if set_state.capability == "none":
        conditions.append((ERROR, f"{active} {plural} active: {fused} only, no FDI"))
    if levels and all(lv == STALE for lv in levels):
        conditions.append((STALE, f"no {plural[:-1]} is publishing"))
    if set_state.fault_detected:
        conditions.append((ERROR, f"fault detected, not isolable ({active} active)"))
    if set_state.inconsistent:
        conditions.append((ERROR, f"inconsistent: {set_state.inconsistent_reason or 'more alarms than one fault explains'}"
                                  "; nothing isolated until the statistics clear"))
    if (isolated or set_state.capability == "detection_only") and set_state.capability != "none":
        conditions.append((WARN, f"{isolated} isolated, {active} active, capability {set_state.capability}"))
    if set_state.sensitivity < LOW_SENSITIVITY:
        conditions.append((WARN, f"sensitivity {set_state.sensitivity:.2f}: calibration saw too little motion to "
                                 f"learn the misalignment; call ~/reset while moving"))
    if set_state.calibration_warning:
        conditions.append((WARN, set_state.calibration_warning))
    noisy = [n for n, s in zip(names, sensors) if s.noise_warning]
    if noisy:
        conditions.append((WARN, f"noise_std off the estimate by more than 2x on {', '.join(noisy)}"))
    if conditions:
        level = conditions[0][0]
        message = "; ".join(m for _, m in conditions)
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
              ("inconsistent", str(set_state.inconsistent).lower()),
              ("bad_messages", str(set_state.bad_messages)),
              ("internal_errors", str(set_state.internal_errors)),
              ("incomplete_sets", str(set_state.incomplete_sets)), ("missing_sets", str(set_state.missing_sets)),
              ("event_log", set_state.event_log), ("event_log_failures", str(set_state.event_log_failures)),
              ("persist_isolations", set_state.persist_isolations),
              ("calibration", set_state.calibration)]
    if set_state.inconsistent:
        values.append(("inconsistent_reason", set_state.inconsistent_reason))
    return _status(level, f"{prefix}: {status_name}", prefix, message, values)


def _noise_message(s: SensorState) -> str:
    u = s.unit
    return (f"noise {s.noise_estimate:.3g} {u} measured, {s.noise_configured:.3g} {u} configured: "
            f"off by more than 2x (the test runs on {s.noise_std:.3g} {u})")


def _device_status(prefix: str, device: str, channels: list[int], names: Sequence[str],
                   sensors: Sequence[SensorState], levels: list[int], messages: list[str]) -> DiagnosticStatus:
    """The device's status: the worst level of its channels, naming the channels at it."""
    level = max((levels[i] for i in channels), key=_SEVERITY.__getitem__)
    n = len(channels)
    active = sum(1 for i in channels if sensors[i].active)
    if level == OK:
        message = f"ok, {n} channel{'s' if n != 1 else ''}"
    else:
        worst = [i for i in channels if levels[i] == level]
        message = "; ".join(f"{names[i]}: {messages[i]}" for i in worst)
    llr = [sensors[i].llr for i in channels if sensors[i].active]
    values = [("channels", ", ".join(names[i] for i in channels)), ("active", str(active)),
              ("isolated", str(n - active)), ("llr_max", _f(max(llr) if llr else 0.0))]
    return _status(level, f"{prefix}: device {device}", device, message, values)


def hardware_ids(config) -> list[str]:
    """The hardware_id of each channel: its device's name (``FdiConfig.devices()``:
    device_names, else the topic)."""
    index, names = config.devices()
    return [names[d] for d in index]


def sensor_states(monitor, result, samples: Sequence[int], last_stamp: Sequence[float],
                  isolation_reason: Sequence[str], silent_for: Sequence[float],
                  rejected: Sequence[Mapping[str, int]]) -> list[SensorState]:
    """One SensorState per sensor from the Monitor and its last EpochResult (None: none
    yet); the rest is what the caller counts (messages, stamps, silence, rejects). The
    accelerometers' Monitor (``config.kind`` "accel") gives them in m/s^2."""
    unit = "m/s^2" if getattr(monitor.config, "kind", "gyro") == "accel" else "rad/s"
    active = monitor.active
    estimate, in_use = monitor.noise_estimate, monitor.noise_std
    configured = monitor.config.noise_std
    warned = {w[0] for w in monitor.noise_warnings}
    out = []
    for i, name in enumerate(monitor.names):
        out.append(SensorState(
            llr=float(result.llr[i]) if result is not None else 0.0,
            parity=float(result.parity[i]) if result is not None else 0.0,
            modified_parity=float(result.modified_parity[i]) if result is not None else 0.0,
            samples=int(samples[i]), rejected=rejected[i], active=bool(active[i]),
            isolation_reason=isolation_reason[i] if not active[i] else "",
            last_stamp=float(last_stamp[i]), silent_for=float(silent_for[i]),
            noise_estimate=float(estimate[i]), noise_std=float(in_use[i]),
            noise_configured=float(configured[i]), noise_warning=name in warned, unit=unit))
    return out


def event_channel(event, m: int) -> int:
    """The channel index (gyros 0..m-1, accelerometers m..m+n-1) of an event naming a
    sensor: ``sensor_index`` indexes sensor_names, or accel_names for kind "accel"."""
    return int(event.sensor_index) + (m if getattr(event, "kind", "gyro") == "accel" else 0)


def accel_diagnostics(pipeline, config, result, samples: Sequence[int], last_stamp: Sequence[float],
                      isolation_reason: Sequence[str], silent_for: Sequence[float],
                      rejected: Sequence[Mapping[str, int]], epochs: int) -> AccelDiagnostics | None:
    """The accelerometers' AccelDiagnostics (None without them) from the pipeline, the last
    gyro EpochResult (its ``accel``) and the caller's per-channel counts, given over all
    m + n channels (gyros first, as FdiPipeline.push indexes them)."""
    acc = pipeline.accel_monitor
    if acc is None:
        return None
    m = config.m
    devices = config.devices()[1]
    hw = [devices[d] for d in config.accel_devices()]
    sensors = sensor_states(acc, None if result is None else result.accel, samples[m:], last_stamp[m:],
                            isolation_reason[m:], silent_for[m:], rejected[m:])
    return AccelDiagnostics(config.accel_names, hw, sensors, set_state(acc, config.method, epochs))


def set_state(monitor, method: str, epochs: int, calibration: Any = None, bad_messages: int = 0,
              internal_errors: int = 0, **counts: Any) -> SetState:
    """The SetState of the Monitor; ``calibration`` a calibration_file.CalibrationStore;
    ``counts``: the caller's other SetState fields (event log, dropped sets)."""
    from .conversions import enum_text

    return SetState(mode=enum_text(monitor.mode), capability=enum_text(monitor.capability), method=method,
                    threshold=float(monitor.threshold), epochs=int(epochs), sensitivity=monitor.sensitivity,
                    fault_detected=monitor.fault_detected, bad_messages=int(bad_messages),
                    internal_errors=int(internal_errors), inconsistent=bool(monitor.inconsistent),
                    inconsistent_reason=monitor.inconsistent_reason if monitor.inconsistent else "",
                    calibration=getattr(calibration, "status", "off") if calibration is not None else "off",
                    calibration_warning=getattr(calibration, "warning", "") if calibration is not None else "",
                    **counts)


def _status(level: int, name: str, hw: str, message: str, values) -> DiagnosticStatus:
    st = DiagnosticStatus(level=bytes([level]), name=name, hardware_id=hw, message=message)
    st.values = [KeyValue(key=k, value=v) for k, v in values]
    return st


def _f(x: float, fmt: str = ".6g") -> str:
    return format(float(x), fmt)
