"""
A full replay without plots holds bounded memory: nothing per epoch is kept for the summary.

Only the plots need every epoch's statistics (cli/replay._Series, ~170 bytes an epoch with six
gyros); without them the full pass folds the epochs into the summary's maxima block by block, as
--summary-only does, and writes fdi.mcap as it goes.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from redundant_imu_fdi.bench.replay import make_bag
from redundant_imu_fdi.cli import replay as replay_cli
from redundant_imu_fdi.cli.replay import run_replay
from redundant_imu_fdi.config import FdiConfig

SHORT_S, LONG_S = 100.0, 400.0  # 50 Hz: 5000 and 20000 epochs
TIMED_KEYS = ('elapsed_s', 'epochs_per_second', 'setup_s')


class _Bags(dict):
    """Duration -> bag, each made when first asked for (the unit test needs the short one only)."""

    def __init__(self, tmp):
        super().__init__()
        self.tmp = tmp

    def __missing__(self, duration: float):
        self[duration] = make_bag(self.tmp / f'b{duration:g}.mcap', duration)
        return self[duration]


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    return _Bags(tmp_path_factory.mktemp('memory'))


def _cfg() -> FdiConfig:
    return FdiConfig.defaults().replace(event_log='', calibration_file='')


def _peak_bytes(bag, out, keep_series: bool) -> tuple[int, dict]:
    """Peak of the Python-traced memory over one full replay without plots, and its summary."""
    tracemalloc.start()
    try:
        run = run_replay(bag, _cfg(), out, plots=False, keep_series=keep_series)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak, run.summary


def _counts(path) -> dict[str, int]:
    """Topic -> messages in the MCAP at ``path``."""
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        return {c.topic: int(c.msgcount) for c in r.connections}


def test_full_replay_without_plots_does_not_grow_with_the_epochs(bags, tmp_path):
    """
    The traced peak of a 4x longer log grows < 40 bytes per added epoch.

    Kept, the series alone would add ~170 bytes an epoch (t, B, llr, parity, modified parity:
    6 x 3 + 2 doubles, 6 flags), its summary's llr / B over the whole series ~100 more. 40 bytes
    an epoch leaves room for what legitimately grows a little (the writer's chunk index, one
    entry a chunk; the epoch counters' ints); measured ~5 bytes an epoch. Both lengths after a
    warm-up run (kernels, threshold designs), so neither pays a one-time cost.
    """
    run_replay(bags[SHORT_S], _cfg(), tmp_path / 'warm', plots=False)
    short, s_short = _peak_bytes(bags[SHORT_S], tmp_path / 'short', False)
    long_, s_long = _peak_bytes(bags[LONG_S], tmp_path / 'long', False)
    added = s_long['epochs'] - s_short['epochs']
    assert added >= 14000, (s_short['epochs'], s_long['epochs'])
    assert long_ - short < 40 * added, (short, long_, added)


def test_kept_series_is_what_grows(bags, tmp_path):
    """The check above can fail: keeping the series (keep_series) adds > 150 bytes an epoch."""
    run_replay(bags[SHORT_S], _cfg(), tmp_path / 'warm', plots=False)
    short, s_short = _peak_bytes(bags[SHORT_S], tmp_path / 'short', True)
    long_, s_long = _peak_bytes(bags[LONG_S], tmp_path / 'long', True)
    assert long_ - short > 150 * (s_long['epochs'] - s_short['epochs'])


def test_folded_and_kept_series_give_the_same_outputs(bags, tmp_path):
    """
    summary.json (but its timings) is the same folded or kept, fdi.mcap has the same messages.

    The maxima are exact (a max of the same doubles, in blocks or at once), so equality.
    fdi.mcap is compared by its messages per topic: its bytes differ between two runs of the same
    command too, so they cannot tell the two passes apart. The 100 s log (5000 epochs) folds a
    full block of cli/replay's 4096 epochs (calibration, the fault at 65 s and its isolation)
    and a partial one of 904: both fold paths and a boundary between blocks (the 400 s log the
    memory tests need adds only more full blocks).
    """
    epochs = SHORT_S * FdiConfig.defaults().sample_rate
    assert replay_cli._Peaks.BLOCK < epochs < 2 * replay_cli._Peaks.BLOCK
    folded = run_replay(bags[SHORT_S], _cfg(), tmp_path / 'folded', plots=False)
    kept = run_replay(bags[SHORT_S], _cfg(), tmp_path / 'kept', plots=False, keep_series=True)
    a = {k: v for k, v in folded.summary.items() if k not in TIMED_KEYS}
    b = {k: v for k, v in kept.summary.items() if k not in TIMED_KEYS}
    assert a == b
    assert a['isolations'] and a['max_llr_fraction_of_threshold'] is not None
    assert _counts(tmp_path / 'folded' / 'fdi.mcap') == _counts(tmp_path / 'kept' / 'fdi.mcap')
    s = kept.series
    llr, b_ = s.llr[:s.n], s.b[:s.n]
    k = b_ > 0
    at_once = np.max(llr[k] / b_[k, None], axis=0)  # the whole series in one expression
    assert list(s.fraction_max()) == list(at_once)
    assert list(folded.series.fraction_max()) == list(at_once)
    assert list(folded.series.llr_max()) == list(np.max(llr, axis=0))
