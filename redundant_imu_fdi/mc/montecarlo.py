"""
Vectorized Monte Carlo of isolation performance against F/N (the study of Figs. 10-11).

The paper gives no run protocol; this is the one used here (also in docs/results.md):

- No uncertain factors (as the paper's Figs. 10-11): the parity is pure noise plus the
  fault, so it is generated directly, whitened, in the (m-3)-dimensional parity basis:
  q = U m = sigma * n + F * s * U e_k (n ~ N(0, I)), p = U^T q. No Kalman filter, no
  calibration: every run starts with the detector at 0 (a CUSUM at 0).
- Dodecahedron (Fig. 3), 50 Hz, sigma = 1 deg/h (the node's default noise_std; the
  results do not depend on sigma since every statistic is normalised by it).
- Fault: a bias of F/N * sigma on a sensor k drawn uniformly per run, with a random sign,
  from t = 5 s (sample 250 at 50 Hz, sample k stamped k / rate); horizon 10 s after onset.
- Outcome of a run, from its first isolation (the detector's alarm with a sensor index):
  correct = the faulty sensor, at or after onset; false = a healthy sensor, or any
  sensor before onset; missed = no isolation by the horizon.
- Delay (correct runs only) = N / rate, N >= 1 the number of faulty samples the detector
  used (isolation stamp - onset + one period): the Lorden convention, so it is directly
  comparable with the bound ln(gamma) / I samples, I = F^2 V_kk / (2 sigma^2),
  gamma = false_alarm_mtbf * rate (the per-system target the thresholds are designed for).
- Also reported, ambiguous = runs whose first isolation came with a healthy sensor's
  statistic at or over the threshold too (a simultaneous crossing: with the paper's B =
  5.08 this is what Figs. 8 and 11 show for the uncontrolled test; under the first-alarm
  rule above the largest statistic wins and the run still counts as correct).
- Detectors: core.methods.make_detector with the node's defaults (FdiConfig.defaults()),
  batched over the runs of a chunk; a chunk stops as soon as every run has decided.

Seeds: the draws of chunk c at F/N value f come from SeedSequence(seed,
spawn_key=(round(1000 f), c)): the same for every method (common random numbers, so the
method comparison is paired) and independent of which chunks run where or in which
order, or of which other F/N points are asked for. The chunk size is part of the
protocol (runs are split into chunks of ``chunk`` runs, the last one shorter).

Accelerometers: the same protocol on another geometry (``Protocol.axes``):
the accelerometers' parity, after the lever-arm compensation, is the same white noise
plus a bias in the units of their noise, so their F/N curves are this study on their
axes (:func:`accel_protocol`: three co-aligned IMUs, the MIMU4444 array). What the
compensation adds in a turn (its variance, core/lever_arm.py) lowers the test scale the
way the gyros' motion model does; the study is the still / slow case, as Figs. 10-11.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import csv
from dataclasses import asdict, dataclass, field
from functools import lru_cache
import json
import math
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.units import DEG_H


CORRECT, FALSE, MISSED = 0, 1, 2

DEFAULT_FN = tuple(float(f) for f in range(21))
DEFAULT_METHODS = ('advanced', 'modified')

CSV_COLUMNS = (
    'method', 'fn', 'runs', 'correct_pct', 'false_pct', 'missed_pct',
    'delay_mean_s', 'delay_p95_s', 'lorden_bound_s', 'delay_ratio', 'ambiguous_pct', 'threshold',
)


@dataclass(frozen=True)
class Protocol:
    """The run protocol (see the module docstring); detector overrides in ``detector``."""

    sample_rate: float = 50.0  # Hz
    noise_std: float = DEG_H  # rad/s
    onset: float = 5.0  # s
    horizon: float = 10.0  # s after onset
    chunk: int = 2000  # runs per chunk (part of the seeding)
    detector: tuple[tuple[str, object], ...] = ()  # DetectorParams overrides
    #: sensor axes (rows), None = the dodecahedron (Fig. 3); the fault's sensor is drawn
    #: uniformly among them
    axes: tuple[tuple[float, float, float], ...] | None = None
    label: str = ''  # what the axes are (plots, tables)

    def geometry(self) -> Geometry:
        return Geometry.dodecahedron() if self.axes is None else _geometry(self.axes)

    @property
    def onset_k(self) -> int:
        return int(round(self.onset * self.sample_rate))

    @property
    def n_steps(self) -> int:
        return self.onset_k + int(round(self.horizon * self.sample_rate))


@dataclass(frozen=True)
class ChunkTask:
    method: str
    fn: float
    chunk_index: int
    runs: int
    seed: int
    protocol: Protocol


@dataclass
class ChunkResult:
    method: str
    fn: float
    chunk_index: int
    outcomes: np.ndarray  # (runs,) CORRECT / FALSE / MISSED
    delays: np.ndarray  # (runs,) s, NaN unless correct
    threshold: float
    # (runs,) bool: more than one statistic over B at the decision
    ambiguous: np.ndarray | None = None


@dataclass
class PointResult:
    """One (method, F/N) point of the study."""

    method: str
    fn: float
    runs: int
    correct_pct: float
    false_pct: float
    missed_pct: float
    delay_mean_s: float
    delay_p95_s: float
    lorden_bound_s: float
    delay_ratio: float  # mean delay / Lorden bound
    ambiguous_pct: float
    threshold: float


@dataclass
class Study:
    points: list[PointResult]
    protocol: Protocol
    seed: int
    runs: int
    methods: tuple[str, ...]
    fn: tuple[float, ...]
    false_alarm_mtbf: float = field(default=0.0)

    def point(self, method: str, fn: float) -> PointResult:
        for p in self.points:
            if p.method == method and math.isclose(p.fn, fn):
                return p
        raise KeyError((method, fn))


def _params(method: str, protocol: Protocol):
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.core.methods import DetectorParams

    cfg = FdiConfig.defaults()
    kw = {k: getattr(cfg, k) for k in DetectorParams.__dataclass_fields__ if hasattr(cfg, k)}
    kw['threshold'] = kw.get('threshold') or None  # the node's 0 = designed
    kw['sample_rate'] = protocol.sample_rate
    kw.update(dict(protocol.detector))
    kw['method'] = method
    return DetectorParams(**kw)


@lru_cache(maxsize=16)
def _geometry(axes: tuple) -> Geometry:
    return Geometry.from_axes(np.asarray(axes, float), name='axes')


@lru_cache(maxsize=16)
def _detector(method: str, protocol: Protocol):
    from redundant_imu_fdi.core.methods import make_detector

    return make_detector(_params(method, protocol), protocol.geometry(), protocol.noise_std)


def lorden_bound_s(fn: float, protocol: Protocol, false_alarm_mtbf: float) -> float:
    """
    Lorden's lower bound on the mean delay, ln(gamma) / I samples, in seconds.

    I = F^2 V_kk / (2 sigma^2) (the same for every sensor of the dodecahedron; the mean
    of the bound over the sensors otherwise, the faulty one being drawn uniformly);
    gamma = false_alarm_mtbf * rate. Infinite at F/N = 0.
    """
    vkk = np.diag(protocol.geometry().projector)
    if fn == 0.0:
        return math.inf
    gamma = false_alarm_mtbf * protocol.sample_rate
    if protocol.axes is None:
        return math.log(gamma) / (fn**2 * float(vkk[0]) / 2.0) / protocol.sample_rate
    return float(np.mean(math.log(gamma) / (fn**2 * vkk / 2.0))) / protocol.sample_rate


def accel_protocol(name: str, **kw) -> Protocol:
    """
    Return the accelerometers' study (module docstring).

    ``three_imus`` = three co-aligned 3-axis IMUs (9 channels, a drone's usual set; each axis has
    three sensors), or ``mimu4444`` = the real array's 24 channels (8 IMUs, half of them turned
    over), at its 62.5 Hz. Noise 0.05 m/s^2 per sample (the results do not depend on it).
    """
    if name == 'three_imus':
        axes = np.tile(np.eye(3), (3, 1))
        kw.setdefault('label', 'accelerometers, three co-aligned IMUs (9 channels)')
    elif name == 'mimu4444':
        from redundant_imu_fdi.formats.mimu4444 import ROTATIONS

        axes = np.vstack(ROTATIONS)
        kw.setdefault('label', 'accelerometers, MIMU4444 array (24 channels)')
        kw.setdefault('sample_rate', 62.5)
    else:
        raise ValueError(f'name: {name!r} is not one of three_imus, mimu4444')
    kw.setdefault('noise_std', 0.05)
    return Protocol(axes=tuple(tuple(float(v) for v in row) for row in axes), **kw)


def _subset_state(state: object, keep: np.ndarray) -> None:
    """Keep the batch entries ``keep`` of every array field of a detector state."""
    n = keep.shape[0]
    for name, value in vars(state).items():
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
            setattr(state, name, value[keep])


def run_chunk(task: ChunkTask) -> ChunkResult:
    """Simulate one chunk of runs for one method and F/N (pure function of the task)."""
    from redundant_imu_fdi.blas import pin_designs

    pin_designs()  # its B on one BLAS thread, in whichever process runs the chunk
    pr = task.protocol
    det = _detector(task.method, pr)
    geom = pr.geometry()
    u = geom.basis  # (m-3, m)
    m = geom.m
    rng = np.random.default_rng(
        np.random.SeedSequence(task.seed, spawn_key=(int(round(1000 * task.fn)), task.chunk_index))
    )
    n = task.runs
    sensor = rng.integers(0, m, n)
    sign = rng.choice(np.array([-1.0, 1.0]), n)
    sigma = pr.noise_std
    fault_q = (sign * task.fn * sigma)[:, None] * u[:, sensor].T  # (n, m-3)
    onset_k, n_steps = pr.onset_k, pr.n_steps

    outcomes = np.full(n, MISSED, dtype=np.int8)
    delays = np.full(n, np.nan)
    ambiguous = np.zeros(n, dtype=bool)
    live = np.arange(n)  # run indices still undecided, in the order of the state arrays
    state = det.init_state((n,))
    block = 64
    for start in range(0, n_steps, block):
        b = min(block, n_steps - start)
        # drawn for all n runs whatever has decided, so the draws do not depend on it
        noise = rng.standard_normal((b, n, m - 3)) * sigma
        noise[max(onset_k - start, 0):] += fault_q
        for j in range(b):
            k = start + j
            q = noise[j, live] if live.size < n else noise[j]
            det.step(state, q @ u, k)
            alarm, idx = det.alarm(state)
            if not alarm.any():
                continue
            runs = live[alarm]
            ambiguous[runs] = np.sum(det.statistic(state)[alarm] >= det.threshold, axis=-1) > 1
            if k >= onset_k:
                ok = idx[alarm] == sensor[runs]
                outcomes[runs] = np.where(ok, CORRECT, FALSE)
                delays[runs[ok]] = (k - onset_k + 1) / pr.sample_rate
            else:
                outcomes[runs] = FALSE
            keep = ~alarm
            live = live[keep]
            if live.size == 0:
                break
            _subset_state(state, keep)
        if live.size == 0:
            break
    return ChunkResult(
        task.method, task.fn, task.chunk_index, outcomes, delays, det.threshold, ambiguous
    )


def tasks(
    methods: Sequence[str], fns: Sequence[float], runs: int, seed: int, protocol: Protocol
) -> list[ChunkTask]:
    out = []
    for method in methods:
        for fn in fns:
            for c, start in enumerate(range(0, runs, protocol.chunk)):
                out.append(
                    ChunkTask(
                        method, float(fn), c, min(protocol.chunk, runs - start), seed, protocol
                    )
                )
    return out


def _summarize(
    results: Iterable[ChunkResult], methods, fns, runs, protocol, mtbf
) -> list[PointResult]:
    groups: dict[tuple[str, float], list[ChunkResult]] = {}
    for r in results:
        groups.setdefault((r.method, r.fn), []).append(r)
    points = []
    for method in methods:
        for fn in fns:
            rs = sorted(groups[(method, float(fn))], key=lambda r: r.chunk_index)
            o = np.concatenate([r.outcomes for r in rs])
            d = np.concatenate([r.delays for r in rs])
            d = d[np.isfinite(d)]
            bound = lorden_bound_s(float(fn), protocol, mtbf)
            mean = float(d.mean()) if d.size else math.nan
            points.append(PointResult(
                method=method, fn=float(fn), runs=int(o.size),
                correct_pct=100.0 * float(np.mean(o == CORRECT)),
                false_pct=100.0 * float(np.mean(o == FALSE)),
                missed_pct=100.0 * float(np.mean(o == MISSED)),
                delay_mean_s=mean,
                delay_p95_s=float(np.percentile(d, 95)) if d.size else math.nan,
                lorden_bound_s=bound,
                delay_ratio=mean / bound if d.size and math.isfinite(bound) else math.nan,
                ambiguous_pct=100.0 * float(np.mean(np.concatenate([r.ambiguous for r in rs]))),
                threshold=rs[0].threshold,
            ))
    return points


def run_study(
    methods: Sequence[str] = DEFAULT_METHODS,
    fns: Sequence[float] = DEFAULT_FN,
    runs: int = 10_000,
    seed: int = 0,
    protocol: Protocol = Protocol(),
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> Study:
    """
    Run the study; ``workers`` local processes or a Dask cluster at ``scheduler``.

    The numbers are the same whatever the scheduling (see the module docstring).
    ``progress(n)`` is called with the number of chunks just finished.
    """
    if runs < 1:
        raise ValueError(f'runs: must be >= 1, got {runs}')
    if workers < 1:
        raise ValueError(f'workers: must be >= 1, got {workers}')
    methods = tuple(methods)
    fns = tuple(float(f) for f in fns)
    if any(not math.isfinite(f) or f < 0 for f in fns):
        raise ValueError(f'fn: F/N values must be finite and >= 0, got {fns}')
    for mth in methods:
        _detector(mth, protocol)  # validates the method name before any work is sent
    todo = tasks(methods, fns, runs, seed, protocol)
    tick = progress or (lambda n: None)
    results: list[ChunkResult] = []
    if scheduler is not None:
        from distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = client.map(run_chunk, todo, pure=False)
            for fut in as_completed(futures):
                results.append(fut.result())
                tick(1)
    elif workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for r in pool.map(run_chunk, todo, chunksize=1):
                results.append(r)
                tick(1)
    else:
        for t in todo:
            results.append(run_chunk(t))
            tick(1)
    mtbf = _params(methods[0], protocol).false_alarm_mtbf if methods else 0.0
    return Study(
        _summarize(results, methods, fns, runs, protocol, mtbf),
        protocol,
        seed,
        runs,
        methods,
        fns,
        mtbf,
    )


def write_outputs(study: Study, out: Path, stem: str = 'montecarlo') -> dict[str, Path]:
    """STEM.csv, STEM.json, STEM_isolation.png, STEM_delay.png (STEM montecarlo)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        'csv': out / f'{stem}.csv',
        'json': out / f'{stem}.json',
        'isolation_png': out / f'{stem}_isolation.png',
        'delay_png': out / f'{stem}_delay.png',
    }
    with paths['csv'].open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for p in study.points:
            w.writerow([getattr(p, c) for c in CSV_COLUMNS])
    doc = {
        'protocol': asdict(study.protocol)
        | {'onset_k': study.protocol.onset_k, 'n_steps': study.protocol.n_steps},
        'seed': study.seed,
        'runs': study.runs,
        'methods': list(study.methods),
        'fn': list(study.fn),
        'false_alarm_mtbf': study.false_alarm_mtbf,
        'points': [asdict(p) for p in study.points],
    }
    paths['json'].write_text(
        json.dumps(doc, indent=1, default=_json_default, allow_nan=True) + '\n'
    )
    plot_isolation(study, paths['isolation_png'])
    plot_delay(study, paths['delay_png'])
    return paths


def _json_default(o: object):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(type(o))


def plot_isolation(study: Study, path: Path) -> None:
    """Correct and false isolation % vs F/N per method (Figs. 10, 11)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for mth in study.methods:
        pts = [p for p in study.points if p.method == mth]
        fn = [p.fn for p in pts]
        a.plot(fn, [p.correct_pct for p in pts], 'o-', ms=3, label=mth)
        b.plot(fn, [p.false_pct for p in pts], 'o-', ms=3, label=mth)
    for ax, title in ((a, 'correct isolation'), (b, 'false isolation')):
        ax.set_xlabel('F/N')
        ax.set_ylabel('%')
        ax.set_ylim(-2, 102)
        if study.protocol.label:
            ax.set_title(
                f'{title} ({study.runs} runs per point)\n{study.protocol.label}', fontsize=10
            )
        else:
            ax.set_title(f'{title} ({study.runs} runs per point)')
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_delay(study: Study, path: Path) -> None:
    """Mean and 95th-percentile delay vs F/N with the Lorden lower bound."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for mth in study.methods:
        pts = [p for p in study.points if p.method == mth and p.fn > 0]
        (line,) = ax.plot(
            [p.fn for p in pts], [p.delay_mean_s for p in pts], 'o-', ms=3, label=f'{mth} mean'
        )
        ax.plot(
            [p.fn for p in pts],
            [p.delay_p95_s for p in pts],
            ':',
            color=line.get_color(),
            label=f'{mth} p95',
        )
    fns = [f for f in study.fn if f > 0]
    ax.plot(fns, [lorden_bound_s(f, study.protocol, study.false_alarm_mtbf) for f in fns], 'k--',
            label='Lorden bound ln(γ)/I')
    ax.axhline(1.0 / study.protocol.sample_rate, color='0.6', lw=0.8, label='one sample')
    ax.set_yscale('log')
    ax.set_xlabel('F/N')
    ax.set_ylabel('isolation delay (s)')
    ax.set_title('isolation delay of correct isolations')
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
