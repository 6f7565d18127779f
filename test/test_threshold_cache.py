"""
Threshold roots kept across processes (redundant_imu_fdi/threshold_cache.py).

And the detector's B-only design: the same B as the full design, not recomputed once kept.
"""
from __future__ import annotations

import contextlib
import json

import numpy as np
import pytest

from redundant_imu_fdi import threshold_cache
from redundant_imu_fdi.blas import one_thread
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core import threshold


@pytest.fixture
def fresh(tmp_path, monkeypatch):
    """Give an empty cache directory and no roots known in this process."""
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', {})
    threshold._cached_threshold.cache_clear()
    threshold_cache._loaded.clear()
    yield tmp_path
    threshold._cached_threshold.cache_clear()


def _design(geometry, mtbf=3.0e6):
    return threshold.design_b(6.0, geometry, np.full(geometry.m, 1e-3), 50.0, mtbf)


def test_design_b_is_the_full_designs_threshold(fresh):
    g = FdiConfig.defaults().geometry().subset([0, 1, 2, 4, 5])
    full = threshold.design_threshold(6.0, g, np.full(5, 1e-3), 50.0, 3.0e6)
    assert _design(g) == full.threshold


def test_roots_saved_then_loaded_give_the_same_b_without_the_chain(fresh, monkeypatch):
    g = FdiConfig.defaults().geometry()
    b = _design(g)
    roots = dict(threshold.KNOWN_ROOTS)
    assert roots
    threshold_cache.save()
    doc = json.loads(threshold_cache.path().read_text())
    assert list(doc['by_tag']) == [threshold_cache.tag()]
    # a new process: nothing known, the file read back; the chain must not run
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', {})
    threshold._cached_threshold.cache_clear()
    threshold_cache._loaded.clear()
    assert threshold_cache.load() == len(roots)
    assert threshold.KNOWN_ROOTS == roots

    def no_chain(*a, **k):
        raise AssertionError('threshold_for_arl ran although its root was kept')

    monkeypatch.setattr(threshold, 'threshold_for_arl', no_chain)
    assert _design(g) == b


def test_roots_of_another_tag_or_with_the_cache_off_are_not_used(fresh, monkeypatch):
    p = threshold_cache.path()
    p.parent.mkdir(parents=True)
    p.write_text(json.dumps({'by_tag': {'numpy 0.0, other': {'4.2426:1.0': 1.0}}}))
    assert threshold_cache.load() == 0 and threshold.KNOWN_ROOTS == {}
    threshold_cache._loaded.clear()
    _design(FdiConfig.defaults().geometry())
    threshold_cache.save()
    tags = json.loads(p.read_text())['by_tag']
    assert len(tags) == 2 and 'numpy 0.0, other' in tags  # kept, not used
    monkeypatch.setenv(threshold_cache.DISABLE_ENV, '1')
    monkeypatch.setattr(threshold, 'KNOWN_ROOTS', {})
    threshold_cache._loaded.clear()
    assert threshold_cache.load() == 0 and threshold.KNOWN_ROOTS == {}


def test_the_tag_names_the_threads_the_root_finds_run_on(monkeypatch):
    """
    Pinned (blas.pin_designs: the faces, conftest), one thread whatever the process has.

    Unpinned (the core alone), the process's threads. Two threads here are raised by
    threadpoolctl: their text is what the tag reads (their bits are not a 2-thread process's,
    test_blas.py starts processes for those).
    """
    threadpoolctl = pytest.importorskip('threadpoolctl', reason='it sets the threads read here')
    with threadpoolctl.threadpool_limits(limits=2, user_api='blas'):
        monkeypatch.setattr(threshold, 'ROOT_CONTEXT', one_thread)
        assert 'blas threads 1,' in threshold_cache.tag()
        monkeypatch.setattr(threshold, 'ROOT_CONTEXT', contextlib.nullcontext)
        assert 'blas threads 2,' in threshold_cache.tag()
