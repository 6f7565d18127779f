"""
`redundant-imu-fdi realdata REC...`.

Run recordings of real IMUs through the offline pipeline and print, per recording, what the FDI
made of them.

REC is a recording in an importable format (a MIMU4444 data.bin, see formats/), read directly (no
bag), or a bag written by `import` (its OUT.params.yaml is read from beside it). The parameters are
those `import` writes (channels, topics, mounting, rate, saturation), updated by the ``--params``
YAML (a ROS 2 parameter file, or a plain mapping) and then by each ``--set NAME=VALUE`` (e.g.
``--set noise_std=3.49e-3``). The samples go in stamp order through the session's pipeline,
assembled in blocks by the compiled assembler where numba is available (:func:`feed_blocks`: the
sets and epochs of the session's push loop, session.FdiSession.feed, which runs without numba),
as in `replay` (no output bag, no plots; no stored calibration
unless asked: ``--calibration-out FILE`` stores the calibration at its end, ``--calibration
FILE`` starts from a stored one, monitoring from the first sample; a FILE that does not load
is an error, as in `replay`).

Printed per recording (``--json``: a JSON list instead): epochs; isolations (channel,
recording time, reason); events without a sensor; the largest statistic over the
threshold B per channel after calibration (max of llr / B over the epochs not
calibrating: >= 1 on a channel is an alarm); the samples rejected as saturated.

``--inject CHANNEL:KIND:ONSET:SIZE`` (repeatable) adds a fault to one channel before the
pipeline: CHANNEL a name (imu3_gx, or an accelerometer: imu3_ax) or an index (gyros
0..m-1, then accelerometers), KIND ``bias`` (SIZE rad/s, m/s^2 for an accelerometer),
``ramp`` (SIZE per s), ``stuck`` (the output frozen at its value at ONSET; SIZE
unused) or ``noise`` (white Gaussian noise of std SIZE added, seeded), ONSET s of
recording time. A sample at or over its saturation limit keeps its value (a clipped
reading stays clipped). The line then gives the delay from the onset to the first
isolation of that channel.

Accelerometers: when the parameters have ``accel_names`` (``import`` writes
them for a recording with accelerometers and positions, the MIMU4444's), their channels
go through the pipeline too, and the result has the same figures for them under
``accel_*`` keys (isolations, events, largest statistic over B, noise estimates, motion
coefficients, the epochs held for want of a fused gyro rate).

``--series DIR`` writes DIR/<name>.npz per recording (t, llr / B, fused rate, mode) for
plots. Times are recording time: stamp - stamp0 (the import's 1700000000 s).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import math
from pathlib import Path
import time
from typing import Any, Callable, Iterator

import numpy as np

from .common import CliError, one_line, progress_bar
from ..interface import NODE_NAME

INJECT_KINDS = ('bias', 'ramp', 'stuck', 'noise')
#: seed of the white noise a ``noise`` injection adds (reproducible runs)
NOISE_SEED = 2026
#: samples per block of the block feed (and per progress step)
BLOCK = 8192


@dataclass(frozen=True)
class Injection:
    channel: int
    kind: str  # bias: + size from onset; ramp: + size * (t - onset); stuck; noise: + N(0, size^2)
    onset: float  # s of recording time
    size: float  # rad/s, or rad/s per s

    def describe(self, names, m: int | None = None) -> str:
        unit = 'm/s^2' if m is not None and self.channel >= m else 'rad/s'
        unit = unit + '/s' if self.kind == 'ramp' else unit
        return f'{self.kind} {self.size:g} {unit} on {names[self.channel]} from {self.onset:g} s'


def add_parser(sub) -> None:
    from redundant_imu_fdi.core.methods import METHODS
    from redundant_imu_fdi.formats import FORMATS

    p = sub.add_parser(
        'realdata',
        help='evaluate the FDI on real recordings (data.bin or imported bags)',
        description=__doc__.strip().splitlines()[0],
        epilog=__doc__.split('\n\n', 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        'recordings',
        nargs='+',
        metavar='REC',
        help='data.bin (any importable format) or an imported bag',
    )
    p.add_argument(
        '--params',
        metavar='FILE',
        help='parameters over the generated ones (ROS 2 YAML or a mapping)',
    )
    p.add_argument('--set', action='append', default=[], metavar='NAME=YAML',
                   help='one parameter over the others, e.g. noise_std=3.49e-3 (repeatable)')
    p.add_argument('--method', choices=METHODS, help='override the method')
    p.add_argument(
        '--format', default='auto', choices=('auto', *FORMATS), help='format of non-bag recordings'
    )
    p.add_argument(
        '--start', type=float, default=None, metavar='S', help='recording time to start at'
    )
    p.add_argument(
        '--end', type=float, default=None, metavar='S', help='recording time to stop at'
    )
    p.add_argument(
        '--inject',
        action='append',
        default=[],
        metavar='CHANNEL:KIND:ONSET:SIZE',
        help='add a fault to one channel (repeatable): KIND bias (rad/s) or ramp (rad/s per s)',
    )
    p.add_argument(
        '--series', metavar='DIR', help='write DIR/<name>.npz (t, llr/B, fused rate, mode)'
    )
    p.add_argument(
        '--json', action='store_true', help='print a JSON list (one entry per recording)'
    )
    p.add_argument('--calibration', metavar='FILE',
                   help='stored calibration to start from (an error if it does not load)')
    p.add_argument('--calibration-out', metavar='FILE',
                   help='store the calibration here at its end')
    p.set_defaults(func=run)


# ------------------------------------------------------------------ parameters
def read_parameter_mapping(
    path: str | Path, node_name: str = NODE_NAME
) -> dict[str, Any]:
    """
    Read name -> value from a ROS 2 parameter file or from a plain mapping of parameters.

    A parameter file has ``/**`` then the node's keys.
    """
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as e:
        raise CliError(f'{path}: cannot read parameter file ({one_line(e)})') from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise CliError(f'{path}: not a parameter mapping')
    sections = [k for k in ('/**', node_name, '/' + node_name) if k in doc]
    if not sections:
        if any(isinstance(v, dict) and 'ros__parameters' in v for v in doc.values()):
            raise CliError(f"{path}: no '/**' or '{node_name}' key with ros__parameters")
        return dict(doc)
    out: dict[str, Any] = {}
    for k in sections:
        sect = doc[k]
        if not isinstance(sect, dict) or not isinstance(sect.get('ros__parameters'), dict):
            raise CliError(f"{path}: key {k!r} has no 'ros__parameters' mapping")
        out.update(sect['ros__parameters'])
    return out


def parse_set(items: list[str]) -> dict[str, Any]:
    import yaml

    out = {}
    for text in items:
        name, sep, value = text.partition('=')
        if not sep or not name.strip():
            raise CliError(f'--set: expected NAME=VALUE, got {text!r}')
        try:
            out[name.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as e:
            raise CliError(f'--set {text!r}: {one_line(e)}') from None
    return out


def build_config(base: dict[str, Any], extra: dict[str, Any], method: str | None, what: str):
    from redundant_imu_fdi.config import ConfigError, FdiConfig

    params = {**base, **extra}
    if method:
        params['method'] = method
    try:
        return FdiConfig.from_mapping(params)
    except ConfigError as e:
        raise CliError(f'{what}: {one_line(e)}') from None


def parse_injection(text: str, names) -> Injection:
    parts = text.split(':')
    if len(parts) != 4:
        raise CliError(f'--inject: expected CHANNEL:KIND:ONSET:SIZE, got {text!r}')
    ch, kind = parts[0].strip(), parts[1].strip()
    if ch in names:
        index = list(names).index(ch)
    else:
        try:
            index = int(ch)
        except ValueError:
            raise CliError(f'--inject: channel {ch!r} is neither an index nor a channel name '
                           f'({names[0]} ... {names[-1]})') from None
        if not 0 <= index < len(names):
            raise CliError(f'--inject: channel index {index} out of 0..{len(names) - 1}')
    if kind not in INJECT_KINDS:
        raise CliError(f"--inject: kind {kind!r} is not one of {', '.join(INJECT_KINDS)}")
    try:
        onset, size = float(parts[2]), float(parts[3])
    except ValueError:
        raise CliError(f'--inject: ONSET and SIZE must be numbers, got {text!r}') from None
    if not (math.isfinite(onset) and math.isfinite(size)):
        raise CliError(f'--inject: ONSET and SIZE must be finite, got {text!r}')
    return Injection(index, kind, onset, size)


# ------------------------------------------------------------------ samples
def is_bag(path: Path) -> bool:
    return path.suffix in ('.mcap', '.db3') or (
        path.is_dir() and (path / 'metadata.yaml').is_file()
    )


def recording_samples(rec, cfg, stamp0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (channel (N,), stamp s (N,), value (N,)) of every configured channel, stamp order.

    Ties in channel order: the samples an imported bag of ``rec`` yields, with the same float
    stamps (sec + nsec * 1e-9 of the ns stamp).
    """
    from redundant_imu_fdi.bag.imu_bag import stamps_ns

    where = {}
    for imu in rec.imus:
        for c, name in enumerate(imu.channel_names):
            where[name] = (imu, c, 'gyro')
        if imu.accel is not None:
            for c, name in enumerate(imu.accel_channel_names):
                where[name] = (imu, c, 'accel')
    idx, st, val = [], [], []
    for i, name in enumerate(cfg.sensor_names + cfg.accel_names):
        if name not in where:
            what = 'sensor_names' if i < cfg.m else 'accel_names'
            raise CliError(f'{what}: {name!r} is not a channel of the recording')
        imu, c, kind = where[name]
        ns = stamps_ns(imu.t, stamp0)
        idx.append(np.full(imu.n, i, np.int64))
        st.append((ns // 1_000_000_000) + (ns % 1_000_000_000) * 1e-9)
        val.append(np.asarray((imu.gyro if kind == 'gyro' else imu.accel)[:, c], float))
    idx_a, st_a, val_a = np.concatenate(idx), np.concatenate(st), np.concatenate(val)
    order = np.lexsort((idx_a, st_a))
    return idx_a[order], st_a[order], val_a[order]


def inject(idx: np.ndarray, stamps: np.ndarray, values: np.ndarray, faults: list[Injection],
           stamp0: float, saturation_limit: float | np.ndarray) -> np.ndarray:
    """
    Return the values with the faults added (saturated samples kept as they are).

    ``saturation_limit`` one for all, or one per channel (0 = off).
    """
    out = values.copy()
    limits = np.broadcast_to(np.asarray(saturation_limit, float), (int(idx.max(initial=0)) + 1,)) \
        if np.ndim(saturation_limit) == 0 else np.asarray(saturation_limit, float)
    for f in faults:
        t = stamps - stamp0
        k = (idx == f.channel) & (t >= f.onset)
        lim = limits[f.channel]
        if lim > 0:
            k &= ~(np.abs(values) >= lim)
        if f.kind == 'stuck':
            if k.any():
                out[k] = out[np.flatnonzero(k)[0]]
        elif f.kind == 'noise':
            rng = np.random.default_rng([NOISE_SEED, f.channel])
            out[k] += f.size * rng.standard_normal(int(k.sum()))
        else:
            out[k] += f.size if f.kind == 'bias' else f.size * (t[k] - f.onset)
    return out


def _bag_samples(bag: Path, cfg) -> Iterator[tuple[int, float, float]]:
    from redundant_imu_fdi.bag.reader import BagError, read_samples

    try:
        yield from read_samples(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields,
                                accel=(cfg.accel_topics, cfg.accel_types, cfg.accel_fields))
    except BagError as e:
        raise CliError(one_line(e)) from None


def _bag_arrays(bag: Path, cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the bag's (channel, stamp, value) arrays, in the reference reader's order.

    The compiled MCAP block reader where it covers the bag (the same samples, ~10x less CPU than
    a Python tuple per sample); else, or where it stops short, the reference reader (its errors
    name the sample).
    """
    from redundant_imu_fdi import fast

    if fast.available():
        blocks = _block_arrays(bag, cfg)
        if blocks is not None:
            return blocks
    rows = list(_bag_samples(bag, cfg))
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    a = np.asarray(rows, dtype=float)
    return a[:, 0].astype(np.int64), a[:, 1], a[:, 2]


def _block_arrays(bag: Path, cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Return fast/mcap.sample_blocks' arrays of the bag; None where they do not cover it."""
    from redundant_imu_fdi.bag.reader import BagSource
    from redundant_imu_fdi.fast.mcap import Stop, sample_blocks

    try:
        source = BagSource(bag, cfg.sensor_topics, cfg.sensor_types, cfg.sensor_fields,
                           accel=(cfg.accel_topics, cfg.accel_types, cfg.accel_fields))
    except Exception:  # noqa: BLE001 - the reference reader raises it, as the user sees it
        return None
    with source:
        blocks = sample_blocks(bag, source.wanted, reader=source.reader)
        if blocks is None:
            return None
        try:
            parts = list(blocks)
        except Stop:  # a message the block reader cannot read: the reference reads the bag
            return None
    if not parts:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    return tuple(np.concatenate([b[j] for b in parts]) for j in range(3))


# ------------------------------------------------------------------ evaluation
@dataclass
class Samples:
    """A recording's samples in stamp order, with the configuration they were read for."""

    cfg: Any  # config.FdiConfig
    idx: np.ndarray  # (N,) channel index: gyros 0..m-1, then accelerometers
    stamps: np.ndarray  # (N,) s
    values: np.ndarray  # (N,) rad/s or m/s^2
    source: str  # 'bag' or the recording's format
    saturated_in_file: int | None  # samples the file marks saturated (None: a bag)


def load_samples(path: Path, extra: dict[str, Any], method: str | None, fmt: str | None,
                 start: float | None, end: float | None, stamp0: float) -> Samples:
    """Read a bag (with its OUT.params.yaml) or a recording, within [start, end) s."""
    from redundant_imu_fdi.formats import params as fparams

    from .import_cmd import load_recording

    if not is_bag(path):
        rec = load_recording(path, fmt, start, end)
        known, _ = fparams.split_known(fparams.node_parameters(rec))
        cfg = build_config(known, extra, method, f'{path} (generated parameters + --params)')
        idx, stamps, values = recording_samples(rec, cfg, stamp0)
        return Samples(cfg, idx, stamps, values, rec.format,
                       sum(imu.saturated_count() for imu in rec.imus))
    sidecar = fparams.params_path(path)
    base = read_parameter_mapping(sidecar) if sidecar.is_file() else {}
    if not base and not extra:
        raise CliError(
            f'{path}: no {sidecar.name} beside the bag (write one with `import`, or give '
            '--params)'
        )
    cfg = build_config(base, extra, method, str(sidecar if base else path))
    idx, stamps, values = _bag_arrays(path, cfg)
    if start is not None or end is not None:
        t = stamps - stamp0
        k = (t >= (-math.inf if start is None else start)) & (
            t < (math.inf if end is None else end)
        )
        idx, stamps, values = idx[k], stamps[k], values[k]
    return Samples(cfg, idx, stamps, values, 'bag', None)


class Collector:
    """
    The session's results reduced to what a recording's result reports.

    The largest llr / B per channel over the epochs after calibration (np.fmax for the
    accelerometers: NaN while one is held), the events, and with ``keep`` the series.
    """

    def __init__(self, m: int, n_accel: int, keep: bool) -> None:
        from redundant_imu_fdi.core.monitor import Mode

        self.max_ratio = np.zeros(m)
        self.acc_ratio = np.zeros(n_accel)
        self.events: list = []
        self.acc_events: list = []
        self.acc_held = 0  # monitored accelerometer epochs held (no fused gyro rate)
        self.calibrated_at: float | None = None  # stamp of the first epoch after calibration
        self.last_mode = None
        self.keep = keep
        self.n_accel = n_accel
        self.t: list = []
        self.ratio: list = []
        self.rate: list = []
        self.mode: list = []
        self.acc: list = []
        self._calibrating = Mode.CALIBRATING
        self._modes = {mo: k for k, mo in enumerate(Mode)}

    def __call__(self, results) -> None:
        calibrating = self._calibrating
        for r in results:
            if r.mode is not calibrating:
                if self.calibrated_at is None:
                    self.calibrated_at = r.stamp
                np.maximum(self.max_ratio, r.llr / r.threshold, out=self.max_ratio)
            if r.events:
                self.events.extend(r.events)
            self.last_mode = r.mode
            a = r.accel
            if a is not None:
                if a.mode is not calibrating:
                    np.fmax(self.acc_ratio, a.llr / a.threshold, out=self.acc_ratio)
                    self.acc_held += not a.processed
                if a.events:
                    self.acc_events.extend(a.events)
            if self.keep:
                self.t.append(r.stamp)
                self.ratio.append(r.llr / r.threshold)
                self.rate.append(r.fused_rate)
                self.mode.append(self._modes[r.mode])
                if a is not None:
                    self.acc.append(
                        a.llr / a.threshold
                        if a.mode is not calibrating
                        else np.full(self.n_accel, np.nan)
                    )

    def write_series(self, out: Path, stamp0: float, names: list[str],
                     acc_names: list[str]) -> None:
        """Write the series as ``out`` (.npz): recording time, llr / B, fused rate, mode."""
        from redundant_imu_fdi.core.monitor import Mode

        m, n_acc = len(names), self.n_accel
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out, t=np.asarray(self.t) - stamp0,
                            stat_over_b=np.asarray(self.ratio, np.float32).reshape(-1, m),
                            fused_rate=np.asarray(self.rate, float).reshape(-1, 3),
                            mode=np.asarray(self.mode, np.int8), names=np.asarray(names),
                            modes=np.asarray([mo.value for mo in Mode]),
                            accel_stat_over_b=np.asarray(self.acc, np.float32).reshape(
                                len(self.acc) if n_acc else len(self.t), n_acc),
                            accel_names=np.asarray(acc_names))


def feed_blocks(session, s: Samples, progress: Callable[[int], None]) -> bool:
    """
    Assemble the samples in blocks (fast/assembly.BatchAssembler), each set through the pipeline.

    The sets are the core assembler's, sample for sample (the kernel mirrors it and hands it
    every sample it does not cover); each goes through the pipeline's epoch as
    ``session.push`` would send it, so the epochs, events and stored calibration are those of
    :meth:`FdiSession.feed`, without its per-sample Python (most of a recording's CPU).
    The rates are measured block by block (FdiPipeline.observe_stamps), as the compiled replay
    does. False (nothing pushed) when numba is not available: the caller pushes one by one.
    """
    from redundant_imu_fdi.fast.swap import prepare_kernels

    if not prepare_kernels():
        return False
    from redundant_imu_fdi.fast.assembly import BatchAssembler, SetBlock

    pipeline, handle = session.pipeline, session.handle
    asm = BatchAssembler(pipeline.assembler)
    n = int(s.idx.shape[0])
    for a in range(0, n, BLOCK):
        sensor, stamp, value = s.idx[a:a + BLOCK], s.stamps[a:a + BLOCK], s.values[a:a + BLOCK]
        pipeline.observe_stamps(sensor, stamp)
        for seg in asm.push_block(sensor, stamp, value):
            sets = [seg.sample_set(k) for k in range(seg.n)] if isinstance(seg, SetBlock) else seg
            results = pipeline._run(sets)
            if results:
                handle(results)
        progress(int(sensor.shape[0]))
    pipeline.check_rates()
    results = pipeline._run(asm.flush())
    if results:
        handle(results)
    return True


def event_dicts(evs, stamp0: float) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Return (isolations, events without a sensor) as the result's dicts."""
    iso, other = [], []
    for ev in evs:
        d = {
            'channel': ev.sensor_name if ev.sensor_index >= 0 else None,
            'index': int(ev.sensor_index),
            't': float(ev.stamp - stamp0),
            'reason': str(getattr(ev.reason, 'value', ev.reason)),
            'test': ev.test,  # which test decided: llr_over_b is its statistic over its B
            'llr_over_b': (
                float(ev.llr / ev.threshold)
                if ev.threshold > 0 and math.isfinite(ev.llr)
                else None
            ),
        }
        (iso if ev.sensor_index >= 0 else other).append(d)
    return iso, other


def _gyro_summary(path: Path, s: Samples, pipeline, col: Collector, iso: list, other: list,
                  stamp0: float) -> dict[str, Any]:
    """Return the result's gyro keys (the --json entry but timings, accelerometers, faults)."""
    cfg, stamps = s.cfg, s.stamps
    names, m, epochs, mon = list(cfg.sensor_names), cfg.m, pipeline.epochs, pipeline.monitor
    rejected = {k: int(np.sum(v)) for k, v in pipeline.rejected_by_reason.items()}  # all channels
    sat_by_channel = pipeline.rejected_by_reason.get('saturated', np.zeros(m + cfg.n_accel))[:m]
    return {
        'recording': str(path),
        'source': s.source,
        'channels': m,
        'sample_rate': cfg.sample_rate,
        'method': cfg.method,
        'noise_std': _compact(cfg.noise_std),
        'threshold': float(mon.threshold) if epochs else None,
        'epochs': int(epochs),
        't_first': float(stamps[0] - stamp0) if stamps.size else None,
        't_last': float(stamps[-1] - stamp0) if stamps.size else None,
        'calibrated_at': (
            float(col.calibrated_at - stamp0) if col.calibrated_at is not None else None
        ),
        'isolations': iso,
        'other_events': other,
        'final_mode': (
            str(getattr(col.last_mode, 'value', col.last_mode))
            if col.last_mode is not None else None
        ),
        'active_final': [n for n, a in zip(names, mon.active) if a],
        'max_stat_over_b': {n: float(x) for n, x in zip(names, col.max_ratio)},
        # rad/s: the calibration's estimate (NaN where none) and what the test runs on
        'noise_estimate': {n: float(x) for n, x in zip(names, mon.noise_estimate)},
        'noise_in_use': {n: float(x) for n, x in zip(names, mon.noise_std)},
        # learned (c_w rad/s per rad/s, c_a s) of the variance model; None without it
        'motion_coefficients': (
            list(mon.motion_coefficients) if cfg.motion_model and epochs else None
        ),
        'saturated_samples': int(np.sum(sat_by_channel)),  # gyros
        'saturated_by_channel': {n: int(x) for n, x in zip(names, sat_by_channel) if x},
        'saturated_in_file': s.saturated_in_file,
        'rejected_by_reason': {k: v for k, v in rejected.items() if v},
        'injected': [],
        'accel_channels': cfg.n_accel,
    }


def _accel_summary(cfg, pipeline, col: Collector, acc_iso: list,
                   acc_other: list) -> dict[str, Any]:
    """Return the result's accel_* keys (the accelerometers' Monitor)."""
    amon, epochs, m = pipeline.accel_monitor, pipeline.epochs, cfg.m
    acc_names = list(cfg.accel_names)
    sat_all = pipeline.rejected_by_reason.get('saturated', np.zeros(m + cfg.n_accel))
    return {
        'accel_threshold': float(amon.threshold) if epochs else None,
        'accel_isolations': acc_iso,
        'accel_other_events': acc_other,
        'accel_active_final': [n for n, a in zip(acc_names, amon.active) if a],
        'accel_final_mode': str(amon.mode.value),
        'accel_max_stat_over_b': {n: float(x) for n, x in zip(acc_names, col.acc_ratio)},
        # m/s^2
        'accel_noise_estimate': {n: float(x) for n, x in zip(acc_names, amon.noise_estimate)},
        'accel_noise_in_use': {n: float(x) for n, x in zip(acc_names, amon.noise_std)},
        'accel_motion_coefficients': (
            list(amon.motion_coefficients) if cfg.motion_model and epochs else None
        ),
        # monitored epochs held (no fused gyro rate, or no w_dot yet after a gap)
        'accel_held_epochs': int(col.acc_held),
        'accel_saturated_samples': int(np.sum(sat_all[m:])),
    }


def injected_outcomes(faults: list[Injection], iso: list, acc_iso: list, m: int,
                      all_names: list[str]) -> list[dict[str, Any]]:
    """Per injected fault: its channel's first isolation, the delay, others isolated first."""
    out = []
    for f in faults:
        is_acc = f.channel >= m
        pool = acc_iso if is_acc else iso
        j = f.channel - m if is_acc else f.channel
        first = next((d for d in pool if d['index'] == j), None)
        out.append({
            'channel': all_names[f.channel], 'kind': f.kind, 'onset': f.onset, 'size': f.size,
            'accel': is_acc,
            'isolated_at': first['t'] if first else None,
            'delay_s': first['t'] - f.onset if first else None,
            'others_isolated_before': sum(1 for d in pool if d['index'] != j
                                          and (first is None or d['t'] < first['t'])),
        })
    return out


def evaluate(path: str | Path, extra: dict[str, Any] | None = None, injections: list[str] = (),
             method: str | None = None, fmt: str | None = 'auto', start: float | None = None,
             end: float | None = None, series: Path | None = None,
             calibration: str | None = None, calibration_out: str | None = None,
             per_sample: bool = False) -> dict[str, Any]:
    """
    Run one recording; returns its result (the --json entry).

    ``calibration``: a stored calibration loaded before the first sample (CliError if it does
    not load: it was asked for); ``calibration_out``: where the calibration is stored at its
    end (written before the next epoch). Neither: no file is read or written. The samples are
    assembled in blocks (:func:`feed_blocks`) where numba is available; ``per_sample``: one by
    one through the session's push loop, the reference (the same epochs: test_realdata_excerpt).
    """
    from redundant_imu_fdi.bag.synth import DEFAULT_STAMP0
    from redundant_imu_fdi.session import FdiSession

    path = Path(path)
    stamp0 = DEFAULT_STAMP0
    t_read = time.perf_counter()
    s = load_samples(path, dict(extra or {}), method, fmt, start, end, stamp0)
    cfg = s.cfg
    all_names = cfg.sensor_names + cfg.accel_names
    faults = [parse_injection(text, all_names) for text in injections]
    if faults:
        limits = np.r_[np.full(cfg.m, cfg.saturation_limit),
                       np.full(cfg.n_accel, cfg.accel_saturation_limit)]
        s.values = inject(s.idx, s.stamps, s.values, faults, stamp0, limits)
    t_pipe = time.perf_counter()
    try:
        # no event log and no stored calibration (an evaluation never touches the vehicle's
        # files); the gyros' Monitor compiled with ``compiled`` on, as in the node and replay
        # (the same results to 1e-12: test_fast_equivalence), for the flight studies' speed
        session = FdiSession(cfg, None, event_log=False, calibration_file=calibration_out or '',
                             background_save=False, guard=False, compiled_as='realdata')
    except ValueError as e:
        raise CliError(f'parameters: {one_line(e)}') from None
    if calibration is not None:
        loaded = session.load_calibration(calibration)
        if not loaded.loaded:
            raise CliError(f'--calibration {calibration}: {loaded.message}')
    pipeline = session.pipeline
    t_run = time.perf_counter()
    col = Collector(cfg.m, cfg.n_accel, keep=series is not None)
    session.on_results = col
    bar = progress_bar(int(s.idx.shape[0]), path.name, 'sample')
    try:
        if per_sample or not feed_blocks(session, s, bar.update):
            session.feed(zip(s.idx.tolist(), s.stamps.tolist(), s.values.tolist()),
                         progress=bar.update, every=BLOCK)
    finally:
        bar.close()
    elapsed = time.perf_counter() - t_run

    iso, other = event_dicts(col.events, stamp0)
    acc_iso, acc_other = event_dicts(col.acc_events, stamp0)
    result = _gyro_summary(path, s, pipeline, col, iso, other, stamp0)
    result.update({
        'read_s': t_pipe - t_read,
        'setup_s': t_run - t_pipe,
        'run_s': elapsed,
        'epochs_per_s': pipeline.epochs / elapsed if elapsed > 0 else 0.0,
        'calibration_loaded': calibration,
    })
    if pipeline.accel_monitor is not None:
        result.update(_accel_summary(cfg, pipeline, col, acc_iso, acc_other))
    result['injected'] = injected_outcomes(faults, iso, acc_iso, cfg.m, all_names)
    if series is not None:
        name = '_'.join(path.with_suffix('').parts[-2:]) if path.name == 'data.bin' else path.stem
        col.write_series(series / f'{name}.npz', stamp0, list(cfg.sensor_names),
                         list(cfg.accel_names))
        result['series'] = str(series / f'{name}.npz')
    return result


def _compact(values) -> float | list[float]:
    v = [float(x) for x in values]
    return v[0] if len(set(v)) == 1 else v


def line(r: dict[str, Any]) -> str:
    """One line per recording."""
    iso = (
        ', '.join(f"{d['channel']} {d['t']:.2f} s {d['reason']}" for d in r['isolations'])
        or 'none'
    )
    other = ', '.join(f"{d['reason']} {d['t']:.2f} s" for d in r['other_events'])
    stat = ' '.join(f'{n} {x:.3g}' for n, x in r['max_stat_over_b'].items())
    cal = f"{r['calibrated_at']:.1f} s" if r['calibrated_at'] is not None else 'never'
    span = f"{r['t_first']:.1f}-{r['t_last']:.1f} s" if r['t_first'] is not None else 'no samples'
    b = f"{r['threshold']:.4g}" if r['threshold'] is not None else '-'
    text = (f"{r['recording']}: {r['epochs']} epochs ({span}, {r['channels']} ch, "
            f"{r['sample_rate']:g} Hz, noise_std {_fmt(r['noise_std'])}, B {b}), "
            f"calibrated at {cal}; {len(r['isolations'])} isolations: {iso}"
            + (f'; events: {other}' if other else '')
            + f"; final {r['final_mode']}; max stat/B after calibration: {stat}; "
            f"saturated samples {r['saturated_samples']}")
    if r.get('accel_channels'):
        a_iso = (
            ', '.join(
                f"{d['channel']} {d['t']:.2f} s {d['reason']}" for d in r['accel_isolations']
            )
            or 'none'
        )
        a_oth = ', '.join(f"{d['reason']} {d['t']:.2f} s" for d in r['accel_other_events'])
        peak = max(r['accel_max_stat_over_b'].values(), default=0.0)
        text += (
            f"; accelerometers ({r['accel_channels']} ch, B {r['accel_threshold'] or 0:.4g}): "
            f"{len(r['accel_isolations'])} isolations: {a_iso}"
            + (f'; events: {a_oth}' if a_oth else '')
            + f"; max stat/B {peak:.3g}; {r['accel_held_epochs']} epochs held"
        )
    for f in r['injected']:
        text += f"; injected {f['kind']} {f['size']:g} on {f['channel']} at {f['onset']:g} s: " + (
            f"isolated after {f['delay_s']:.2f} s ({f['others_isolated_before']} others first)"
            if f['delay_s'] is not None
            else 'not isolated'
        )
    return text + f"; {r['run_s']:.1f} s ({r['epochs_per_s']:.0f} epochs/s)"


def _fmt(v) -> str:
    return f'{v:.4g}' if isinstance(v, float) else '[' + ', '.join(f'{x:.3g}' for x in v) + ']'


def run(args: argparse.Namespace) -> int:
    extra = read_parameter_mapping(args.params) if args.params else {}
    extra.update(parse_set(args.set))
    results = []
    for rec in args.recordings:
        r = evaluate(rec, extra, args.inject, args.method, args.format, args.start, args.end,
                     Path(args.series) if args.series else None, args.calibration,
                     args.calibration_out)
        results.append(r)
        if not args.json:
            print(line(r), flush=True)
    if args.json:
        print(json.dumps(results, indent=1))
    return 0
