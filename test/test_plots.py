"""
Plots a person reads right: the data behind them and the drawing rules.

The replay's plotted series are NaN (a gap) for a sensor once it is isolated, where the Monitor
reports 0; sensor colours never repeat and are never the threshold's black or the events' grey;
a fleet's dated axis spans its logs, not years.
"""
from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest
from redundant_imu_fdi.cli import fleet_report
from redundant_imu_fdi.cli.plots import EVENT_STYLE, plot_llr, plot_parity, sensor_colours
from redundant_imu_fdi.cli.replay import _Series
from redundant_imu_fdi.core.geometry import Geometry
from redundant_imu_fdi.core.monitor import Monitor, MonitorConfig
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom

SIGMA = 4.8481e-6


def _series_with_an_isolation():
    g = Geometry.dodecahedron()
    sim = simulate(g, 14.0, 50.0, trajectory=SmoothRandom(std=math.radians(10.0), seed=4),
                   noise_std=SIGMA, seed=4,
                   faults=[Fault(sensor=2, kind='bias', onset=10.0, size=20.0)])
    mon = Monitor(g, MonitorConfig.for_geometry(g, SIGMA, 50.0, calibration_time=5.0))
    s = _Series(16, 6)  # grows as it goes
    events = []
    for k, t in enumerate(sim.t):
        r = mon.update(1_700_000_000.0 + t, sim.measurements[k])
        s.add(r)
        events += r.events
    return s, events


def test_an_isolated_sensors_plotted_series_is_nan_after_isolation_and_drawn_before():
    s, events = _series_with_an_isolation()
    (ev,) = [e for e in events if e.sensor_index >= 0]
    assert ev.sensor_name == 'gyro_3'
    after = s.t[: s.n] > ev.stamp
    at = s.t[: s.n] == ev.stamp
    for name in ('llr', 'parity', 'modified'):
        y = s.plotted(name)
        assert np.all(np.isnan(y[after, 2])), name  # a gap, not a flat 0
        before = ~after & np.isfinite(s.parity[: s.n, 2])  # processed epochs before it
        assert np.all(np.isfinite(y[before, 2])), name
        others = np.delete(np.arange(6), 2)
        assert not np.isnan(y[after][:, others][np.isfinite(s.parity[: s.n][after][:, others])]
                            ).any()
    # the isolating epoch is drawn (the statistic over B), the gap starts after it
    assert s.plotted('llr')[at, 2] > s.b[: s.n][at]
    # the stored series (summary figures read them) keep the Monitor's values
    assert np.all(s.llr[: s.n][after, 2] == 0.0)


@pytest.mark.parametrize('m', [4, 6, 9, 12, 18, 24, 48])
def test_sensor_colours_never_repeat_and_are_never_black_or_grey(m):
    # matplotlib imported where it is used (as cli/plots.py does): not in every process that
    # collects this module
    from matplotlib.colors import to_rgb

    colours = [to_rgb(c) for c in sensor_colours(m)]
    assert len(colours) == m and len(set(colours)) == m
    for r, g, b in colours:
        assert max(r, g, b) - min(r, g, b) > 0.05  # not a grey (nor black)
    event = to_rgb(EVENT_STYLE['color'])
    assert event not in colours


def test_plots_draw_with_gaps_events_and_a_highlight(tmp_path):
    s, events = _series_with_an_isolation()
    t = s.t[: s.n] - s.t[0]
    marks = [(e.stamp - s.t[0], f'{e.sensor_name} ({e.reason})') for e in events]
    plot_llr(tmp_path / 'llr.png', t, s.plotted('llr'), s.b[: s.n],
             [f'gyro_{i}' for i in range(1, 7)], events=marks, highlight=[2])
    plot_parity(tmp_path / 'parity.png', t, s.plotted('parity'), s.plotted('modified'),
                [f'gyro_{i}' for i in range(1, 7)], events=marks)
    assert (tmp_path / 'llr.png').stat().st_size > 10_000
    assert (tmp_path / 'parity.png').stat().st_size > 10_000


def test_a_fleets_dated_axis_spans_its_logs():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.dates as mdates
    import matplotlib.pyplot as plt

    start = dt.datetime(2026, 5, 1, 12, 0, tzinfo=dt.timezone.utc)
    x = [start, start + dt.timedelta(minutes=20)]
    fig, ax = plt.subplots()
    ax.plot(x, [1, 2])
    fleet_report._fit_dates(ax, x)
    lo, hi = (mdates.num2date(v) for v in ax.get_xlim())
    assert start - dt.timedelta(minutes=2) <= lo < start
    assert x[-1] < hi <= x[-1] + dt.timedelta(minutes=2)
    plt.close(fig)
    # one log, or logs starting at one instant: by index, not on a date axis spanning years
    logs = [{'first_stamp': 1.7e9, 'name': 'a'}, {'first_stamp': 1.7e9, 'name': 'b'}]
    assert fleet_report._x(logs)[0] == [1, 2]
    assert fleet_report._x(logs[:1])[0] == [1]


def test_a_replay_that_never_ends_calibration_plots_without_a_runtime_warning(tmp_path):
    """B is NaN throughout (noise still being learned): no 'All-NaN slice' on the terminal."""
    import warnings

    from redundant_imu_fdi.cli.main import main

    bag = tmp_path / 'short.mcap'
    assert main(['simulate', str(bag), '--duration', '5', '--rate', '50']) == 0
    with warnings.catch_warnings():
        warnings.simplefilter('error', RuntimeWarning)
        assert main(['replay', str(bag), '--out', str(tmp_path / 'r')]) == 0
    assert (tmp_path / 'r' / 'llr.png').stat().st_size > 10_000
