"""
What the FDI publishes, and when: one policy for fdi_node and ``replay`` (no ROS here).

:class:`OutputPolicy` takes the pipeline's epochs and tells an :class:`Outputs` (the
node's publishers, the replay's MCAP writer) what to publish for each: the fused rate,
``~/health``, isolation events, ``~/calibration`` and when ``/diagnostics`` is due.
:func:`diagnostic_statuses` decides what /diagnostics says (levels, messages, key-values);
ros/diagnostics.py only packs those statuses into a DiagnosticArray.

Per epoch, in this order (node and replay alike):

- held events (persisted isolations, restored at configure) go out with the first
  epoch, stamped with its stamp (data time, like every other event);
- each of the epoch's events; then ``~/calibration`` if a calibration ended or was
  loaded (at the first processed epoch out of calibrating);
- ``~/fused_imu`` when the fused rate is finite (NaN with < 3 usable gyros);
- ``~/health`` every ``health_decimation`` epochs (the N-th, 2N-th, ..., counted from 1);
- /diagnostics at once (at most one array per epoch) on an event, a published
  calibration, a mode change, and a change of the WARN flags (llr > warn_fraction * B),
  the latter at most every WARN_REPUBLISH_MIN s of data time: a flip inside that window
  is published at the first epoch after it, so none is lost; with ``periodic`` (the
  replay) also every ``periodic`` s of data time. The node adds its own periodic array
  on a node-clock timer, and one when a gyro goes STALE (node-clock silence).

Decision: the WARN limit runs on data time in both (it was
wall-clock time in the node, and absent in the replay): the same epochs then give the
same arrays in both, and a bag replayed at 4x into the node may publish 4x as often.

Diagnostics levels (first match wins):

Per gyro: ERROR when isolated (the reason in the message; an isolation is the stronger
statement than silence, so it beats STALE); STALE when no message arrived for
``stale_timeout`` s (node clock in the node, data time in the replay; or none ever);
WARN when llr > warn_fraction * B; WARN when its configured noise_std is off the noise
estimated from data by more than 2x (both values in the message; until the next
calibration); OK otherwise.
Per device: the worst of its channels, ERROR > STALE > WARN > OK (the channel order).
Set: ERROR with capability none (no FDI left); STALE when every gyro is stale; ERROR
when a fault was detected but is not isolable, or when the statistics are inconsistent
(more alarms than one fault explains: isolations held until they clear; the reason in
the message); WARN when a gyro is isolated or only detection is left, at low
sensitivity, when the stored calibration could not be used or stored (the reason), or
when a noise_std is off by more than 2x; OK otherwise (calibrating included); the other
conditions' messages appended. A failing event log (a record not written, or the log
found unwritable) makes the set ERROR whatever the rest says, with the reason first:
an isolation that is not on disk is not restored by persist_isolations.

Statuses are named "<prefix>: <gyro>", "<prefix>: device <device>" and "<prefix>: gyro
set", the prefix being the node's name, so diagnostic_aggregator groups them by node and
two FDI nodes (two gyro clusters) on one /diagnostics stay apart. While the node is not
active, :func:`lifecycle_status` is the one status it publishes, under the set's name.

Accelerometers: channels are indexed gyros 0..m-1, then accelerometers
m..m+n-1 (FdiPipeline.push's index; :func:`event_channel`). Each epoch's accelerometer
events follow the gyros' (as the pipeline orders them), their WARN flags join the gyros',
and ``~/health`` / ``~/calibration`` cover both (the outputs publish the accelerometers'
from ``result.accel`` and the accelerometers' Monitor). In /diagnostics a status per
accelerometer channel follows the gyros' (the same levels and messages, against their
own B, noise in m/s^2), the devices span both (a device's gyros, then its
accelerometers) and "<prefix>: accel set" follows the gyro set (the set rules on the
accelerometers' Monitor; the event log's state stays on the gyro set).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Mapping, Protocol, Sequence

from .interface import NODE_NAME

#: DiagnosticStatus levels (diagnostic_msgs/DiagnosticStatus: OK 0, WARN 1, ERROR 2, STALE 3).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
PREFIX = NODE_NAME  # the statuses' prefix: the node's name
#: /diagnostics at once on a WARN flip at most this often, s of data time; isolations,
#: calibrations and mode changes are always at once.
WARN_REPUBLISH_MIN = 0.1
#: The set status WARNs below this test sensitivity (Monitor.sensitivity).
LOW_SENSITIVITY = 0.5
#: Severity of a level for the device status (ERROR > STALE > WARN > OK, as per gyro).
_SEVERITY = {OK: 0, WARN: 1, STALE: 2, ERROR: 3}


def enum_text(value) -> str:
    """Enum (str subclass) or str -> its string value (a core Mode, Capability or reason)."""
    return getattr(value, 'value', value)


# ----------------------------------------------------------------------- state
@dataclass
class SensorState:
    """What is known of one gyro at publication time."""

    llr: float = 0.0
    parity: float = 0.0
    modified_parity: float = 0.0
    samples: int = 0                      # samples received (valid or not)
    rejected: Mapping[str, int] = field(default_factory=dict)   # reason -> count
    active: bool = True
    isolation_reason: str = ''            # "" while active
    last_stamp: float = float('nan')      # stamp of the last sample (s)
    silent_for: float = float('inf')      # s since the last message (inf: never)
    noise_estimate: float = float('nan')  # rad/s, from data at the end of calibration
    noise_std: float = float('nan')       # rad/s, what the test runs on
    noise_configured: float = 0.0         # rad/s, the noise_std parameter (0 = estimate)
    noise_warning: bool = False           # configured off the estimate by more than 2x
    unit: str = 'rad/s'                   # of the noise values: m/s^2 for an accelerometer


@dataclass
class SetState:
    """What is known of the gyro set at publication time."""

    mode: str = 'calibrating'
    capability: str = 'isolation'
    method: str = 'advanced'
    threshold: float = 0.0
    #: "exact" (the designed B) or "bound" (the conservative bound until the design is ready)
    threshold_source: str = 'exact'
    #: the last reconfiguration after an isolation: "prepared" (its set built ahead, off the
    #: data path, and adopted) or "inline" (nothing ready: built in the epoch); "" before any
    reconfiguration: str = ''
    epochs: int = 0
    sensitivity: float = 1.0  # Monitor.sensitivity: < 1 when calibration left X unknown
    fault_detected: bool = False  # latched "detected, not isolable"
    bad_messages: int = 0  # input messages that could not be read
    internal_errors: int = 0  # exceptions caught in the per-message path
    event_log: str = 'off'  # "ok", "off", or why it fails ("" is never used)
    event_log_failures: int = 0  # records (isolations, resets) that did not reach the disk
    persist_isolations: str = 'off'  # "on", "off" or "broken" (an isolation is not on disk)
    incomplete_sets: int = 0  # sets without an active gyro's sample (lost, late, wait over)
    missing_sets: int = 0  # sets of which no sample came at all (gaps in the set stamps)
    inconsistent: bool = False  # Monitor.inconsistent: isolations held back (latched)
    inconsistent_reason: str = ''
    calibration: str = ''  # the stored calibration's status (calibration_file.CalibrationStore)
    calibration_warning: str = ''  # why it was not used / not stored ("" = nothing to say)
    #: the data against the parameters (core/data_check.py): (level 'warn' | 'error', message)
    data_findings: tuple[tuple[str, str], ...] = ()
    refused: str = ''  # why the pipeline refuses to monitor ("" while it monitors)


@dataclass
class Status:
    """
    One DiagnosticStatus, ROS-free.

    Level (OK..STALE), name, hardware_id, message and the key-value pairs in order.
    """

    level: int
    name: str
    hardware_id: str
    message: str
    values: list[tuple[str, str]] = field(default_factory=list)


def sensor_states(monitor, result, samples: Sequence[int], last_stamp: Sequence[float],
                  isolation_reason: Sequence[str], silent_for: Sequence[float],
                  rejected: Sequence[Mapping[str, int]]) -> list[SensorState]:
    """
    One SensorState per sensor from the Monitor and its last EpochResult (None: none yet).

    The rest is what the caller counts (messages, stamps, silence, rejects). The
    accelerometers' Monitor (``config.kind`` "accel") gives them in m/s^2.
    """
    unit = 'm/s^2' if getattr(monitor.config, 'kind', 'gyro') == 'accel' else 'rad/s'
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
            isolation_reason=isolation_reason[i] if not active[i] else '',
            last_stamp=float(last_stamp[i]), silent_for=float(silent_for[i]),
            noise_estimate=float(estimate[i]), noise_std=float(in_use[i]),
            noise_configured=float(configured[i]), noise_warning=name in warned, unit=unit))
    return out


@dataclass
class AccelDiagnostics:
    """
    The accelerometers' part of /diagnostics.

    Their channels (names, the device name of each, their states) and their set (the
    accelerometers' Monitor).
    """

    names: Sequence[str]
    hardware: Sequence[str]
    sensors: Sequence[SensorState]
    state: SetState


def isolation_text(event) -> str:
    """
    Return the reason a sensor is shown isolated with (the event's, and the deciding test's).

    "sprt (block test)" when the low-frequency test decided: its llr and threshold are S and
    B_b, not the per-sample statistic and B.
    """
    reason = enum_text(event.reason)
    return f'{reason} (block test)' if getattr(event, 'test', '') == 'block' else reason


def event_channel(event, m: int) -> int:
    """
    Return the channel index (gyros 0..m-1, accelerometers m..m+n-1) of an event naming a sensor.

    ``sensor_index`` indexes sensor_names, or accel_names for kind "accel".
    """
    return int(event.sensor_index) + (m if getattr(event, 'kind', 'gyro') == 'accel' else 0)


def accel_diagnostics(pipeline, config, result, samples: Sequence[int],
                      last_stamp: Sequence[float], isolation_reason: Sequence[str],
                      silent_for: Sequence[float], rejected: Sequence[Mapping[str, int]],
                      epochs: int) -> AccelDiagnostics | None:
    """
    Build the accelerometers' AccelDiagnostics (None without them).

    From the pipeline, the last gyro EpochResult (its ``accel``) and the caller's per-channel
    counts, given over all m + n channels (gyros first).
    """
    acc = pipeline.accel_monitor
    if acc is None:
        return None
    m = config.m
    devices = config.devices()[1]
    hw = [devices[d] for d in config.accel_devices()]
    sensors = sensor_states(acc, None if result is None else result.accel, samples[m:],
                            last_stamp[m:], isolation_reason[m:], silent_for[m:], rejected[m:])
    return AccelDiagnostics(config.accel_names, hw, sensors,
                            set_state_of(acc, config.method, epochs))


def set_state_of(monitor, method: str, epochs: int, calibration: Any = None, bad_messages: int = 0,
                 internal_errors: int = 0, **counts: Any) -> SetState:
    """
    Return the SetState of the Monitor.

    ``calibration`` a calibration_file.CalibrationStore; ``counts``: the caller's other SetState
    fields (event log, dropped sets).
    """
    inconsistent = bool(monitor.inconsistent)
    return SetState(mode=enum_text(monitor.mode), capability=enum_text(monitor.capability),
                    method=method, threshold=float(monitor.threshold),
                    threshold_source=monitor.threshold_source,
                    reconfiguration=getattr(monitor, 'reconfiguration_source', ''),
                    epochs=int(epochs),
                    sensitivity=monitor.sensitivity, fault_detected=monitor.fault_detected,
                    bad_messages=int(bad_messages), internal_errors=int(internal_errors),
                    inconsistent=inconsistent,
                    inconsistent_reason=monitor.inconsistent_reason if inconsistent else '',
                    calibration=calibration.status if calibration is not None else 'off',
                    calibration_warning=calibration.warning if calibration is not None else '',
                    **counts)


def rejected_counts(pipeline, m: int) -> list[dict[str, int]]:
    """Per sensor: reason -> count, from the pipeline's counters."""
    counts = pipeline.rejected_by_reason  # reason -> (m,) counts
    return [{k: int(v[i]) for k, v in counts.items()} for i in range(m)]


def hardware_ids(config) -> list[str]:
    """
    Return the hardware_id of each channel.

    Its device's name (``FdiConfig.devices()``: device_names, else the topic).
    """
    index, names = config.devices()
    return [names[d] for d in index]


# ------------------------------------------------------------------ statuses
def sensor_level(s: SensorState, threshold: float, warn_fraction: float,
                 stale_timeout: float) -> int:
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


def diagnostic_statuses(names: Sequence[str], hardware: Sequence[str],
                        sensors: Sequence[SensorState], state: SetState, warn_fraction: float,
                        stale_timeout: float, prefix: str = PREFIX,
                        accel: AccelDiagnostics | None = None) -> list[Status]:
    """
    Per gyro (then per accelerometer), per device, then the set (and the accelerometers' set).

    See the module docstring. ``hardware``: the device name of each channel (hardware_ids();
    channels with the same one are one device).
    """
    wf, stale = float(warn_fraction), float(stale_timeout)
    out: list[Status] = []
    levels, messages = _channel_statuses(out, prefix, names, hardware, sensors, state, wf, stale)
    all_names, all_hw, all_sensors = list(names), list(hardware[: len(sensors)]), list(sensors)
    all_levels, all_messages = levels, messages
    if accel is not None:
        a_levels, a_messages = _channel_statuses(out, prefix, accel.names, accel.hardware,
                                                 accel.sensors, accel.state, wf, stale)
        all_names += list(accel.names)
        all_hw += list(accel.hardware[: len(accel.sensors)])
        all_sensors += list(accel.sensors)
        all_levels, all_messages = levels + a_levels, messages + a_messages
    devices: dict[str, list[int]] = {}
    for i, hw in enumerate(all_hw):
        devices.setdefault(hw, []).append(i)
    for hw, channels in devices.items():
        out.append(_device_status(prefix, hw, channels, all_names, all_sensors, all_levels,
                                  all_messages))
    out.append(_set_status(prefix, names, sensors, levels, state))
    if accel is not None:
        out.append(_set_status(prefix, accel.names, accel.sensors, a_levels, accel.state, 'accel'))
    return out


def _channel_statuses(out: list[Status], prefix: str, names: Sequence[str],
                      hardware: Sequence[str], sensors: Sequence[SensorState], state: SetState,
                      wf: float, stale: float) -> tuple[list[int], list[str]]:
    """One status per channel appended to ``out``; their (levels, messages)."""
    levels, messages = [], []
    for name, hw, s in zip(names, hardware, sensors):
        level = sensor_level(s, state.threshold, wf, stale)
        levels.append(level)
        if level == ERROR:
            message = f"isolated ({s.isolation_reason or 'unknown'})"
        elif level == STALE:
            message = ('no message received' if s.silent_for == math.inf
                       else f'no message for {s.silent_for:.1f} s')
        elif level == WARN and _llr_warn(s, state.threshold, wf):
            message = f'llr {s.llr:.3g} above {wf:g} of threshold {state.threshold:.3g}'
        elif level == WARN:
            message = _noise_message(s)
        else:
            message = 'ok'
        messages.append(message)
        rejected_total = sum(s.rejected.values())
        values = [
            ('llr', _f(s.llr)), ('threshold', _f(state.threshold)),
            ('parity', _f(s.parity)), ('modified_parity', _f(s.modified_parity)),
            ('samples', str(s.samples)), ('rejected', str(rejected_total)),
        ]
        values += [(f'rejected_{reason}', str(n)) for reason, n in sorted(s.rejected.items())]
        values += [('active', str(s.active).lower()), ('last_stamp', _f(s.last_stamp, '.9f'))]
        values += [('noise_estimate', _f(s.noise_estimate)), ('noise_std', _f(s.noise_std)),
                   ('noise_configured', _f(s.noise_configured)),
                   ('noise_warning', str(s.noise_warning).lower())]
        if not s.active:
            values.append(('isolation_reason', s.isolation_reason))
        out.append(Status(level, f'{prefix}: {name}', hw, message, values))
    return levels, messages


#: the set status's words per kind of sensor: (plural, what is fused, status name)
_KIND_WORDS = {'gyro': ('gyros', 'fused rate', 'gyro set'),
               'accel': ('accelerometers', 'fused specific force', 'accel set')}


def _set_status(prefix: str, names: Sequence[str], sensors: Sequence[SensorState],
                levels: list[int], st: SetState, kind: str = 'gyro') -> Status:
    """Return the set's status (module docstring) of the gyros or (kind "accel") the accels."""
    plural, fused, status_name = _KIND_WORDS[kind]
    active = sum(1 for s in sensors if s.active)
    isolated = len(sensors) - active
    conditions: list[tuple[int, str]] = []  # (level, message), first = the set's level
    if st.refused:
        conditions.append((ERROR, st.refused))
    findings = [(ERROR if lv == 'error' else WARN, msg) for lv, msg in st.data_findings
                if msg not in st.refused]
    conditions += [c for c in findings if c[0] == ERROR]
    if st.capability == 'none':
        conditions.append((ERROR, f'{active} {plural} active: {fused} only, no FDI'))
    if levels and all(lv == STALE for lv in levels):
        conditions.append((STALE, f'no {plural[:-1]} is publishing'))
    if st.fault_detected:
        conditions.append((ERROR, f'fault detected, not isolable ({active} active)'))
    if st.inconsistent:
        why = st.inconsistent_reason or 'more alarms than one fault explains'
        conditions.append((ERROR, f'inconsistent: {why}; nothing isolated until the statistics '
                                  'clear'))
    if (isolated or st.capability == 'detection_only') and st.capability != 'none':
        conditions.append((WARN, f'{isolated} isolated, {active} active, '
                                 f'capability {st.capability}'))
    if st.sensitivity < LOW_SENSITIVITY:
        conditions.append((WARN, f'sensitivity {st.sensitivity:.2f}: calibration saw too little '
                                 'motion to learn the misalignment; call ~/reset while moving'))
    if st.calibration_warning:
        conditions.append((WARN, st.calibration_warning))
    conditions += [c for c in findings if c[0] == WARN]
    noisy = [n for n, s in zip(names, sensors) if s.noise_warning]
    if noisy:
        conditions.append((WARN, 'noise_std off the estimate by more than 2x on '
                                 + ', '.join(noisy)))
    if conditions:
        level = conditions[0][0]
        message = '; '.join(m for _, m in conditions)
    else:
        level, message = OK, f'{st.mode}, {active} active'
    if st.event_log not in ('ok', 'off'):
        log_msg = (f'event log failing ({st.event_log}): {st.event_log_failures} record(s) '
                   'not on disk')
        if st.persist_isolations == 'broken':
            log_msg += '; persist_isolations broken'
        message = log_msg if level == OK else f'{log_msg}; {message}'
        level = ERROR
    values = [('mode', st.mode), ('active', str(active)), ('capability', st.capability),
              ('method', st.method), ('threshold', _f(st.threshold)),
              ('threshold_source', st.threshold_source),
              ('epochs', str(st.epochs)), ('sensitivity', _f(st.sensitivity, '.3f')),
              ('fault_detected', str(st.fault_detected).lower()),
              ('inconsistent', str(st.inconsistent).lower()),
              ('bad_messages', str(st.bad_messages)),
              ('internal_errors', str(st.internal_errors)),
              ('incomplete_sets', str(st.incomplete_sets)),
              ('missing_sets', str(st.missing_sets)),
              ('event_log', st.event_log), ('event_log_failures', str(st.event_log_failures)),
              ('persist_isolations', st.persist_isolations),
              ('calibration', st.calibration),
              ('data_check', 'refused' if st.refused else
               f'{len(st.data_findings)} finding(s)' if st.data_findings else 'ok')]
    if st.reconfiguration:
        values.append(('reconfiguration', st.reconfiguration))
    if st.inconsistent:
        values.append(('inconsistent_reason', st.inconsistent_reason))
    return Status(level, f'{prefix}: {status_name}', prefix, message, values)


def _noise_message(s: SensorState) -> str:
    u = s.unit
    return (f'noise {s.noise_estimate:.3g} {u} measured, {s.noise_configured:.3g} {u} '
            f'configured: off by more than 2x (the test runs on {s.noise_std:.3g} {u})')


def _device_status(prefix: str, device: str, channels: list[int], names: Sequence[str],
                   sensors: Sequence[SensorState], levels: list[int],
                   messages: list[str]) -> Status:
    """Return the device's status: the worst level of its channels, naming the channels at it."""
    level = max((levels[i] for i in channels), key=_SEVERITY.__getitem__)
    n = len(channels)
    active = sum(1 for i in channels if sensors[i].active)
    if level == OK:
        message = f"ok, {n} channel{'s' if n != 1 else ''}"
    else:
        worst = [i for i in channels if levels[i] == level]
        message = '; '.join(f'{names[i]}: {messages[i]}' for i in worst)
    llr = [sensors[i].llr for i in channels if sensors[i].active]
    values = [('channels', ', '.join(names[i] for i in channels)), ('active', str(active)),
              ('isolated', str(n - active)), ('llr_max', _f(max(llr) if llr else 0.0))]
    return Status(level, f'{prefix}: device {device}', device, message, values)


def lifecycle_status(prefix: str, state: str, error: str = '') -> Status:
    """
    Return the one status while the node is not active, under the set status's name.

    So an aggregator or dashboard that watches the set sees it: WARN unconfigured or inactive
    (no monitoring, nothing fused), ERROR when the last configure or activate failed, with the
    reason (the parameter named first, as ConfigError gives it).
    """
    if error:
        level, message = ERROR, f'{state}: {error}'
    elif state == 'inactive':
        level, message = WARN, 'inactive: not monitoring, nothing published (activate to resume)'
    else:
        level, message = WARN, f'{state}: not monitoring (configure and activate to start)'
    values = [('lifecycle_state', state)]
    if error:
        values.append(('error', error))
    return Status(level, f'{prefix}: gyro set', prefix, message, values)


def _f(x: float, fmt: str = '.6g') -> str:
    return format(float(x), fmt)


# -------------------------------------------------------------------- policy
class Outputs(Protocol):
    """Where OutputPolicy's decisions go: fdi_node's publishers, the replay's MCAP."""

    def fused(self, result) -> None:
        """Publish the epoch's ~/fused_imu."""

    def health(self, result) -> None:
        """Publish the epoch's ~/health, and ~/accel_health of ``result.accel``."""

    def event(self, event, fresh: bool) -> None:
        """Publish ``event``; ``fresh`` is False for a held one (on record already: event log)."""

    def calibration(self, result, source: str) -> None:
        """
        Publish ~/calibration, "loaded" or "calibrated", at the epoch ``result``.

        With accelerometers, ~/accel_calibration too.
        """

    def diagnostics(self, stamp: float) -> None:
        """/diagnostics now (``stamp``: the data time of the epoch that made it due)."""


class OutputPolicy:
    """
    Per-epoch publication decisions (module docstring) and what the diagnostics read of the epochs.

    The epoch count, the last result, each channel's isolation reason (``channels``: the gyros,
    then the accelerometers).

    ``periodic``: /diagnostics also every ``periodic`` s of data time (the replay); None
    when the caller publishes periodically on a clock of its own (the node's timer).
    """

    def __init__(self, m: int, outputs: Outputs, periodic: float | None = None,
                 n: int = 0) -> None:
        self.outputs = outputs
        self.periodic = periodic
        self.epochs = 0
        self.last_result = None
        self._m = m
        self.isolation_reason = [''] * (m + n)
        #: "loaded" / "calibrated": ~/calibration is due at the first monitored epoch
        self.calibration_pending = ''
        #: events published with the first epoch, stamped with it (persisted isolations)
        self.held_events: list = []
        self._mode = None
        self._no_warn = bytes(m)  # the flags with no threshold yet (none set)
        self._no_accel_warn = bytes(n)
        self._warn: bytes | None = None  # WARN flags of the last epoch (None: no epoch yet)
        self._warn_due = False  # a WARN change not published yet (inside the limit)
        self._warn_at = -math.inf  # data time of the last array published on a WARN change
        self._next_periodic = -math.inf

    def restart(self, readmit: bool) -> None:
        """
        Start over after ~/reset (``readmit``: isolations cleared) or ~/calibrate.

        The next epoch is a first one again (mode and WARN flags published afresh).
        """
        if readmit:
            self.isolation_reason = [''] * len(self.isolation_reason)
            self.held_events.clear()  # persisted isolations not published yet: re-admitted
        self.calibration_pending = ''
        self.last_result = None
        self._mode = None
        self._warn = None
        self._warn_due = False

    def handle(self, results, warn_fraction: float, health_decimation: int) -> None:
        """
        Pass the epochs ``results`` (in order) through the policy, to ``outputs``.

        ``warn_fraction`` and ``health_decimation`` are passed per call: both are live parameters
        of the node.
        """
        out = self.outputs
        for r in results:
            diag = False
            if self.held_events:
                held, self.held_events = self.held_events, []
                for ev in held:
                    if ev.sensor_index >= 0:
                        self.isolation_reason[event_channel(ev, self._m)] = isolation_text(ev)
                    out.event(_restamped(ev, r.stamp), False)
                diag = True
            self.epochs += 1
            acc = getattr(r, 'accel', None)
            # the gyros' events, then the accelerometers', as the pipeline orders them
            for ev in (r.events if acc is None else r.events + acc.events):
                if ev.sensor_index >= 0:
                    self.isolation_reason[event_channel(ev, self._m)] = isolation_text(ev)
                out.event(ev, True)
                diag = True
            if self.calibration_pending and r.processed and enum_text(r.mode) != 'calibrating':
                source, self.calibration_pending = self.calibration_pending, ''
                out.calibration(r, source)
                diag = True
            w = r.fused_rate
            if w[0] == w[0]:  # finite fused rate (NaN with < 3 usable gyros)
                out.fused(r)
            if self.epochs % health_decimation == 0:
                out.health(r)
            if r.mode is not self._mode:
                self._mode = r.mode
                diag = True
            self.last_result = r
            thr = r.threshold
            warn = (r.llr > warn_fraction * thr).tobytes() if thr > 0.0 else self._no_warn
            if acc is not None:
                thr = acc.threshold
                warn += ((acc.llr > warn_fraction * thr).tobytes() if thr > 0.0
                         else self._no_accel_warn)
            if warn != self._warn:
                self._warn_due = self._warn is not None  # a first epoch is published anyway
                self._warn = warn
            if self._warn_due and r.stamp - self._warn_at >= WARN_REPUBLISH_MIN:
                self._warn_at = r.stamp
                diag = True
            if self.periodic is not None and r.stamp >= self._next_periodic:
                diag = True
            if diag:
                self._warn_due = False  # the array shows the flags of this epoch
                if self.periodic is not None:
                    self._next_periodic = r.stamp + self.periodic
                out.diagnostics(r.stamp)

    def statuses(self, pipeline, config, samples: Sequence[int], last_stamp: Sequence[float],
                 silent_for: Sequence[float], calibration=None, prefix: str = PREFIX,
                 **set_fields: Any) -> list[Status]:
        """
        /diagnostics now.

        The pipeline's state, this policy's record of the epochs and the caller's counters
        (messages per gyro, last stamps, silence; ``set_fields``: bad_messages, internal_errors,
        the event log's state).
        """
        monitor = pipeline.monitor
        rejected = rejected_counts(pipeline, len(self.isolation_reason))
        sensors = sensor_states(monitor, self.last_result, samples, last_stamp,
                                self.isolation_reason, silent_for, rejected)
        findings = tuple((f.level, f.message) for f in getattr(pipeline, 'data_findings', ()))
        st = set_state_of(monitor, config.method, self.epochs, calibration,
                          incomplete_sets=pipeline.incomplete_sets,
                          missing_sets=pipeline.missing_sets, data_findings=findings,
                          refused=getattr(pipeline, 'refused', ''), **set_fields)
        accel = accel_diagnostics(pipeline, config, self.last_result, samples, last_stamp,
                                  self.isolation_reason, silent_for, rejected, self.epochs)
        return diagnostic_statuses(config.sensor_names, hardware_ids(config), sensors, st,
                                   config.warn_fraction, config.stale_timeout, prefix, accel)


def _restamped(event, stamp: float):
    import dataclasses

    return dataclasses.replace(event, stamp=stamp, onset_stamp=stamp)
