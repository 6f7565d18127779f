"""
The Monitor's state contract (core/monitor_state.py): one table, refused by name, round trips.

The state object is what the compiled Monitor shares with the core; these tests hold it to
its spec without numba (the layout the kernel reads is checked where numba is present).
"""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from redundant_imu_fdi.config import FdiConfig
from redundant_imu_fdi.core import monitor_state as ms
from redundant_imu_fdi.core.monitor import Mode, Monitor
from redundant_imu_fdi.core.monitor_state import Dims, FIELDS, MonitorState, SPEC, spec_order
from redundant_imu_fdi.sim import Fault, simulate, SmoothRandom

RATE = 50.0
DIMS = Dims(m=6, ma=5, ndev=5, dmax=1, calibrating=False, stamp_ring=64, guard_ring=16)


def _monitor(seconds: float, calibration_time: float = 2.0, **kw) -> Monitor:
    """Return a core Monitor (six gyros, noise estimated, tracking, motion model) after data."""
    cfg = FdiConfig.from_mapping({'calibration_time': calibration_time, 'noise_std': [0.0],
                                  'tracking_time': 30.0, 'motion_model': True, **kw})
    sim = simulate(cfg.geometry(), seconds, RATE, SmoothRandom(seed=5), noise_std=5e-4, seed=5,
                   faults=[Fault(4, 'bias', seconds - 1.5, size=40.0)] if seconds > 3 else [])
    mon = Monitor(cfg.geometry(), cfg.monitor_config())
    for k in range(len(sim.t)):
        mon.update(float(sim.t[k]), sim.measurements[k])
    return mon


def test_the_table_names_each_field_once_with_a_known_kind_dtype_and_dims():
    """One row per field; every symbolic dim is one Dims resolves; owners are classes."""
    assert len(SPEC) == len(FIELDS)
    for f in FIELDS:
        assert f.kind in ms.KINDS, f.name
        assert f.dtype in (ms.F8, ms.I8, ms.B1), f.name
        assert all(isinstance(DIMS.size(s), int) for s in f.shape), f.name
        assert f.owner[0].isupper(), f.name
    layout = spec_order()
    packed = [n for names in layout.values() for n in names]
    assert sorted(packed) == sorted(f.name for f in FIELDS if f.kind != ms.ARG)


def test_a_layout_without_a_field_or_with_one_the_spec_lacks_is_refused_by_name():
    layout = {k: list(v) for k, v in spec_order().items()}
    layout['fb'].remove('motion.env')
    with pytest.raises(ValueError, match=r'monitor state field motion\.env: missing from the '
                                         r'layout of fb'):
        MonitorState(DIMS, layout)
    layout = {k: list(v) for k, v in spec_order().items()}
    layout['cf'].append('monitor.not_a_field')
    with pytest.raises(ValueError, match=r'monitor state field monitor\.not_a_field: not in the '
                                         r'spec'):
        MonitorState(DIMS, layout)
    layout = {k: list(v) for k, v in spec_order().items()}
    layout['fb'].append('health.samples')  # an int field in the float buffer
    with pytest.raises(ValueError, match=r'health\.samples: in fb, the spec keeps it in ib'):
        MonitorState(DIMS, layout)


def test_a_state_missing_a_field_or_holding_an_extra_one_is_refused_by_name():
    st = MonitorState(DIMS)
    st.check()
    del st.views['sprt.llr']
    with pytest.raises(ValueError, match=r'monitor state field sprt\.llr: missing from the state'):
        st.check()
    st = MonitorState(DIMS)
    st.args['guard.extra'] = np.zeros(3)
    with pytest.raises(ValueError, match=r'monitor state field guard\.extra: not in the spec'):
        st.check()


@pytest.mark.parametrize('how, name, value, said', [
    ('put', 'compensator.X', np.zeros((5, 2)), r'\(5, 2\)'),
    ('put', 'monitor.threshold', np.zeros(1), r'\(1,\)'),
    ('share', 'health.samples', np.zeros(6), r'\(6,\) float64'),
    ('share', 'sprt.llr', np.zeros(6), r'\(6,\) float64'),
    ('bind', 'guard.ring', np.zeros((16, 6)), r'\(16, 6\) float64'),
    ('bind', 'monitor.active', np.ones(6), r'\(6,\) float64'),
    ('bind', 'monitor.stamp_ring', np.zeros(128)[::2], 'not C-ordered'),
])
def test_a_value_of_the_wrong_shape_or_dtype_is_refused_by_name(how, name, value, said):
    """What an owner writes must be the field's: numpy would otherwise broadcast or cast it."""
    st = MonitorState(DIMS)
    with pytest.raises(ValueError, match=rf'monitor state field {name.replace(".", r"[.]")}: '
                                         rf'.*{said}.*the spec says'):
        getattr(st, how)(name, value)


def test_an_owner_bound_array_of_the_wrong_shape_is_refused_by_check():
    st = MonitorState(DIMS)
    st.args['kf.P_b'] = np.zeros((2, 2))  # bound behind bind()'s back
    with pytest.raises(ValueError, match=r'monitor state field kf\.P_b: \(2, 2\) float64, the '
                                         r'spec says \(1, 1\) float64'):
        st.check()


def _snapshot(mon: Monitor) -> dict:
    """Every attribute the state carries, deep-copied, by owner (the tests may read privates)."""
    objs = {'monitor': mon, 'health': mon.health, 'motion': mon._motion, 'comp': mon._comp,
            'guard': mon._guard, 'state': mon._state, 'kf': mon.kalman}
    return {k: copy.deepcopy({a: v for a, v in vars(o).items()
                              if isinstance(v, (np.ndarray, float, int, bool, type(None)))})
            for k, o in objs.items() if o is not None}


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and np.array_equal(a, b, equal_nan=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        return math.isnan(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize('seconds', [1.0, 6.0])  # calibrating (after the warm-up), monitoring
def test_core_to_state_to_core_is_exact(seconds):
    """
    Export, import: every value the state carries comes back bit for bit, of its type.

    A second Monitor importing the state holds the first one's state: its export is the same
    state, buffer for buffer.
    """
    mon = _monitor(seconds)
    assert mon.mode is (Mode.CALIBRATING if seconds < 2 else Mode.MONITORING)
    before = _snapshot(mon)
    st = MonitorState(mon.state_dims())
    mon.export_constants(st)
    mon.export_state(st)
    st.check()
    mon.import_state(st)
    after = _snapshot(mon)
    for owner, attrs in before.items():
        for name, value in attrs.items():
            assert _same(value, after[owner][name]), f'{owner}.{name}'
    other = _monitor(seconds)  # the same stream: the same configuration, its own arrays
    other.import_state(st)
    again = MonitorState(other.state_dims())
    other.export_constants(again)
    other.export_state(again)
    for buf in ('cf', 'ci', 'fb', 'ib'):
        assert np.array_equal(getattr(st, buf), getattr(again, buf), equal_nan=True), buf
    for name, a in st.args.items():
        assert np.array_equal(a, again.args[name]), name


def test_shared_arrays_are_the_owners_and_the_state_is_what_the_core_runs_on():
    """After export the owners' shared arrays are the state's views: a write is seen at once."""
    mon = _monitor(6.0)
    st = MonitorState(mon.state_dims())
    mon.export_constants(st)
    mon.export_state(st)
    for name in [f.name for f in FIELDS if f.kind == ms.VIEW]:
        assert np.shares_memory(st.views[name], st.fb if 'i' not in SPEC[name].store else st.ib)
    assert mon.health.samples is st.views['health.samples']
    assert mon._state.llr is st.views['sprt.llr']
    st.views['health.samples'][:] += 7
    assert np.array_equal(mon.samples, st.views['health.samples'])
    st.put('monitor.k', mon._k + 3)
    k = mon._k
    mon.import_state(st)
    assert mon._k == k + 3
