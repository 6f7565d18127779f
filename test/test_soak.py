"""
Soak and false alarms through the Monitor.

The 1-hour soak runs here; the full 6 hours runs in `make bench` (bench/soak.py, the
same function), since 6 h at 50 Hz is 1.08 M Monitor epochs, more than this file's
share of the test budget.

Both run the FastMonitor, the Monitor the node runs by default (parameter ``compiled``): its
epochs are the core's to rounding, per element (test_fast_equivalence.py,
test_kernel_contract.py), and at 7x less CPU per epoch an hour of epochs fits here.
"""
from __future__ import annotations


from redundant_imu_fdi.bench.soak import soak
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.fast.monitor import FastMonitor
from redundant_imu_fdi.sim import ConstantRate, simulate


def test_one_hour_nominal_soak_with_uncertain_factors_has_no_isolation() -> None:
    """
    Table 1 errors, SmoothRandom motion (not Table 2), node defaults (3-year MTBF).

    P(false alarm of the set in 1 h) ~ 1 h / 26280 h = 4e-5 by design, so any isolation is a defect
    (a growing LLR from uncompensated factors), not chance.
    """
    r = soak(1.0, seed=11, compiled=True)
    assert r['epochs'] == 180_000 and r['monitor'] == 'compiled'
    assert r['isolations'] == 0, r['events']
    frac = r['max_llr_fraction_of_B']
    print(f"\n1 h soak: max LLR = {r['max_llr']:.3f} = {frac:.3f} B (B = {r['threshold']:.3f})")
    assert 0.0 < frac < 1.0


def test_soak_in_kernel_blocks_gives_the_per_epoch_result() -> None:
    """
    The soak's block path (run_kernel over a chunk) against FastMonitor.update epoch by epoch.

    6 minutes (calibration, then 16500 monitoring epochs): epochs, events, the peak LLR, its
    stamp and B exactly equal; the one-hour soak above runs the block path.
    """
    a, b = soak(0.1, seed=11, compiled=True), soak(0.1, seed=11, compiled=True, blocks=False)
    for r in (a, b):
        r.pop('wall_s')
    assert a == b and a['epochs'] == 18_000 and a['max_llr'] > 0.0


def test_false_alarm_rate_through_monitor_agrees_with_design() -> None:
    """
    White noise, no uncertain factors, B designed for a 60 s system MTBF.

    After each false isolation the Monitor is reset (1 s calibration, not counted).

    ~2400 s of monitoring gives ~40 alarms if the design holds: the mean of 40
    exponential run lengths has a relative std of 1/sqrt(40) = 16 %, so a factor of 2 (the
    tolerance of the core issue) is > 4 std away; the design's union bound over sensors
    (each gets 6 x 60 s) may only lengthen the measured MTBF, which the factor also covers.
    """
    target = 60.0
    # the design's own noise (configured): a learned one covers the data, so it is above
    # the truth by its sampling error and the measured MTBF would be longer than designed
    cfg = FdiConfig.paper(false_alarm_mtbf=target, calibration_time=1.0)
    g = cfg.geometry()
    mon = FastMonitor(g, cfg.monitor_config())
    monitoring_s, alarms, healthy = 0.0, 0, set()
    period = cfg.period
    for chunk in range(5):
        sim = simulate(g, 520.0, cfg.sample_rate, ConstantRate(), errors=None, seed=900 + chunk,
                       t0=chunk * 520.0)
        for stamp, row in zip(sim.t.tolist(), sim.measurements):
            r = mon.update(stamp, row)
            if r.mode.value == 'monitoring':
                monitoring_s += period
            if r.events:
                alarms += 1
                healthy.update(e.reason for e in r.events)
                mon.reset()
    assert mon.fast_epochs > 0.9 * monitoring_s / period  # the compiled path ran them
    assert alarms >= 5, f'{alarms} false alarms in {monitoring_s:.0f} s'
    measured = monitoring_s / alarms
    print(f'\nmeasured system MTBF {measured:.1f} s over {alarms} alarms (target {target} s)')
    assert target / 2 <= measured <= 2 * target
    assert healthy == {'sprt'}
