"""Monte Carlo of Figs. 10-11 (mc/montecarlo.py): outcomes, seeding, Dask, outputs."""
from __future__ import annotations

import csv
import json
import math

import pytest

from redundant_imu_fdi.mc import montecarlo as mc

PROTOCOL = mc.Protocol(chunk=200)


def _numbers(study: mc.Study) -> list[tuple]:
    return [
        (
            p.method,
            p.fn,
            p.runs,
            p.correct_pct,
            p.false_pct,
            p.missed_pct,
            p.delay_mean_s,
            p.delay_p95_s,
        )
        for p in study.points
    ]


def test_advanced_isolates_a_10_sigma_bias():
    study = mc.run_study(['advanced'], [0.0, 10.0], runs=600, seed=11, protocol=PROTOCOL)
    p10, p0 = study.point('advanced', 10.0), study.point('advanced', 0.0)
    # Isolation errors at F/N = 10 are rare (Fig. 10: ~100 %); 95 % leaves room for ~30
    # wrong runs of 600, far more than the binomial spread of a rate below 1 %.
    assert p10.correct_pct > 95.0
    # B is designed for 3 years between false alarms; 600 runs x 15 s is 2.5 h: a false
    # alarm before onset has probability ~1e-4 over the whole study.
    assert p10.false_pct <= 1.0
    assert p10.missed_pct == 0.0
    assert p0.correct_pct + p0.false_pct <= 1.0  # no fault: nothing to isolate
    assert p0.missed_pct >= 99.0
    # delay: at least one sample (N >= 1), and at F/N = 10 (I = 25 per sample) a few samples
    assert 1.0 / PROTOCOL.sample_rate <= p10.delay_mean_s <= p10.delay_p95_s < 0.2
    assert math.isnan(p0.delay_mean_s)
    assert p10.threshold > 0


def test_modified_falsely_isolates_more_than_advanced_at_high_fn():
    # Fig. 11 vs Fig. 10: without control the healthy sensors' LLRs rise with the fault
    # (the parity components are correlated, |rho| = 0.447), so the uncontrolled test
    # isolates a healthy sensor more often. Common random numbers make this paired.
    study = mc.run_study(['advanced', 'modified'], [20.0], runs=400, seed=3, protocol=PROTOCOL)
    adv, mod = study.point('advanced', 20.0), study.point('modified', 20.0)
    assert adv.false_pct <= mod.false_pct
    assert adv.correct_pct >= mod.correct_pct


def test_numbers_do_not_depend_on_what_else_is_asked():
    a = mc.run_study(['advanced', 'modified'], [4.0, 8.0], runs=250, seed=5, protocol=PROTOCOL)
    b = mc.run_study(['modified'], [8.0], runs=250, seed=5, protocol=PROTOCOL)
    assert _numbers(b)[0] == _numbers(a)[3]
    c = mc.run_study(['advanced'], [4.0], runs=250, seed=6, protocol=PROTOCOL)
    assert _numbers(c)[0] != _numbers(a)[0]  # another seed, other draws


def test_dask_cluster_gives_the_same_numbers_as_the_local_run():
    distributed = pytest.importorskip('distributed')
    kw = {
        'methods': ['advanced', 'modified'],
        'fns': [3.0, 6.0],
        'runs': 300,
        'seed': 9,
        'protocol': PROTOCOL,
    }
    local = mc.run_study(**kw)
    with distributed.LocalCluster(
        host='127.0.0.1', n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = mc.run_study(**kw, scheduler=cluster.scheduler_address)
    assert _numbers(remote) == _numbers(local)


def test_outputs_have_the_columns_and_the_lorden_bound(tmp_path):
    study = mc.run_study(['advanced'], [0.0, 6.0], runs=200, seed=1, protocol=PROTOCOL)
    paths = mc.write_outputs(study, tmp_path)
    with paths['csv'].open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == mc.CSV_COLUMNS
    assert [float(r['fn']) for r in rows] == [0.0, 6.0]
    doc = json.loads(paths['json'].read_text())
    assert doc['protocol']['onset'] == 5.0 and doc['runs'] == 200
    # ln(gamma) / I with gamma = 3 years at 50 Hz, I = (F/N)^2 V_kk / 2, V_kk = 1/2
    gamma = 9.4608e7 * 50.0
    assert doc['points'][1]['lorden_bound_s'] == pytest.approx(
        math.log(gamma) / (36 * 0.25) / 50.0, rel=1e-3
    )
    for key in ('isolation_png', 'delay_png'):
        assert paths[key].stat().st_size > 1000
