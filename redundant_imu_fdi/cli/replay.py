"""
`redundant-imu-fdi replay BAG`: run a bag through the node's pipeline, offline, no DDS.

The samples of the configured topics go, in bag order, through core.pipeline.FdiPipeline
(the node's own assembly + Monitor), and what the node would publish is serialized with
rclpy from the node's conversion functions (ros/conversions.py, ros/diagnostics.py), when
the node's own output policy (redundant_imu_fdi/output_policy.py) says it would publish.
Written in OUT: summary.json, fdi.mcap (every input topic copied raw, plus
/redundant_imu_fdi/fused_imu, /redundant_imu_fdi/health, /diagnostics,
/redundant_imu_fdi/isolation_events, /redundant_imu_fdi/calibration; with accelerometers
also /redundant_imu_fdi/accel_health and /redundant_imu_fdi/accel_calibration), llr.png and
parity.png (and accel_llr.png with accelerometers).
With --summary-only only summary.json: no message is built or written, and the per-epoch
series is folded into running maxima block by block, so memory does not grow with the log.
With --no-plots the full replay folds it the same way (fdi.mcap is written as it goes): only the
plots need the per-epoch series kept, about 170 bytes an epoch with six gyros.

Decisions where the node's behaviour needs a stand-in offline:

- Time is the stamp time of the bag: /diagnostics is published every diagnostics_period
  of stamp time (and at once on an event, a calibration, a mode change or a WARN flip,
  as the node does: output_policy); a gyro is STALE when its last sample is more than
  stale_timeout of stamp time behind the epoch's.
- Output messages are logged at their header stamp; the copied input keeps its log time.
- No event log is written (that is the running node's job); the events are in
  summary.json and on /redundant_imu_fdi/isolation_events.
- "isolations" lists every event that names a sensor (sprt, timeout, invalid_data,
  persisted, clock); "detections_not_isolable" the detected_not_isolable events and
  "inconsistent" the inconsistent ones (sensor_index -1, nothing isolated).
- Stored calibration (redundant_imu_fdi/calibration_file.py, the node's policy):
  ``--calibration FILE`` is read before the first sample, as the node reads its
  calibration_file at configure (a missing, corrupt, mismatching or stale FILE is an
  error, exit 2: it was asked for; with ``--calibration-fallback`` an unusable one is a
  warning, a WARN in /diagnostics and a fresh calibration, as the node does). The file is
  written at each end of calibration to ``--calibration-out FILE``, else to the parameter
  file's calibration_file unless that is the node's default path: an offline run never
  overwrites the vehicle's own file unless asked to.
  A calibration learned on one log then serves the next log of the same vehicle.
  "rejected_by_reason" counts every assembly reason (core.assembly.REASONS: clock and
  rate included).
- The data checked against the parameters (core/data_check.py): "data_check" in summary.json
  (measured rates, findings naming the parameter, the configured and the measured value, and
  "refused", why nothing was monitored: a rate 2x or more off sample_rate), each finding on
  stderr; a refusal exits 2 after summary.json is written.
- A configured topic absent from the bag or recorded with another type is not read: a
  warning on stderr, and "topics_not_read" in summary.json names it (the sensor, the
  configured type, the types found); that gyro then times out, as it would in the node.
- Accelerometers (accel_*) are read from their topics (an Imu's
  linear_acceleration, a Vector3Stamped's vector) and replayed as the node runs them:
  their events are in "isolations" (and the other lists) like the gyros', each entry
  with its "kind" (gyro / accel; "index" indexes accel_names for accel);
  rejected_by_sensor, noise (m/s^2 for them) and noise_warnings include them by name,
  with their "kind"; "accel_sensors", "accel_threshold", "accel_threshold_final",
  "accel_motion_coefficients", "accel_active_sensors_final" and
  "accel_max_llr_fraction_of_threshold" give their set. accel_llr.png plots their
  statistics.

Speed (at least 5,000 epochs/s with the bag reading, so that a day of logs replays in
minutes): the bag is read once, its
messages copied raw in the pass that yields the samples (so inputs and outputs share
fdi.mcap's chunks; readers order them by log time); with fast_io (the default) fused_imu
and health are patched rclpy-serialized templates (fast_io.FusedImuSerializer /
HealthSerializer) and every record goes through typestore.message_writer. Events and
/diagnostics (rare) are built as message objects and serialized with rclpy.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import hashlib
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from .common import CliError, one_line, progress_bar

from ..interface import NODE_NAME, node_namespace, output_topics

NS = node_namespace(NODE_NAME)
OUTPUT_TOPICS = output_topics(accel=False)
#: with accelerometers: the accelerometers' Monitor, as the node publishes it
ACCEL_OUTPUT_TOPICS = {k: v for k, v in output_topics(accel=True).items()
                       if k not in OUTPUT_TOPICS}


def add_parser(sub) -> None:
    from redundant_imu_fdi.core.methods import METHODS

    p = sub.add_parser(
        'replay',
        help='run a bag through the FDI pipeline; summary, MCAP and plots',
        description=__doc__.strip().splitlines()[0],
    )
    p.add_argument('bag', metavar='BAG', help='rosbag2: .mcap, .db3 or a bag directory')
    p.add_argument(
        '--params', metavar='FILE', help="the node's ROS 2 parameter YAML (/** or node-name key)"
    )
    p.add_argument('--method', choices=METHODS, help="override the parameter file's method")
    p.add_argument(
        '--out', default='out/replay', metavar='DIR', help='output directory (default out/replay)'
    )
    p.add_argument('--no-plots', action='store_true',
                   help='skip llr.png and parity.png (the per-epoch series is then not kept: '
                        'memory does not grow with the log)')
    p.add_argument(
        '--summary-only',
        action='store_true',
        help='write summary.json only (no fdi.mcap, no plots; streams: memory does not grow with '
             'the log)',
    )
    p.add_argument(
        '--calibration',
        metavar='FILE',
        help='stored calibration to start from (monitoring from the first sample if it matches)',
    )
    p.add_argument(
        '--calibration-fallback',
        action='store_true',
        help='with --calibration: if FILE is corrupt, does not match or is stale, warn and '
             'calibrate afresh (default: exit 2, the file was asked for)',
    )
    p.add_argument(
        '--calibration-out',
        metavar='FILE',
        help='store the calibration here at each end of calibration (default: the parameter '
        "file's calibration_file, unless it is the node's default path)",
    )
    p.set_defaults(func=run)


def load_config(params: str | None, method: str | None):
    from redundant_imu_fdi.config import ConfigError, FdiConfig

    from redundant_imu_fdi.ros.names import check_topics

    try:
        cfg = FdiConfig.from_yaml(params) if params else FdiConfig.defaults()
        if method:
            cfg = cfg.replace(method=method)
        check_topics(cfg)  # as the node checks them at configure
    except ConfigError as e:
        raise CliError(f'{params}: {one_line(e)}') from None
    except OSError as e:
        raise CliError(f'{params}: cannot read parameter file ({one_line(e)})') from None
    except Exception as e:  # noqa: BLE001 - YAML syntax errors and the like
        raise CliError(f'{params}: bad parameter file ({one_line(e)})') from None
    for text in cfg.notices():  # as the node warns at configure
        print(f'warning: {text}', file=sys.stderr)
    return cfg


def run(args: argparse.Namespace) -> int:
    cfg = load_config(args.params, args.method)
    try:
        summary = replay(
            args.bag,
            cfg,
            Path(args.out),
            plots=not args.no_plots,
            progress=sys.stderr.isatty(),
            calibration=args.calibration,
            calibration_fallback=args.calibration_fallback,
            calibration_out=args.calibration_out,
            summary_only=args.summary_only,
        )
    except OSError as e:  # OUT failing while written (a full disk): one line, no traceback
        raise CliError(
            f'--out {args.out}: {e.strerror or one_line(e)} ({e.filename or args.out})'
        ) from None
    cal = summary['calibration']
    for text in {
        cal['load_message'] if cal['load_status'] in ('corrupt', 'mismatch', 'stale') else '',
        cal['warning'],
    } - {''}:
        print(f'replay: warning: {text}', file=sys.stderr)
    for f in summary['data_check']['findings']:
        word = 'error' if f['level'] == 'error' else 'warning'
        print(f"replay: {word}: {f['message']}", file=sys.stderr)
    refused = summary['data_check']['refused']
    if refused:
        print(f'replay: error: {refused}; wrote {args.out}/summary.json', file=sys.stderr)
        return 2
    for w in summary['noise_warnings']:
        unit, param = (
            ('m/s^2', 'accel_noise_std') if w['kind'] == 'accel' else ('rad/s', 'noise_std')
        )
        print(
            f"replay: warning: {w['sensor']}: noise {w['estimate']:.3g} {unit} measured, {param} "
            f"{w['configured']:.3g} {unit} configured (off by more than 2x)",
            file=sys.stderr,
        )
    iso = (
        ', '.join(
            f"{e['sensor']} at {e['stamp']:.3f} "
            f"({e['reason']}{', accel' if e['kind'] == 'accel' else ''})"
            for e in summary['isolations']
        )
        or 'none'
    )
    print(f"{summary['epochs']} epochs, {summary['rejected_samples']} rejected samples, method "
          f"{summary['method']}, B = {summary['threshold']:.4g}; isolations: {iso}; "
          f"not isolable: {len(summary['detections_not_isolable'])}; active: "
          f"{', '.join(summary['active_sensors_final'] + summary['accel_active_sensors_final'])}")
    print(f"{summary['epochs_per_second']:.0f} epochs/s; wrote {args.out}/summary.json"
          + ('' if args.summary_only else ', fdi.mcap')
          + ('' if args.no_plots or args.summary_only else ', llr.png, parity.png'
             + (', accel_llr.png' if summary['accel_sensors'] else ''))
          + (f"; calibration stored in {cal['written_to']}" if cal['writes'] else ''))
    return 0


#: Parameters that change how outputs are made, never what: left out of config_digest.
NOT_TUNING = frozenset({'fast_io', 'compiled'})  # how it runs, not what it computes


def config_digest(cfg) -> str:
    """sha256 of the parameters as ROS values (sorted JSON): the same tuning, the same digest."""
    params = {k: v for k, v in cfg.to_ros_parameters().items() if k not in NOT_TUNING}
    text = json.dumps(params, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class _Series:
    """
    Per-epoch arrays for the plots, preallocated from the bag's message count.

    With ``n_accel`` accelerometers their statistic and threshold too (``accel_llr``, ``accel_b``).
    """

    def __init__(self, n: int, m: int, n_accel: int = 0) -> None:
        self.n = 0
        self.t = np.empty(n)
        self.b = np.empty(n)
        self.llr = np.empty((n, m))
        self.parity = np.empty((n, m))
        self.modified = np.empty((n, m))
        self.active = np.empty((n, m), dtype=bool)
        self.n_accel = n_accel
        self._arrays = ('t', 'b', 'llr', 'parity', 'modified', 'active')
        if n_accel:
            self.accel_b = np.empty(n)
            self.accel_llr = np.empty((n, n_accel))
            self.accel_active = np.empty((n, n_accel), dtype=bool)
            self._arrays += ('accel_b', 'accel_llr', 'accel_active')

    def add(self, r) -> None:
        if self.n == self.t.shape[0]:
            for name in self._arrays:
                a = getattr(self, name)
                setattr(self, name, np.concatenate([a, np.empty_like(a)]))
        k = self.n
        self.t[k] = r.stamp
        self.b[k] = r.threshold
        self.llr[k] = r.llr
        self.parity[k] = r.parity
        self.modified[k] = r.modified_parity
        self.active[k] = r.active
        if self.n_accel:
            self.accel_b[k] = r.accel.threshold
            self.accel_llr[k] = r.accel.llr
            self.accel_active[k] = r.accel.active
        self.n = k + 1

    def plotted(self, name: str) -> np.ndarray:
        """
        Series ``name`` (llr, parity, modified, accel_llr) as drawn: NaN where isolated.

        The Monitor reports an isolated sensor as 0; drawn as 0 it would look healthy. The epoch
        that isolated it still carries its value (the statistic over B): the gap starts after it.
        """
        active = (self.accel_active if name.startswith('accel_') else self.active)[: self.n]
        drawn = np.concatenate([active[:1], active[:-1]]) if self.n else active
        return np.where(drawn, getattr(self, name)[: self.n], np.nan)

    def first_last(self) -> tuple[float, float] | None:
        return (float(self.t[0]), float(self.t[self.n - 1])) if self.n else None

    def b0(self) -> float:
        """B of the full set: the first designed one (NaN while the noise is being learned)."""
        return _first_finite(self.b[: self.n], math.nan)

    def llr_max(self) -> np.ndarray:
        return np.max(self.llr[: self.n], axis=0)

    def fraction_max(self) -> np.ndarray:
        """(m,) largest llr / B of each sensor over the epochs with B > 0 (NaN if none)."""
        return _blockwise_fraction_max(self.llr[: self.n], self.b[: self.n])

    def accel_b0(self) -> float:
        """Return the accelerometers' first designed B (NaN without them or before it)."""
        return _first_finite(self.accel_b[: self.n], math.nan) if self.n_accel else math.nan

    def accel_fraction_max(self) -> np.ndarray:
        """(n_accel,) largest llr / B of each accelerometer, as fraction_max."""
        if not self.n_accel:
            return np.zeros(0)
        return _blockwise_fraction_max(self.accel_llr[: self.n], self.accel_b[: self.n])


def prepare_out(out: Path) -> None:
    """
    Make OUT (parents too) and prove it writable before the bag is read.

    A one-line error for a file, a place under a file, or a directory that cannot take files.
    """
    import tempfile

    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except FileExistsError:
        raise CliError(f'--out {out}: exists and is not a directory') from None
    except OSError as e:
        raise CliError(f'--out {out}: cannot write there ({e.strerror or one_line(e)})') from None


def topics_not_read(cfg, types: dict[str, set[str]],
                    counts: dict[str, int] | None = None) -> list[dict[str, Any]]:
    """
    Configure topics the replay cannot read.

    Absent from the bag, recorded with another message type (their samples would be misread; the
    node's DDS never matches them either), or recorded without a single message (a connection and
    no data: an IMU declared and never logged); ``counts``: topic -> messages. One entry per
    sensor: its gyro will time out.
    """
    from redundant_imu_fdi.bag.typestore import TYPE_ALIASES

    out = []
    for name, topic, kind in zip(
        cfg.sensor_names + cfg.accel_names,
        cfg.sensor_topics + cfg.accel_topics,
        cfg.sensor_types + cfg.accel_types,
    ):
        want = TYPE_ALIASES.get(kind, kind)
        found = sorted(types.get(topic, ()))
        if want not in found:
            out.append(
                {'sensor': name, 'topic': topic, 'configured': want, 'found': found or None}
            )
        elif counts is not None and counts.get(topic, 0) == 0:
            out.append({'sensor': name, 'topic': topic, 'configured': want, 'found': found,
                        'messages': 0})
    return out


def _fraction_max(llr: np.ndarray, b: np.ndarray) -> np.ndarray:
    k = b > 0
    if not np.any(k):
        return np.full(llr.shape[1], np.nan)
    return np.max(llr[k] / b[k, None], axis=0)


def _blockwise_fraction_max(llr: np.ndarray, b: np.ndarray) -> np.ndarray:
    """
    :func:`_fraction_max` over ``_Peaks.BLOCK`` rows at a time, the blocks' maxima by fmax.

    The fold of _Peaks (the same figure as --summary-only); the whole series at once would hold
    two (n, m) temporaries (llr[k] and llr[k] / B) at the summary, a peak that grows with the log.
    """
    out = np.full(llr.shape[1], np.nan)
    for i in range(0, b.shape[0], _Peaks.BLOCK):
        out = np.fmax(out, _fraction_max(llr[i:i + _Peaks.BLOCK], b[i:i + _Peaks.BLOCK]))
    return out


class _Peaks(_Series):
    """
    What the summary needs of the series, in bounded memory (--summary-only).

    Epochs go into a block of BLOCK rows (the same per-epoch cost as _Series.add), each full block
    is folded into the running maxima.
    """

    BLOCK = 4096

    def __init__(self, n: int, m: int, n_accel: int = 0) -> None:
        super().__init__(self.BLOCK, m, n_accel)
        self.total = 0
        self.first: float | None = None
        self.last = math.nan
        self._b0 = math.nan
        self._llr = np.full(m, -np.inf)
        self._frac = np.full(m, np.nan)
        self._accel_b0 = math.nan
        self._accel_frac = np.full(n_accel, np.nan)

    def add(self, r) -> None:
        if self.n == self.BLOCK:
            self._fold()
        super().add(r)

    def _fold(self) -> None:
        n = self.n
        if not n:
            return
        if self.first is None:
            self.first = float(self.t[0])
        if self._b0 != self._b0:
            self._b0 = _first_finite(self.b[:n], math.nan)
        np.maximum(self._llr, np.max(self.llr[:n], axis=0), out=self._llr)
        self._frac = np.fmax(self._frac, _fraction_max(self.llr[:n], self.b[:n]))
        if self.n_accel:
            if self._accel_b0 != self._accel_b0:
                self._accel_b0 = _first_finite(self.accel_b[:n], math.nan)
            self._accel_frac = np.fmax(
                self._accel_frac, _fraction_max(self.accel_llr[:n], self.accel_b[:n])
            )
        self.last = float(self.t[n - 1])
        self.total += n
        self.n = 0

    def first_last(self) -> tuple[float, float] | None:
        self._fold()
        return (self.first, self.last) if self.total else None

    def b0(self) -> float:
        self._fold()
        return self._b0

    def llr_max(self) -> np.ndarray:
        self._fold()
        return self._llr.copy()

    def fraction_max(self) -> np.ndarray:
        self._fold()
        return self._frac.copy()

    def accel_b0(self) -> float:
        self._fold()
        return self._accel_b0

    def accel_fraction_max(self) -> np.ndarray:
        self._fold()
        return self._accel_frac.copy()

    @property
    def epochs(self) -> int:
        return self.total + self.n


@dataclass
class BagOverview:
    """
    The bag's connections, read once and handed down.

    For the raw copy (their definitions), topics_not_read (the types recorded per topic) and the
    progress bar (message counts).
    """

    connections: list
    types: dict[str, set[str]]

    @property
    def counts(self) -> dict[str, int]:
        """Return topic -> messages recorded on it (every connection of the topic)."""
        out: dict[str, int] = {}
        for c in self.connections:
            out[c.topic] = out.get(c.topic, 0) + int(c.msgcount)
        return out

    @classmethod
    def of(cls, connections) -> 'BagOverview':
        """Return the overview of a bag's connections (bag.reader.BagSource.connections)."""
        conns = list(connections)
        types: dict[str, set[str]] = {}
        for c in conns:
            types.setdefault(c.topic, set()).add(c.msgtype)
        return cls(conns, types)

    def inputs(self) -> list:
        """Return the connections to copy: all but a replay's own outputs (they are redone)."""
        return [c for c in self.connections
                if c.topic not in OUTPUT_TOPICS and c.topic not in ACCEL_OUTPUT_TOPICS]

    def count(self, topics) -> int:
        """Return the messages on ``topics`` (each topic once) among the inputs."""
        wanted = set(topics)
        return sum(int(c.msgcount) for c in self.inputs() if c.topic in wanted)

    def total(self) -> int:
        """Return every message of the bag (the summary-only progress bar)."""
        return sum(int(c.msgcount) for c in self.connections)


def _input_connections(overview: BagOverview, writer, store) -> dict[int, Any]:
    """Return input connection id -> its copy in ``writer`` (the raw copy of the inputs)."""
    conns: dict[int, Any] = {}
    for c in overview.inputs():
        try:
            conns[c.id] = writer.add_connection(
                c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest
            )
        except Exception:  # noqa: BLE001 - no definition stored: take the typestore's
            conns[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=store)
    return conns


def calibration_target(cfg, calibration_out: str | None) -> str:
    """
    Where the replay stores its calibration (module docstring).

    ``calibration_out``, else the parameters' calibration_file unless it is the node's default
    path.
    """
    import os

    from redundant_imu_fdi.config import FdiConfig

    if calibration_out is not None:
        return calibration_out
    default = os.path.expanduser(FdiConfig.defaults().calibration_file)
    path = cfg.calibration_file
    return '' if not path or os.path.expanduser(path) == default else path


def replay(bag: str | Path, cfg, out: Path, plots: bool = True, progress: bool = False,
           calibration: str | None = None, calibration_out: str | None = None,
           summary_only: bool = False,
           calibration_fallback: bool = False) -> dict[str, Any]:
    """
    Replay ``bag`` with config ``cfg`` into ``out``; returns the summary (also summary.json).

    ``calibration``: a stored calibration to start from (unusable: exit 2, unless
    ``calibration_fallback``); ``calibration_out``: where to store it (see
    :func:`calibration_target`).
    """
    return run_replay(bag, cfg, out, plots=plots, progress=progress, calibration=calibration,
                      calibration_out=calibration_out, summary_only=summary_only,
                      calibration_fallback=calibration_fallback).summary


@dataclass
class ReplayRun:
    """
    What a replay leaves.

    Its summary, the pipeline at the end (monitor state: noise estimates, active set) and the
    series (or its maxima: summary_only, or a full replay without plots nor keep_series).
    """

    summary: dict[str, Any]
    pipeline: Any
    series: _Series


def run_replay(bag: str | Path, cfg, out: Path, plots: bool = True, progress: bool = False,
               calibration: str | None = None, calibration_out: str | None = None,
               summary_only: bool = False, calibration_fallback: bool = False,
               keep_series: bool = False) -> ReplayRun:
    """
    Run :func:`replay`, returning the pipeline and the series too.

    Fleet reads the monitor's noise estimates. ``summary_only``: summary.json alone, streamed
    (no fdi.mcap, no plots). Set-up (OUT, the bag's samples, the session, a stored calibration),
    one pass, then the summary and the plots. The full pass keeps the per-epoch series
    (_Series, it grows with the log) for the plots or with ``keep_series``, else only its maxima
    (_Peaks, bounded).
    """
    bag = Path(bag)
    t_setup = time.perf_counter()
    prepare_out(out)
    tee = None if summary_only else _Tee()
    with _open_source(bag, cfg) as source:  # the bag opened once, for everything below
        samples = source.samples(tee)
        overview = BagOverview.of(source.connections)
        session = _session(cfg, None if summary_only else _McapOutputs(), summary_only,
                           calibration_target(cfg, calibration_out))
        loaded = _load_calibration(session, calibration, calibration_fallback)
        t_start = time.perf_counter()  # after the pipeline's set-up (threshold design)
        if summary_only:
            run = _summary_only_pass(bag, cfg, session, samples, t_start, progress, source,
                                     overview)
        else:
            run = _full_pass(bag, cfg, session, samples, tee, out, t_start, overview,
                             plots or keep_series)
    s = run.summary
    s['first_epoch_mode'] = run.first_mode
    s['calibration'] = _calibration_summary(session.calibration, calibration, loaded)
    s['setup_s'] = t_start - t_setup
    s['topics_not_read'] = run.not_read
    _save_roots()
    (out / 'summary.json').write_text(json.dumps(s, indent=1, default=_json_default) + '\n')
    if plots and not summary_only:
        _plots(out, run.series, list(cfg.sensor_names), session.outputs.events, cfg)
    return ReplayRun(s, session.pipeline, run.series)


def _open_source(bag: Path, cfg):
    """
    Open the bag once for the replay (bag.reader.BagSource), every configured channel planned.

    Its connections, plan, samples and reader serve the whole run; the caller closes it.
    """
    from redundant_imu_fdi.bag.reader import BagError, BagSource

    try:
        return BagSource(
            bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields,
            accel=(cfg.accel_topics, cfg.accel_types, cfg.accel_fields) if cfg.n_accel else None,
        )
    except BagError as e:
        raise CliError(one_line(e)) from None


def _load_calibration(session, calibration: str | None, fallback: bool = False):
    """
    Load ``--calibration FILE`` into the session (None without it).

    A missing FILE fails; so does a corrupt, mismatching or stale one unless ``fallback``
    (then the session calibrates afresh, as the node does): the file was asked for.
    """
    if not calibration:
        return None
    loaded = session.load_calibration(calibration)  # both Monitors
    if loaded.status == 'none':
        raise CliError(f'--calibration {calibration}: no such file')
    if loaded.status in ('corrupt', 'mismatch', 'stale') and not fallback:
        why = loaded.message.removesuffix('; calibrating afresh')
        raise CliError(f'--calibration {calibration}: {why} (--calibration-fallback '
                       'calibrates afresh instead)')
    return loaded


def _calibration_summary(store, calibration: str | None, loaded) -> dict[str, Any]:
    """Return summary.json's "calibration": what was loaded, where it is stored, its status."""
    return {
        'loaded_from': calibration,
        'load_status': loaded.status if loaded is not None else None,
        'load_message': loaded.message if loaded is not None else None,
        'written_to': str(store.path) if store.path is not None else None,
        'writes': store.saved,
        'status': store.status,
        'warning': store.warning,
    }


@dataclass
class _Pass:
    """What one pass over the bag leaves: the summary so far, the series, its first mode."""

    summary: dict[str, Any]
    series: Any
    first_mode: str | None
    not_read: list[dict[str, Any]]


def _summary_only_pass(bag, cfg, session, samples, t_start: float, progress: bool, source,
                       overview: 'BagOverview') -> _Pass:
    """
    Run the pass of --summary-only: no output message, the epochs folded into running maxima.

    The compiled batch pass (fast/replay.py) with ``compiled`` on (accelerometers too), else the
    per-sample loop; both read the bag through ``source`` (bag.reader.BagSource, opened once).
    """
    total = overview.total() if progress else 0
    if session.compiled:
        from redundant_imu_fdi.fast import replay as fast_replay

        summary, series, first_mode = fast_replay.summary_only(
            bag, cfg, session, samples, t_start, _Peaks, _summary, source, total)
    else:
        summary, series, first_mode = _summary_only(bag, cfg, session, samples, t_start, total)
    not_read = topics_not_read(cfg, overview.types, overview.counts)
    _warn_not_read(not_read)
    return _Pass(summary, series, first_mode, not_read)


def _full_pass(bag, cfg, session, samples, tee: '_Tee', out: Path, t_start: float,
               overview: 'BagOverview', keep_series: bool = True) -> _Pass:
    """
    Run the full pass: fdi.mcap with the inputs copied raw and the session's outputs.

    ``keep_series``: every epoch's row kept for the plots (_Series), else folded into the
    summary's maxima block by block (_Peaks: bounded memory, the same summary).

    The copy is made in the pass that reads the samples (``tee``), so inputs and outputs share
    fdi.mcap's chunks.
    """
    from redundant_imu_fdi.bag.reader import BagError
    from redundant_imu_fdi.bag.typestore import open_writer, typestore
    from redundant_imu_fdi.ros.conversions import enum_text

    not_read = topics_not_read(cfg, overview.types, overview.counts)
    _warn_not_read(not_read)
    outputs = session.outputs
    channels = cfg.sensor_topics + cfg.accel_topics
    with open_writer(out / 'fdi.mcap', 'mcap', overwrite=True) as writer:
        copy_to = _input_connections(overview, writer, typestore())
        outputs.start(writer, cfg)
        write = outputs.write

        def copy(conn, log_ns: int, data) -> None:
            # the input copied raw in the pass that reads it (log time kept)
            w = copy_to.get(conn.id)
            if w is not None:
                write(w, log_ns, data)
        n_est = max([overview.count([t]) for t in channels] + [16]) + 16
        series = (_Series if keep_series else _Peaks)(n_est, cfg.m, cfg.n_accel)
        first_mode: list[str] = []

        def on_results(results) -> None:
            if not first_mode:
                first_mode.append(enum_text(results[0].mode))
            for r in results:
                series.add(r)

        session.on_results = on_results
        tee.target = copy
        bar = progress_bar(overview.count(channels), 'replay', 'msg')
        try:
            session.feed(samples, progress=bar.update)
        except BagError as e:
            raise CliError(one_line(e)) from None
        finally:
            bar.close()
    elapsed = time.perf_counter() - t_start
    summary = _summary(bag, cfg, session.pipeline, outputs.events, session.epochs, series,
                       elapsed)
    return _Pass(summary, series, first_mode[0] if first_mode else None, not_read)


def _save_roots() -> None:
    """Keep the run's threshold roots (threshold_cache): offline every design was waited for."""
    from redundant_imu_fdi import threshold_cache

    threshold_cache.save()


def _warn_not_read(not_read: list[dict[str, Any]]) -> None:
    """One stderr line per configured topic the replay cannot read."""
    for d in not_read:
        if d.get('messages') == 0:
            found = 'recorded without a message'
        elif d['found']:
            found = f"recorded as {', '.join(d['found'])}"
        else:
            found = 'not in the bag'
        print(f"replay: warning: {d['topic']} ({d['sensor']}) is {found}, configured "
              f"{d['configured']}: not read, {d['sensor']} will time out", file=sys.stderr)


def _session(cfg, outputs, summary_only: bool, calibration_file: str):
    """
    Build the replay's FdiSession: no event log, calibrations stored in the foreground.

    /diagnostics every diagnostics_period of data time; a pipeline error stops the run (an offline
    run has no one to keep alive).
    """
    from redundant_imu_fdi.session import FdiSession

    if cfg.compiled:  # the kernels, the MCAP block reader and the typestore, loaded once
        from redundant_imu_fdi.fast import replay as fast_replay

        fast_replay.prepare()
    try:
        return FdiSession(cfg, outputs, event_log=False, calibration_file=calibration_file,
                          periodic=cfg.diagnostics_period, background_save=False, guard=False,
                          compiled_as='replay --summary-only' if summary_only else 'replay')
    except ValueError as e:
        raise CliError(f'parameters: {one_line(e)}') from None


class _McapOutputs:
    """
    The session's outputs as fdi.mcap records at the messages' header stamps.

    :meth:`start` adds the output connections once the writer is open; the events are kept for the
    summary. Log lines are dropped: the summary and run() report what the node would log.
    """

    def __init__(self) -> None:
        self.events: list = []
        self.write = None
        self._c: dict[str, Any] = {}
        self._messages = None

    def start(self, writer, cfg) -> None:
        from redundant_imu_fdi.bag.typestore import message_writer, typestore
        from redundant_imu_fdi.interface import ACCEL_OUTPUTS, DIAGNOSTICS_TOPIC, OUTPUTS
        from redundant_imu_fdi.ros.outputs import OutputMessages

        types = typestore()
        topics = {**OUTPUT_TOPICS, **(ACCEL_OUTPUT_TOPICS if cfg.n_accel else {})}
        conns = {topic: writer.add_connection(topic, mt, typestore=types)
                 for topic, mt in topics.items()}
        # by ~/ name, as OutputMessages names them
        self._c = {name: conns[f'{NS}/{name}'] for name in {**OUTPUTS, **ACCEL_OUTPUTS}
                   if f'{NS}/{name}' in conns}
        self._c['diagnostics'] = conns[DIAGNOSTICS_TOPIC]
        self.write = message_writer(writer)
        self._messages = OutputMessages(cfg, serialized=True)

    def fused(self, r) -> None:
        self.write(self._c['fused_imu'], _ns(r.stamp), self._messages.fused(r))

    def health(self, r) -> None:
        self.write(self._c['health'], _ns(r.stamp), self._messages.health(r))
        if r.accel is not None:  # the accelerometers' Monitor, as the node's ~/accel_health
            self.write(self._c['accel_health'], _ns(r.stamp),
                       self._messages.accel_health(r.accel))

    def event(self, ev) -> None:
        self.events.append(ev)
        self.write(self._c['isolation_events'], _ns(ev.stamp), self._messages.event(ev))

    def calibration(self, r, source: str, path: str, monitors) -> None:
        for name, data in self._messages.calibrations(r, source, path, monitors):
            self.write(self._c[name], _ns(r.stamp), data)

    def diagnostics(self, stamp: float, statuses) -> None:
        self.write(self._c['diagnostics'], _ns(stamp), self._messages.diagnostics(stamp, statuses))

    def log(self, level: str, text: str) -> None:
        pass


def _summary_only(bag, cfg, session, samples, t_start: float, total: int = 0) -> tuple:
    """
    Run the replay without output messages: (summary, series, first epoch's mode).

    The same session (no outputs: no policy, no message), its epochs folded into the summary's
    maxima (_Peaks); the same summary as the full pass (calibration stored too). ``total``:
    messages for the progress bar (0 = none).
    """
    from redundant_imu_fdi.bag.reader import BagError
    from redundant_imu_fdi.ros.conversions import enum_text

    series = _Peaks(0, cfg.m, cfg.n_accel)
    events: list = []
    add = series.add
    first_mode: list[str] = []

    def on_results(results) -> None:
        if not first_mode:
            first_mode.append(enum_text(results[0].mode))
        for r in results:
            add(r)
            if r.events:
                events.extend(r.events)
            if r.accel is not None and r.accel.events:
                events.extend(r.accel.events)

    session.on_results = on_results
    bar = progress_bar(total, 'replay', 'msg')
    try:
        session.feed(samples, progress=bar.update)
    except BagError as e:
        raise CliError(one_line(e)) from None
    finally:
        bar.close()
    elapsed = time.perf_counter() - t_start
    summary = _summary(bag, cfg, session.pipeline, events, series.epochs, series, elapsed)
    return summary, series, first_mode[0] if first_mode else None


class _Tee:
    """read_samples' tee, pointed at the copy once the writer is open."""

    target = None

    def __call__(self, conn, log_ns: int, data) -> None:
        self.target(conn, log_ns, data)


def _ns(stamp: float) -> int:
    return int(round(stamp * 1e9)) if stamp == stamp and stamp > 0 else 0


def _rejected(pipeline, m: int) -> list[dict[str, int]]:
    """Per sensor: reason -> count, from the pipeline's counters (as the node reads them)."""
    counts = getattr(pipeline, 'rejected_by_reason', None)
    if counts is None:
        return [{} for _ in range(m)]
    if isinstance(counts, dict):
        return [{k: int(v[i]) for k, v in counts.items()} for i in range(m)]
    return [dict(counts[i]) for i in range(m)]


def _finite(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _rejections(pipeline, names: list[str]) -> tuple[list[dict[str, int]], dict[str, int]]:
    """Return the rejected samples per sensor (reason -> count) and their sums per reason."""
    per_sensor = _rejected(pipeline, len(names))
    by_reason: dict[str, int] = {}
    for d in per_sensor:
        for k, v in d.items():
            by_reason[k] = by_reason.get(k, 0) + int(v)
    return per_sensor, by_reason


def _events_by_kind(events) -> tuple[list[dict], list[dict], list[dict]]:
    """Return the events as JSON rows: (isolations, detections not isolable, inconsistent)."""
    from redundant_imu_fdi.ros.conversions import enum_text

    isolations, not_isolable, inconsistent = [], [], []
    for ev in events:
        d = {
            'sensor': ev.sensor_name if ev.sensor_index >= 0 else None,
            'index': int(ev.sensor_index),
            'kind': ev.kind,
            'stamp': float(ev.stamp),
            'reason': enum_text(ev.reason),
            'llr': _finite(ev.llr),
            'threshold': _finite(ev.threshold),
            'threshold_source': ev.threshold_source,
            'test': ev.test,
            'onset_stamp': _finite(ev.onset_stamp),
            'active_sensors': list(ev.active_sensors),
            'capability': enum_text(ev.capability),
        }
        if ev.sensor_index >= 0:
            isolations.append(d)
        else:
            (inconsistent if enum_text(ev.reason) == 'inconsistent' else not_isolable).append(d)
    return isolations, not_isolable, inconsistent


def _noise(monitor, acc) -> dict[str, dict[str, Any]]:
    """Return per sensor the noise estimated from data, in use by the test, and configured."""
    noise = {}
    for mon, kind in ((monitor, 'gyro'), (acc, 'accel')):
        if mon is not None:
            conf = mon.config.noise_std
            noise.update(
                {
                    n: {
                        'estimate': _finite(mon.noise_estimate[i]),
                        'in_use': _finite(mon.noise_std[i]),
                        'configured': float(conf[i]),
                        'kind': kind,
                    }
                    for i, n in enumerate(mon.names)
                }
            )
    return noise


def _accel_summary(cfg, acc, series, first_last) -> dict[str, Any]:
    """Return the accelerometer Monitor's keys of the summary (gyros only: empty / None)."""
    accel: dict[str, Any] = {
        'accel_sensors': list(cfg.accel_names),
        'accel_threshold': None, 'accel_threshold_final': None, 'accel_motion_coefficients': None,
        'accel_active_sensors_final': [], 'accel_max_llr_fraction_of_threshold': None}
    if acc is not None:
        a_w, a_a = acc.motion_coefficients
        frac = series.accel_fraction_max()
        accel.update(
            {
                'accel_threshold': _finite(
                    _first_finite(np.array([series.accel_b0()]), float(acc.threshold))
                ),
                'accel_threshold_final': _finite(acc.threshold),
                'accel_motion_coefficients': {'c_w': a_w, 'c_a': a_a},  # (m/s^2) per (m/s^2); s
                'accel_active_sensors_final': [
                    n for n, a in zip(cfg.accel_names, acc.active) if a
                ],
                'accel_max_llr_fraction_of_threshold': (
                    _finite(np.nanmax(frac)) if first_last and np.isfinite(frac).any() else None
                ),
            }
        )
    return accel


def _summary(bag, cfg, pipeline, events, epochs, series, elapsed) -> dict[str, Any]:
    """
    Return the replay's summary.json: the run's configuration, events, noise, rejections.

    The same keys for the full and the summary-only pass; ``series``: the running maxima.
    """
    all_names = cfg.sensor_names + cfg.accel_names  # unique over both (FdiConfig)
    per_sensor, by_reason = _rejections(pipeline, all_names)
    isolations, not_isolable, inconsistent = _events_by_kind(events)
    monitor, acc = pipeline.monitor, pipeline.accel_monitor
    noise = _noise(monitor, acc)
    c_w, c_a = monitor.motion_coefficients
    fl = series.first_last()
    frac = series.fraction_max() if fl else np.zeros(0)
    gyro_frac = _finite(np.nanmax(frac)) if np.isfinite(frac).any() else None
    accel = _accel_summary(cfg, acc, series, fl)
    return {
        'bag': str(bag),
        'method': cfg.method,
        'compensation': cfg.compensation,
        # B of the full set: the first designed one (NaN while the noise is being learned)
        'threshold': _first_finite(np.array([series.b0()]), float(monitor.threshold)),
        'threshold_final': float(monitor.threshold),  # B of the set left (reconfigured)
        'config_digest': config_digest(cfg),
        'sensors': list(cfg.sensor_names),
        'epochs': int(epochs),
        'first_stamp': _finite(fl[0]) if fl else None,
        'last_stamp': _finite(fl[1]) if fl else None,
        'rejected_samples': int(sum(by_reason.values())),
        'rejected_by_reason': by_reason,
        'rejected_by_sensor': dict(zip(all_names, per_sensor)),
        'incomplete_sets': int(pipeline.incomplete_sets),  # an active gyro's sample absent
        'missing_sets': int(pipeline.missing_sets),  # no sample at all (gaps in the set stamps)
        'isolations': isolations,
        'detections_not_isolable': not_isolable,
        'inconsistent': inconsistent,
        # per sensor (gyros rad/s, accelerometers m/s^2): estimated from data, in use by
        # the test, configured (0 = estimate)
        'noise': noise,
        'noise_warnings': [
            {'sensor': n, 'configured': c, 'estimate': e, 'kind': mon.config.kind}
            for mon in (monitor, acc)
            if mon is not None
            for n, c, e in mon.noise_warnings
        ],
        'motion_coefficients': {'c_w': c_w, 'c_a': c_a},  # rad/s per rad/s; s
        # the data against the parameters (core/data_check.py): rates from the stamps, the
        # mounting from the calibration; "refused": why no epoch was monitored (or null)
        'data_check': data_check(pipeline, all_names),
        'active_sensors_final': [n for n, a in zip(cfg.sensor_names, monitor.active) if a],
        # each epoch's llr over that epoch's B: the epochs that decided an isolation count
        # (the final B is another set's, after the reconfiguration)
        'max_llr_fraction_of_threshold': gyro_frac,
        **accel,  # the accelerometers' set (gyros only: empty / None)
        'elapsed_s': elapsed,  # bag copy + reading + pipeline + messages, after set-up
        'epochs_per_second': epochs / elapsed if elapsed > 0 else 0.0,
    }


def data_check(pipeline, names) -> dict[str, Any]:
    """Return summary.json's data_check: measured rates (Hz; null: too few), findings, refusal."""
    return {
        'measured_rates': {n: _finite(round(float(r), 3)) for n, r in
                           zip(names, pipeline.measured_rates)},
        'findings': [f.as_dict() for f in pipeline.data_findings],
        'refused': pipeline.refused or None,
    }


def _json_default(o: object):
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(type(o))


def _plots(out: Path, s: _Series, names, events, cfg) -> None:
    from .plots import plot_llr, plot_parity

    n = s.n
    t = s.t[:n]
    t0 = float(t[0]) if n else 0.0

    def marks(kind: str) -> list[tuple[float, str]]:
        return [(ev.stamp - t0, f"{ev.sensor_name or 'not isolable'} ({ev.reason})")
                for ev in events if ev.kind == kind]

    def faulty(kind: str) -> list[int]:
        return [int(ev.sensor_index) for ev in events if ev.kind == kind and ev.sensor_index >= 0]

    plot_llr(out / 'llr.png', t - t0, s.plotted('llr'), s.b[:n], names, events=marks('gyro'),
             highlight=faulty('gyro'),
             title=f'LLR per sensor, method {cfg.method} (t = 0 at stamp {t0:.3f} s)')
    if s.n_accel:
        plot_llr(
            out / 'accel_llr.png',
            t - t0,
            s.plotted('accel_llr'),
            s.accel_b[:n],
            cfg.accel_names,
            events=marks('accel'),
            highlight=faulty('accel'),
            title=f'LLR per accelerometer, method {cfg.method} (t = 0 at stamp {t0:.3f} s)',
        )
    plot_parity(out / 'parity.png', t - t0, s.plotted('parity'), s.plotted('modified'), names,
                title=f'raw and {cfg.compensation} parity (t = 0 at stamp {t0:.3f} s)',
                modified_label=f'{cfg.compensation} parity', events=marks('gyro'))


def _first_finite(values: np.ndarray, default: float) -> float:
    finite = values[np.isfinite(values)]
    return float(finite[0]) if finite.size else default
