"""
`make results`: docs/results.md and docs/figures/*.png, every number made here.

    python -m redundant_imu_fdi.cli.results --out docs [--quick] [--workers N] [--realdata PATH]

Figs. 4-9 come from the Monitor (core/monitor.py) on the paper's set-up: Table 2
trajectory, Table 1 errors, sigma = 1 deg/h, 50 Hz, 180 s, a 10 sigma bias on gyro_3
from t = 100 s where a figure has a fault; ``isolate=False`` so the statistics run on
after an alarm, as the paper's figures show them. Figs. 10-11 and the method comparison
come from mc/montecarlo.py; the false alarms per hour from the Monitor on nominal runs
WITH the uncertain factors (SmoothRandom motion, Table 1 errors). ``--quick`` shrinks
every study (for the test suite; the real-data section on the committed excerpt without its
accelerometer injection run); the page says which size made it. The "Real
recordings" section is cli/results_real.py.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
import sys
import time
from typing import Sequence

import numpy as np

from .plots import DEG_H, plot_llr, plot_parity

COMMAND = 'make results  (= python -m redundant_imu_fdi.cli.results --out docs)'
FAULT_SENSOR = 2  # gyro_3
SEED = 2003
#: Calibration of the Figs. 4-9 runs, s: Table 2 motion turns from t = 0, so 10 s is
#: enough there and leaves the figures as they were; the nominal false-alarm runs
#: (SmoothRandom motion) use the node default (FdiConfig.calibration_time).
FIGURE_CALIBRATION = 10.0


@dataclass
class Run:
    t: np.ndarray
    parity: np.ndarray
    modified: np.ndarray
    llr: np.ndarray
    threshold: np.ndarray
    events: list


def monitor_run(
    duration: float,
    compensation: str,
    method: str,
    fault: bool,
    isolate: bool = False,
    trajectory=None,
    seed: int = SEED,
    rate: float = 50.0,
    calibration_time: float = FIGURE_CALIBRATION,
) -> Run:
    """
    One Monitor run on simulated data (the paper's set-up unless told otherwise).

    The FastMonitor, as the node runs by default: its epochs are the core Monitor's to rounding,
    per element (test_fast_equivalence.py, test_kernel_contract.py); the methods the kernel does
    not cover (fast.monitor.not_covered) run in the core Monitor it is. Without numba, the core
    Monitor (fast.available).
    """
    from redundant_imu_fdi import fast
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.core.monitor import Monitor
    from redundant_imu_fdi.sim import DEG_PER_HOUR, Fault, Table2, simulate

    monitor_class = Monitor
    if fast.available():
        from redundant_imu_fdi.fast.monitor import FastMonitor

        monitor_class = FastMonitor
    else:
        fast.warn_once('the results study')

    geom = Geometry.dodecahedron()
    faults = [Fault(sensor=FAULT_SENSOR, kind='bias', onset=100.0, size=10.0)] if fault else []
    sim = simulate(
        geom, duration, rate, trajectory or Table2(), DEG_PER_HOUR, 'table1', faults, seed
    )
    cfg = FdiConfig.paper(method=method, compensation=compensation, sample_rate=rate,
                          calibration_time=calibration_time)
    mon = monitor_class(geom, cfg.monitor_config(isolate=isolate))
    n, m = sim.measurements.shape
    out = Run(sim.t, np.empty((n, m)), np.empty((n, m)), np.empty((n, m)), np.empty(n), [])
    update = mon.update
    for k in range(n):
        r = update(float(sim.t[k]), sim.measurements[k])
        out.parity[k] = r.parity
        out.modified[k] = r.modified_parity
        out.llr[k] = r.llr
        out.threshold[k] = r.threshold
        out.events.extend(r.events)
    return out


def nominal_false_alarms(method: str, hours: float, seed: int) -> dict:
    """Count false isolations per hour, nominal run with uncertain factors (isolating Monitor)."""
    from redundant_imu_fdi.config import FdiConfig
    from redundant_imu_fdi.sim import SmoothRandom

    duration = hours * 3600.0
    cal = FdiConfig.defaults().calibration_time
    r = monitor_run(duration, 'modified', method, fault=False, isolate=True,
                    trajectory=SmoothRandom(seed=seed), seed=seed, calibration_time=cal)
    sprt = [
        e
        for e in r.events
        if str(getattr(e.reason, 'value', e.reason)) in ('sprt', 'detected_not_isolable')
    ]
    monitored = r.t > r.t[0] + cal
    peak = (
        float(np.max(r.llr[monitored] / r.threshold[monitored, None]))
        if monitored.any()
        else math.nan
    )
    return {
        'method': method,
        'hours': hours,
        'false_alarms': len(sprt),
        'per_hour': len(sprt) / hours,
        'max_llr_fraction': peak,
    }


def _names(m: int = 6) -> list[str]:
    return [f'gyro_{i + 1}' for i in range(m)]


def paper_figures(figdir: Path, duration: float) -> dict:
    """Figs. 4-9; returns the numbers quoted on the page."""
    names = _names()
    facts: dict = {}
    nofault_raw = monitor_run(duration, 'none', 'modified', fault=False)
    nofault_mod = monitor_run(duration, 'modified', 'modified', fault=False)
    plot_parity(
        figdir / 'fig4_parity_raw.png',
        nofault_raw.t,
        nofault_raw.parity,
        None,
        names,
        title='Fig. 4: parity vector without compensation (no fault, Table 1 errors, Table 2 '
              'motion)',
    )
    plot_llr(
        figdir / 'fig5_llr_raw_parity.png',
        nofault_raw.t,
        nofault_raw.llr,
        nofault_raw.threshold,
        names,
        title='Fig. 5: LLR of the uncompensated parity, no fault (Modified SPRT)',
        log=True,
    )
    plot_parity(
        figdir / 'fig6_parity_modified.png',
        nofault_mod.t,
        nofault_mod.parity,
        nofault_mod.modified,
        names,
        title='Fig. 6: raw and modified parity (21), no fault',
    )
    plot_llr(
        figdir / 'fig7_llr_modified_parity.png',
        nofault_mod.t,
        nofault_mod.llr,
        nofault_mod.threshold,
        names,
        title='Fig. 7: LLR of the modified parity, no fault (Modified SPRT)',
    )
    fault_mod = monitor_run(duration, 'modified', 'modified', fault=True)
    fault_adv = monitor_run(duration, 'modified', 'advanced', fault=True)
    plot_llr(
        figdir / 'fig8_llr_uncontrolled_fault.png',
        fault_mod.t,
        fault_mod.llr,
        fault_mod.threshold,
        names,
        title='Fig. 8: 10 sigma bias on gyro_3 from 100 s, uncontrolled parity (Modified SPRT)',
        events=[(100.0, 'fault')],
        log=True,
    )
    plot_llr(
        figdir / 'fig9_llr_controlled_fault.png',
        fault_adv.t,
        fault_adv.llr,
        fault_adv.threshold,
        names,
        title='Fig. 9: the same fault, controlled parity (Advanced SPRT)',
        events=[(100.0, 'fault')],
        log=True,
    )
    b = float(nofault_mod.threshold[-1])
    mon = nofault_mod.t >= FIGURE_CALIBRATION
    facts['B'] = b
    facts['fig4_raw_parity_max_degh'] = float(np.max(np.abs(nofault_raw.parity[mon])) / DEG_H)
    facts['fig5_max_llr'] = float(nofault_raw.llr.max())
    facts['fig5_first_cross_s'] = _first_cross(nofault_raw)
    facts['fig6_modified_parity_max_degh'] = float(
        np.max(np.abs(nofault_mod.modified[mon])) / DEG_H
    )
    facts['fig7_max_llr_fraction'] = float(nofault_mod.llr.max() / b)
    healthy = [i for i in range(6) if i != FAULT_SENSOR]
    for key, run in (('fig8', fault_mod), ('fig9', fault_adv)):
        after = run.t >= 100.0
        facts[f'{key}_faulty_cross_s'] = _first_cross(run, [FAULT_SENSOR], after) - 100.0
        facts[f'{key}_healthy_cross_s'] = _first_cross(run, healthy, after) - 100.0
        facts[f'{key}_healthy_max_fraction'] = float(run.llr[after][:, healthy].max() / b)
    return facts


def _first_cross(
    run: Run, cols: Sequence[int] | None = None, mask: np.ndarray | None = None
) -> float:
    llr = run.llr if cols is None else run.llr[:, list(cols)]
    hit = np.max(llr, axis=1) >= run.threshold
    if mask is not None:
        hit &= mask
    k = np.flatnonzero(hit)
    return float(run.t[k[0]]) if k.size else math.nan


def _fmt(x: float, nd: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '–' if x is None or math.isnan(x) else '∞'
    return f'{x:.{nd}f}'


#: where the figures of two commits are compared (scripts/compare_figures.py)
COMPARED = ('The figures of this page made by the commit before the session redesign '
            '(6acd452) and by the current tree in one run, side by side: '
            '[figures_compared.md](figures_compared.md) (`scripts/compare_figures.py`).')


def _page_head(study, sizes: dict, timings: dict) -> list[str]:
    """Return the title, the command and the size of this run (the reader's first question)."""
    L: list[str] = []
    w = L.append
    w("# Results: the paper's simulation reproduced, and the methods compared\n")
    w(f'Every figure and number on this page is made by one command:\n\n    {COMMAND}\n')
    w(
        f"Size of this run: **{sizes['label']}** — Figs. 4–9 over {sizes['duration']:g} s, Monte "
        f"Carlo {study.runs} runs per F/N point, nominal false-alarm runs {sizes['hours']:g} h "
        f"per method. Wall time {timings['total']:.0f} s on this machine ({timings['detail']}).\n"
    )
    w(f'{COMPARED}\n')
    return L


def _setup_lines(d) -> list[str]:
    """Return the set-up: geometry, noise, errors, motion, threshold design ``d``, calibration."""
    from redundant_imu_fdi.config import FdiConfig

    L: list[str] = []
    w = L.append
    w('## Set-up\n')
    w(
        'Dodecahedron of six single-axis gyros (Fig. 3), 50 Hz, white noise sigma = 1 deg/h '
        '(4.8481e-6 rad/s), Table 1 errors (misalignment 5e-4 rad, bias 1 deg/h, scale factor 5 '
        f'ppm, drawn with seed {SEED}), Table 2 motion about the axis (1, 1, 1)/sqrt(3). Design '
        'fault F/N = 6 (a1 = 3 sigma on the parity), false-alarm target 3 years per system: B = '
        f'{d.threshold_arl:.4f} from the ARL of the folded-|p| CUSUM (eq. (7) as written gives '
        f'{d.threshold_eq7:.4f}; the paper prints 5.0813). Calibration (two-stage Kalman filter '
        f'learning the uncertain factors): {FIGURE_CALIBRATION:g} s in Figs. 4–9 (Table 2 motion '
        f'from t = 0); the node default, {FdiConfig.defaults().calibration_time:g} s, in the '
        'nominal false-alarm runs (on smooth random motion 10 s leaves misalignment and bias '
        'confounded).\n'
    )
    return L


def _paper_figure_lines(facts: dict) -> list[str]:
    """Return Figs. 4-9 with their captions, the numbers quoted from ``facts``."""
    L: list[str] = []
    w = L.append
    w('## Figs. 4–9 (Monitor, Table 2 motion, Table 1 errors)\n')
    figs = [
        (
            'fig4_parity_raw.png',
            'Fig. 4 — parity without compensation: it follows the motion (largest component '
            f"{facts['fig4_raw_parity_max_degh']:.1f} deg/h after calibration).",
        ),
        (
            'fig5_llr_raw_parity.png',
            'Fig. 5 — LLR of the uncompensated parity with no fault: it crosses B at t = '
            f"{_fmt(facts['fig5_first_cross_s'], 2)} s and reaches {facts['fig5_max_llr']:.3g} "
            '(the paper: ~5e5, false isolation).',
        ),
        (
            'fig6_parity_modified.png',
            'Fig. 6 — modified parity (21): the misalignment and bias terms removed (largest '
            f"component {facts['fig6_modified_parity_max_degh']:.2f} deg/h after calibration).",
        ),
        (
            'fig7_llr_modified_parity.png',
            'Fig. 7 — LLR of the modified parity, no fault: at most '
            f"{facts['fig7_max_llr_fraction']:.3f} B over the whole run.",
        ),
        (
            'fig8_llr_uncontrolled_fault.png',
            'Fig. 8 — 10 sigma bias on gyro_3 from 100 s, Modified SPRT on the uncontrolled '
            f"parity: gyro_3 crosses B after {_fmt(facts['fig8_faulty_cross_s'], 2)} s and a "
            f"healthy gyro after {_fmt(facts['fig8_healthy_cross_s'], 2)} s (paper: within 0.4 "
            's).',
        ),
        (
            'fig9_llr_controlled_fault.png',
            'Fig. 9 — the same fault, Advanced SPRT (controlled parity): gyro_3 crosses after '
            f"{_fmt(facts['fig9_faulty_cross_s'], 2)} s; the healthy gyros stay at most "
            f"{facts['fig9_healthy_max_fraction']:.3f} B.",
        ),
    ]
    for name, caption in figs:
        w(f'![{name}](figures/{name})\n\n{caption}\n')
    return L


def _montecarlo_lines() -> list[str]:
    """Return Figs. 10-11 and the protocol, quoted from mc/montecarlo.py's docstring (one text)."""
    from redundant_imu_fdi.mc import montecarlo as mc

    L: list[str] = []
    w = L.append
    w('## Figs. 10–11: Monte Carlo of isolation against F/N, all five methods\n')
    paras = mc.__doc__.split('\n\n')
    w('Protocol (the paper gives none; from mc/montecarlo.py):\n')
    w(paras[2] + '\n')
    w(' '.join(paras[3].split()) + '\n')
    w('![montecarlo_isolation.png](figures/montecarlo_isolation.png)\n')
    w('![montecarlo_delay.png](figures/montecarlo_delay.png)\n')
    w(
        "The dashed line on the delay plot is Lorden's lower bound ln(gamma)/I for the same "
        'false-alarm target (gamma = 3 years at 50 Hz, I = F² V_kk / (2 sigma²)); below one '
        'sample (0.02 s) no test can go.\n'
    )
    return L


def _comparison_lines(study, fa: list[dict], sizes: dict) -> list[str]:
    """Return the method comparison table: Monte Carlo points beside the nominal false alarms."""
    fns_table = [f for f in (2.0, 3.0, 4.0, 6.0, 10.0, 20.0) if f in study.fn]
    L: list[str] = []
    w = L.append
    w('## Method comparison\n')
    w(
        'Correct / false isolation (%), mean delay (s) and the delay as a ratio to the Lorden '
        'bound, from the Monte Carlo above; false alarms per hour from nominal runs with '
        f"uncertain factors (SmoothRandom motion, Table 1 errors, {sizes['hours']:g} h per "
        'method, isolating Monitor).\n'
    )
    head = (
        '| method | '
        + ' | '.join(f'F/N {f:g}: correct / false / delay (× bound)' for f in fns_table)
        + ' | false alarms / h (nominal) | max LLR / B (nominal) |'
    )
    w(head)
    w('|' + '---|' * (len(fns_table) + 3))
    fa_by = {r['method']: r for r in fa}
    for mth in study.methods:
        cells = []
        for f in fns_table:
            p = study.point(mth, f)
            cells.append(f'{p.correct_pct:.1f} / {p.false_pct:.1f} / {_fmt(p.delay_mean_s)} '
                         f'({_fmt(p.delay_ratio, 2)})')
        r = fa_by.get(mth, {})
        w(
            f'| {mth} | ' + ' | '.join(cells) + f" | {r.get('per_hour', math.nan):.3g} "
            f"({r.get('false_alarms', '–')} in {r.get('hours', 0):g} h) | "
            f"{_fmt(r.get('max_llr_fraction'), 3)} |"
        )
    w('')
    w(
        "Ambiguous isolations (a healthy sensor's statistic over B at the same epoch as the first "
        'isolation), % of runs: '
        + '; '.join(
            f'{mth}: '
            + ', '.join(f'F/N {f:g} {study.point(mth, f).ambiguous_pct:.1f}' for f in fns_table)
            for mth in study.methods
        )
        + '.\n'
    )
    w('Full table: `figures/montecarlo.csv` / `figures/montecarlo.json`.\n')
    return L


def _difference_lines(d) -> list[str]:
    """Return where the reproduction differs from the paper and why (threshold ``d`` quoted)."""
    L: list[str] = []
    w = L.append
    w('## Where the reproduction differs from the paper, and why\n')
    for item in (
        f'**Threshold.** B = {d.threshold_arl:.3f} from the run length of the CUSUM actually run '
        '(Markov chain ARL of the folded |p|, union bound over the six sensors) for 3 years '
        "between false alarms of the set; the paper's 5.0813 cannot be reproduced from its eq. "
        f'(7) with any reading of the units (eq. (7) as written gives {d.threshold_eq7:.3f}). A '
        "smaller B detects sooner and alarms far more often; with 5.08 the uncontrolled test's "
        'healthy LLRs cross more readily, which is the effect Figs. 8 and 11 show.',
        "**Noise sigma.** Not given; 1 deg/h is chosen (Fig. 4's parity is of that order). Every "
        'statistic is normalised by sigma, so the Monte Carlo does not depend on it; Figs. 4–9 '
        'do through the ratio of the uncertain factors to the noise.',
        '**Axis of Table 2.** Not given; (1, 1, 1)/sqrt(3), which excites all three body axes '
        "and so every sensor's misalignment.",
        '**Monte Carlo protocol.** Not given; the one above (onset 5 s, horizon 10 s, first '
        "isolation decides). Under the first-isolation rule the Modified SPRT's healthy LLRs "
        'rarely win the race against the faulty one at our B, so its false-isolation curve stays '
        "low; the paper's rising false isolations of Fig. 11 match the 'ambiguous' count (a "
        'healthy LLR over B at the same time), which grows with F/N for the uncontrolled test.',
        '**No uncertain factors in Figs. 10–11**, as in the paper: the parity is generated '
        'directly in the parity basis (no Kalman filter); the effect of the uncertain factors is '
        'measured separately by the nominal false-alarm runs.',
        "**Delay.** Counted as faulty samples used (N ≥ 1) / rate, the convention of Lorden's "
        'bound.',
        "**Peer methods** (GLT, PX4 selector, Nikiforov) are not in the paper; PX4's default "
        'thresholds (7 deg/s, 15 deg) are sized for MEMS gyros and detect nothing at 1 deg/h '
        'noise, which is the honest result of the comparison.',
    ):
        w(f'- {item}')
    w('')
    return L


def write_page(out: Path, facts: dict, study, fa: list[dict], sizes: dict, timings: dict,
               real: str = '', accel: Sequence = ()) -> Path:
    """
    Write results.md in ``out`` from the studies' figures; return its path.

    The page is its sections in order (each made by one function above), then ``real``: the
    real-data sections' markdown, made by their own modules.
    """
    from redundant_imu_fdi.core.geometry import Geometry
    from redundant_imu_fdi.core.threshold import design_threshold

    d = design_threshold(6.0, Geometry.dodecahedron(), np.full(6, DEG_H), 50.0, 9.4608e7)
    L = _page_head(study, sizes, timings) + _setup_lines(d) + _paper_figure_lines(facts)
    L += _montecarlo_lines() + _comparison_lines(study, fa, sizes)
    if accel:
        _accel_mc(L.append, accel)
    L += _difference_lines(d)
    if real:
        L.append(real)
    page = out / 'results.md'
    page.write_text('\n'.join(L) + '\n', encoding='utf-8')
    return page


ACCEL_GEOMETRIES = ('three_imus', 'mimu4444')


def accel_studies(sizes: dict, seed: int, quick: bool, workers: int) -> list:
    """
    Return the accelerometers' F/N curves.

    mc.accel_protocol per geometry, the Advanced SPRT, written as
    figures/montecarlo_accel_<geometry>.*.
    """
    from redundant_imu_fdi.mc import montecarlo as mc

    out = []
    for name in ACCEL_GEOMETRIES:
        pr = mc.accel_protocol(name, chunk=100 if quick else 1000)
        out.append(
            (
                name,
                mc.run_study(
                    ['advanced'], sizes['accel_fn'], sizes['accel_runs'], seed, pr, workers=workers
                ),
            )
        )
    return out


def _accel_mc(w, accel) -> None:
    w('### Monte Carlo: accelerometers\n')
    w(
        "The same protocol on the accelerometers' axes (`mc.accel_protocol`): after the "
        'lever-arm compensation their parity is white noise plus the fault, so F/N is in units '
        'of the accelerometer noise (a 1 m/s² bias on a 0.05 m/s² accelerometer is F/N = 20). '
        "Advanced SPRT, the node's defaults (design F/N 6, 3 years per set of accelerometers), "
        'threshold designed for each geometry. Still or slow motion, as Figs. 10–11: in a turn '
        "the compensation's variance lowers the test scale (test/test_accel.py: at 34 rad/s on "
        '1.3 cm arms a 1 m/s² bias is still isolated within 0.02 s).\n'
    )
    fns = [f for f in (2.0, 3.0, 4.0, 6.0, 10.0, 20.0) if f in accel[0][1].fn]
    w(
        '| geometry | runs | B | '
        + ' | '.join(f'F/N {f:g}: correct / false / delay s (× bound)' for f in fns)
        + ' |'
    )
    w('|' + '---|' * (len(fns) + 3))
    for name, st in accel:
        cells = []
        for f in fns:
            p = st.point('advanced', f)
            cells.append(
                f'{p.correct_pct:.1f} / {p.false_pct:.1f} / {_fmt(p.delay_mean_s)} '
                f'({_fmt(p.delay_ratio, 2)})'
            )
        w(
            f'| {st.protocol.label} | {st.runs} | {st.points[0].threshold:.3f} | '
            + ' | '.join(cells)
            + ' |'
        )
    w('')
    for name, _ in accel:
        for kind in ('isolation', 'delay'):
            w(
                f'![montecarlo_accel_{name}_{kind}.png]'
                f'(figures/montecarlo_accel_{name}_{kind}.png)\n'
            )
    w('Tables: `figures/montecarlo_accel_<geometry>.csv` / `.json`.\n')


def _arguments(argv: Sequence[str] | None) -> argparse.Namespace:
    """Return the command line read (--out, --quick, --workers, --seed, --realdata, --flights)."""
    ap = argparse.ArgumentParser(
        prog='redundant_imu_fdi.cli.results', description=__doc__.strip().splitlines()[0]
    )
    ap.add_argument('--out', default='docs', help='directory of results.md (figures/ under it)')
    ap.add_argument('--quick', action='store_true', help="tiny sizes (the test suite's run)")
    ap.add_argument(
        '--workers', type=int, default=2, help='processes for the Monte Carlo (default 2)'
    )
    ap.add_argument('--seed', type=int, default=0, help='Monte Carlo seed')
    ap.add_argument(
        '--realdata',
        metavar='PATH',
        default=None,
        help="MIMU4444 recordings (exp_*/data.bin) or one imported bag for the 'Real "
        "recordings' section (default ../shared/realdata/mimu4444 from the repo root; "
        'with --quick the committed excerpt bags/mimu4444_exp1_excerpt.mcap)',
    )
    ap.add_argument(
        '--flights',
        metavar='DIR',
        default=None,
        help="quadrotor flights (*/path_*/IMU_1.csv) for the 'Real flights' section (default "
        '../shared/realdata/ansfl_quad from the repo root; skipped with --quick)',
    )
    return ap.parse_args(argv)


def _sizes(quick: bool, workers: int) -> dict:
    """Return the size of every study: the test suite's tiny run (quick) or the page's."""
    from redundant_imu_fdi.mc import montecarlo as mc

    if quick:
        return {
            'label': 'quick (--quick)',
            'duration': 110.0,
            'runs': 100,
            'fn': [0.0, 2.0, 4.0, 10.0, 20.0],
            # 36 s: the defaults' 30 s calibration, then 6 s of the isolating Monitor per method
            # (the path that counts false isolations and the peak LLR / B; no rate to quote)
            'hours': 0.01,
            'workers': 1,
            'accel_runs': 100,
            'accel_fn': [0.0, 4.0, 10.0],
        }
    return {
        'label': 'full',
        'duration': 180.0,
        'runs': 10_000,
        'fn': list(mc.DEFAULT_FN),
        'hours': 1.0,
        'workers': workers,
        'accel_runs': 2000,
        'accel_fn': [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0],
    }


def _gyro_study(sizes: dict, seed: int, quick: bool, figdir: Path):
    """Return the Monte Carlo of every method (Figs. 10-11), its tables written in figdir."""
    from redundant_imu_fdi.core.methods import METHODS
    from redundant_imu_fdi.mc import montecarlo as mc

    from .common import progress_bar

    protocol = mc.Protocol(chunk=100 if quick else 2000)
    n_tasks = len(mc.tasks(METHODS, sizes['fn'], sizes['runs'], seed, protocol))
    bar = progress_bar(n_tasks, 'montecarlo', 'chunk')
    try:
        study = mc.run_study(METHODS, sizes['fn'], sizes['runs'], seed, protocol,
                             workers=sizes['workers'], progress=bar.update)
    finally:
        bar.close()
    mc.write_outputs(study, figdir)
    return study


def _real_sections(args: argparse.Namespace, figdir: Path) -> str:
    """Return the real-data sections' markdown (recordings; flights unless --quick)."""
    from . import results_flight, results_real

    source = Path(args.realdata) if args.realdata else (
        results_real.EXCERPT if args.quick else results_real.DEFAULT_SOURCE)
    real = results_real.section(source, figdir, inject_accel=not args.quick)
    if args.quick:
        real += (f'## {results_flight.TITLE}\n\nNot run with --quick '
                 '(about 600 runs of the offline pipeline); `make results` runs it.\n')
    else:
        real += results_flight.section(
            Path(args.flights) if args.flights else results_flight.DEFAULT_SOURCE, figdir,
            progress=lambda name: print('flights:', name, flush=True))
    return real


def main(argv: Sequence[str] | None = None) -> int:
    """Make docs/results.md: the paper's figures, the Monte Carlo, the real-data sections."""
    from redundant_imu_fdi.core.methods import METHODS
    from redundant_imu_fdi.mc import montecarlo as mc

    args = _arguments(argv)
    out = Path(args.out)
    figdir = out / 'figures'
    figdir.mkdir(parents=True, exist_ok=True)
    sizes = _sizes(args.quick, args.workers)
    t0 = time.perf_counter()
    facts = paper_figures(figdir, sizes['duration'])
    t1 = time.perf_counter()
    study = _gyro_study(sizes, args.seed, args.quick, figdir)
    accel = accel_studies(sizes, args.seed, args.quick, sizes['workers'])
    for name, st in accel:
        mc.write_outputs(st, figdir, stem=f'montecarlo_accel_{name}')
    t2 = time.perf_counter()
    fa = [
        nominal_false_alarms(mth, sizes['hours'], seed=SEED + 1 + j)
        for j, mth in enumerate(METHODS)
    ]
    t3 = time.perf_counter()
    real = _real_sections(args, figdir)
    t4 = time.perf_counter()
    timings = {
        'total': t4 - t0,
        'detail': f'Figs. 4–9 {t1 - t0:.0f} s, Monte Carlo {t2 - t1:.0f} s, '
        f'nominal runs {t3 - t2:.0f} s, real recordings {t4 - t3:.0f} s',
    }
    page = write_page(out, facts, study, fa, sizes, timings, real, accel)
    print(
        f"wrote {page} and {len(list(figdir.glob('*.png')))} figures in {figdir} "
        f"({timings['total']:.0f} s: {timings['detail']})"
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
