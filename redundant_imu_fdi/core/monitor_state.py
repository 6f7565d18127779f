"""
The Monitor's state as one explicit object: what a compiled Monitor shares with the core.

:data:`FIELDS` is the one table of every value the compiled common epoch
(redundant_imu_fdi/fast) reads or writes: its name, the core class that owns it, its kind,
dtype and shape (symbolic, in :class:`Dims`). A :class:`MonitorState` holds them, packed into
four buffers (float / int constants, float / int state) plus the owners' own arrays, with a
named view of each field.

The owners keep their state in their own attributes (their pure-Python code stays as it
is, and so does its speed) and exchange it with the state object through three public
methods each, the same on every owner in the table:

- ``export_constants(st)``: the ``const`` fields, once per configuration (a pack);
- ``export_state(st)``: the ``copy`` fields written, the ``view`` fields shared (the owner's
  array becomes the state's view, so what the kernel writes is the owner's at once: nothing is
  copied at a hand-over) and the ``arg`` fields bound (the owner's array itself is passed);
- ``import_state(st)``: the ``copy`` fields read back; a ``view`` / ``arg`` field the owner
  does not hold is copied in (another Monitor's state, a round trip).

``Monitor.export_constants`` / ``export_state`` / ``import_state`` call the owners in turn.
Kinds: ``const`` per-set constants; ``copy`` scalars and small arrays the kernel carries
(None travels as NaN or as a ``has_...`` flag); ``view`` arrays shared in place; ``arg``
arrays passed to the kernel as they are (rings, the active mask, the calibration KF's arrays).

Adding a field: one row here, the owner's line in its export / import method, and the
kernel's use of it (its name in the kernel's layout, at the place its cursor reads it).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Iterable

import numpy as np

CONST, COPY, VIEW, ARG = 'const', 'copy', 'view', 'arg'
_SCALARS = frozenset((float, int, bool, np.float64, np.int64, np.bool_))
KINDS = (CONST, COPY, VIEW, ARG)
F8, I8, B1 = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_)


@dataclass(frozen=True)
class Field:
    """One value shared with the kernel: ``shape`` entries are ints or :class:`Dims` names."""

    name: str
    owner: str
    kind: str
    dtype: np.dtype
    shape: tuple
    doc: str

    @property
    def store(self) -> str:
        """Buffer a packed field lives in: cf / ci (constants), fb / ib (state); arg: its own."""
        if self.kind == ARG:
            return 'arg'
        prefix = 'c' if self.kind == CONST else ''
        kind = 'f' if self.dtype == F8 else 'i'
        return prefix + kind if self.kind == CONST else kind + 'b'


def _f(name, owner, kind, dtype, shape, doc) -> Field:
    return Field(name, owner, kind, np.dtype(dtype), tuple(shape), doc)


M, H, MV, C, G, S, K, B = ('Monitor', 'SensorHealth', 'MotionVariance', 'Compensator',
                           'CascadeGuard', 'ParitySPRT', 'TwoStageKalmanFilter', 'ErrorBudget')
L, R = 'BlockMeanTest', 'RateSlope'
f8, i8, b1 = F8, I8, B1

#: every field the compiled Monitor shares with the core (name, owner, kind, dtype, shape, doc)
FIELDS: tuple[Field, ...] = tuple(_f(*row) for row in (
    # ---- per-set constants: integers
    ('monitor.ma', M, CONST, i8, (), 'active sensors'),
    ('monitor.m', M, CONST, i8, (), 'sensors'),
    ('monitor.full', M, CONST, i8, (), '1: every sensor active'),
    ('monitor.raw_parity', M, CONST, i8, (), '1: the test runs on the raw parity'),
    ('monitor.motion_model', M, CONST, i8, (), '1: the motion-aware variance (core/variance.py)'),
    ('monitor.calibration_covariance', M, CONST, i8, (), "1: the KF's covariance scales the test"),
    ('compensator.tracking', C, CONST, i8, (), '1: b tracked after calibration'),
    ('sprt.control', S, CONST, i8, (), '1: the control parity (22)-(24) of the advanced SPRT'),
    ('monitor.isolate', M, CONST, i8, (), '1: alarms are acted on'),
    ('monitor.budget', M, CONST, i8, (), '1: sensor error budget in the fused covariance'),
    ('motion.ndev', MV, CONST, i8, (), 'removal units of the active set (devices, or channels)'),
    ('motion.dmax', MV, CONST, i8, (), 'channels of the largest unit'),
    ('monitor.calibrating', M, CONST, i8, (), '1: the calibration KF runs'),
    ('compensator.learning', C, CONST, i8, (),
     '1: the KF still learns X (an epoch whose rate shows it goes to the core)'),
    ('block.on', L, CONST, i8, (), '1: the low-frequency test runs on the active set'),
    ('block.n', L, CONST, i8, (), 'n_b: epochs per block'),
    ('block.isolating', L, CONST, i8, (), '1: only the largest |z| may rise (22)-(24)'),
    ('block.model', L, CONST, i8, (), "1: the block mean scaled by the KF's W (model_scale)"),
    ('slope.on', R, CONST, i8, (), "1: the learning KF's lag regressor runs (learn_lag)"),
    ('slope.ring', R, CONST, i8, (), 'rates it holds (span + 1; 1 without it)'),
    ('window.on', M, CONST, i8, (),
     "1: the block test's re-measure window gathers block means (the test waits for it)"),
    ('window.blocks', M, CONST, i8, (), 'block means that end the window (its rows: window)'),
    ('monitor.idx', M, CONST, i8, ('ma',), 'sensor index of each active sensor'),
    ('motion.dev_of', MV, CONST, i8, ('ma',), 'device slot of each active sensor'),
    ('motion.dev_count', MV, CONST, i8, ('ndev',), 'channels per device'),
    ('motion.dev_dof', MV, CONST, i8, ('ndev',), 'dof_D per device'),
    ('motion.dev_learn', MV, CONST, i8, ('ndev',),
     "1: the unit's residual is learned from (0: a channel unit, too few devices left)"),
    ('motion.dev_idx', MV, CONST, i8, ('ndev', 'dmax'), 'local channels of each device'),
    # ---- per-set constants: floats
    ('monitor.threshold', M, CONST, f8, (), 'B'),
    ('health.timeout', H, CONST, f8, (), 's, sensor timeout'),
    ('compensator.gain', C, CONST, f8, (), 'dt / tracking_time'),
    ('motion.dt', MV, CONST, f8, (), 's, sample period'),
    ('motion.release_time', MV, CONST, f8, (), 's, envelope release'),
    ('motion.learn_time', MV, CONST, f8, (), 's, learning memory'),
    ('motion.noise2', MV, CONST, f8, (), 'mean noise variance (learning gate)'),
    ('budget.misalignment2', B, CONST, f8, (), 'misalignment^2 / 2'),
    ('budget.scale_factor2', B, CONST, f8, (), 'scale factor^2'),
    ('budget.bias2', B, CONST, f8, (), 'bias^2'),
    ('monitor.learn_gate', M, CONST, f8, (), 'LEARN_GATE'),
    ('motion.budget_rate2', MV, CONST, f8, (), 'motion budget: relative rate error^2'),
    ('motion.budget_accel2', MV, CONST, f8, (), 'motion budget: s^2 of rate change'),
    ('motion.learned_margin', MV, CONST, f8, (), 'LEARNED_MARGIN'),
    ('monitor.calibration_time', M, CONST, f8, (), 's'),
    ('kf.a', K, CONST, f8, (), 'exp(-dt / tau) (0 unless calibrating)'),
    ('kf.qx', K, CONST, f8, (), 'process noise of x (0 unless calibrating)'),
    ('kf.gate', K, CONST, f8, (), 'chi2 gate of the robust update (0 unless calibrating)'),
    ('motion.e0_all', MV, CONST, f8, (), 'E0 of the whole parity'),
    ('motion.q_all', MV, CONST, f8, (), 'chi2 quantile / dof of the whole parity'),
    ('motion.dof_all', MV, CONST, f8, (), 'm - 3'),
    ('monitor.evidence_n', M, CONST, f8, (), 'evidence_time * sample_rate (0: unbounded)'),
    ('monitor.settle_n', M, CONST, f8, (), 'epochs of the sensitivity ramp'),
    ('compensator.learn_fraction', C, CONST, f8, (), 'LEARN_FRACTION (X w visible vs sigma_p^2)'),
    ('compensator.hold_gate', C, CONST, f8, (),
     'S / B from which a visible epoch is never queued (0: none; it runs compiled)'),
    ('monitor.evidence_dn', M, CONST, f8, (), 'n_f of the floor -B / n_f (0: no floor)'),
    ('monitor.cap_n', M, CONST, f8, (), 'n_c of the cap +B / n_c, n - 1/8 (0: unbounded)'),
    ('sprt.gross_z', M, CONST, f8, (), 'GROSS_Z: scaled parity from which a sample is gross'),
    ('sprt.gross_share', M, CONST, f8, (), 'GROSS_SHARE: gross credit at most B / it'),
    ('motion.reference_time', MV, CONST, f8, (),
     's, memory of the reference of the first feature (0: the value itself)'),
    ('block.threshold', L, CONST, f8, (), 'B_b'),
    ('block.hi', L, CONST, f8, (), 'B_b / BLOCK_STEPS: the largest increment'),
    ('block.lo', L, CONST, f8, (), '-hi / BLOCK_FLOOR_RATIO: the smallest increment'),
    ('monitor.pinv', M, CONST, f8, (3, 'ma'), 'H^+ of the active set (15)'),
    ('monitor.cov', M, CONST, f8, (3, 3), 'fused covariance (noise only)'),
    ('monitor.noise2_act', M, CONST, f8, ('ma',), 'noise variance of the active sensors'),
    ('monitor.axes_act', M, CONST, f8, ('ma', 3), 'axes of the active sensors'),
    ('monitor.V', M, CONST, f8, ('ma', 'ma'), 'parity projector'),
    ('compensator.X', C, CONST, f8, ('ma', 3), 'X of (21) (zeros: raw parity)'),
    ('compensator.sp2', C, CONST, f8, ('ma',), 'sigma_p^2'),
    ('compensator.vii', C, CONST, f8, ('ma',), 'diag V'),
    ('compensator.v2', C, CONST, f8, ('ma', 'ma'), 'V^2 elementwise'),
    ('compensator.W', C, CONST, f8, ('ma', 4, 4), 'W_i (zeros: not scaled by it)'),
    ('compensator.rest_rate', C, CONST, f8, (3,), 'mean rate of the calibration'),
    ('compensator.rest_inv', C, CONST, f8, (3, 3), 'C^-1 / REST_SIGMA^2 (C: fused noise)'),
    ('motion.sp', MV, CONST, f8, ('ma',), 'parity std (largest normalised component)'),
    ('sprt.gain', S, CONST, f8, ('ma',), 'a1 / sigma_p^2 (zeros: no SPRT)'),
    ('sprt.half', S, CONST, f8, ('ma',), 'a1 / 2'),
    ('sprt.inv_sigma', S, CONST, f8, ('ma',), '1 / sigma_p'),
    ('motion.dev_e0', MV, CONST, f8, ('ndev',), 'E0_D per device'),
    ('motion.dev_q', MV, CONST, f8, ('ndev',), 'q per device'),
    ('motion.dev_inv', MV, CONST, f8, ('ndev', 'dmax', 'dmax'), 'V_DD^+ per device'),
    ('block.scores', L, CONST, f8, ('ma', 'ma'), 'z = scores pbar: the GLR directions'),
    ('block.diag', L, CONST, f8, ('ma',), "Sigma_ii: the block means' variance"),
    ('block.alpha', L, CONST, f8, ('ma',), 'alpha_j'),
    ('block.half', L, CONST, f8, ('ma',), 'alpha_j / 2'),
    ('kf.u', K, CONST, f8, ('r', 'ma'), 'parity basis U (calibrating)'),
    ('kf.r_y', K, CONST, f8, ('r', 'r'), 'U R U^T (calibrating)'),
    # ---- state: float scalars carried by the kernel (copied at each hand-over)
    ('health.epochs', H, COPY, f8, (), 'epochs counted'),
    ('health.consec_nonzero', H, COPY, f8, (), '1: a consecutive-invalid count is not 0'),
    ('health.restart_clocks', H, COPY, f8, (), '1: the clocks restart at the next epoch'),
    ('health.prev_stamp', H, COPY, f8, (), 's, last stamp (NaN: none)'),
    ('monitor.k', M, COPY, f8, (), 'detector epochs'),
    ('motion.s2', MV, COPY, f8, (), 's^2(t)'),
    ('motion.env', MV, COPY, f8, (), 'envelope of s^2'),
    ('motion.n_learned', MV, COPY, f8, (), 'epochs learned'),
    ('motion.last_excess', MV, COPY, f8, (), '(E - E0) / dof of the last epoch'),
    ('motion.has_prev_rate', MV, COPY, f8, (), '1: motion.prev_rate holds a rate'),
    ('guard.latched', G, COPY, f8, (), '1: the cascade guard holds isolations'),
    ('guard.k0', G, COPY, f8, (), 'first epoch recorded (NaN: none)'),
    ('monitor.has_prev_fused', M, COPY, f8, (), '1: monitor.prev_fused holds a rate'),
    ('compensator.has_scale', C, COPY, f8, (), '1: compensator.scale_last holds a scale'),
    ('motion.coef_changed', MV, COPY, f8, (), '1: the kernel solved motion.coef anew'),
    ('monitor.calib_elapsed', M, COPY, f8, (), 's of calibration'),
    ('kf.stepped', M, COPY, f8, (), '1: the kernel stepped the calibration KF (not read back)'),
    ('motion.has_ref', MV, COPY, f8, (), '1: motion.ref holds a reference'),
    ('block.count', L, COPY, f8, (), 'epochs summed in the block so far'),
    ('block.k', L, COPY, f8, (), 'last epoch the test stepped on (-1: none)'),
    ('slope.n', R, COPY, f8, (), 'rates the slope holds'),
    ('slope.run', R, COPY, f8, (), "epochs in a row whose rate moved off calibration's"),
    ('window.count', M, COPY, f8, (), "epochs summed in the window's block so far"),
    ('window.k', M, COPY, f8, (), 'last epoch the window stepped on (-1: none)'),
    ('window.n', M, COPY, f8, (), 'block means the window gathered so far'),
    # ---- state: arrays
    ('sprt.llr', S, VIEW, f8, ('ma',), 'CUSUM statistics'),
    ('compensator.b', C, VIEW, f8, ('ma',), 'b of (21)'),
    ('compensator.db', C, VIEW, f8, ('ma',), 'bias change tracked since calibration'),
    ('motion.sff', MV, VIEW, f8, (2, 2), 'weighted sum f f^T'),
    ('motion.sfy', MV, VIEW, f8, (2,), 'weighted sum f y'),
    ('motion.coef', MV, COPY, f8, (2,), '(c_w^2, c_a^2)'),
    ('motion.prev_rate', MV, COPY, f8, (3,), 'last fused rate'),
    ('motion.acc', MV, COPY, f8, (3,), 'rate change'),
    ('monitor.prev_fused', M, COPY, f8, (3,), 'last fused rate (offset skew)'),
    ('motion.ref', MV, COPY, f8, (3,), "the fused value's running mean (reference_time > 0)"),
    ('compensator.scale_last', C, COPY, f8, ('ma',), "last epoch's test scale"),
    ('slope.rates', R, COPY, f8, ('slope_ring', 3), 'the last fused rates, oldest first'),
    ('slope.dts', R, COPY, f8, ('slope_ring',), 's from each rate to the next'),
    ('slope.value', R, COPY, f8, (3,), "rad/s^2, the fused rate's slope (the lag regressor)"),
    ('health.last_valid', H, VIEW, f8, ('m',), 's, stamp of the last valid sample'),
    ('block.llr', L, VIEW, f8, ('ma',), 'CUSUM statistics of the block means'),
    ('block.total', L, VIEW, f8, ('ma',), "the block's running sum of the test parity"),
    ('block.regressor', L, VIEW, f8, ('ma', 4), "the block's running sum of s_k,i [w_k; 1]"),
    ('sprt.gross_left', S, VIEW, f8, ('ma',), 'gross credit left after it (a fraction of B)'),
    ('window.total', M, VIEW, f8, ('ma',), "the window block's running sum of the test parity"),
    ('window.regressor', M, VIEW, f8, ('ma', 4),
     "the window block's running sum of s_k,i [w_k; 1]"),
    ('window.means', M, VIEW, f8, ('window', 'ma'),
     "the window's block means so far (rows 0..n-1), scaled as the test's (model_scale)"),
    ('sprt.last_reset', S, VIEW, i8, ('ma',), 'epoch each CUSUM was last 0'),
    ('sprt.k', S, VIEW, i8, (), 'last epoch seen'),
    ('health.samples', H, VIEW, i8, ('m',), 'valid samples'),
    ('health.invalid', H, VIEW, i8, ('m',), 'invalid samples'),
    ('health.missing', H, VIEW, i8, ('m',), 'missing samples'),
    ('health.consec', H, VIEW, i8, ('m',), 'invalid samples in a row'),
    ('block.last_reset', L, VIEW, i8, ('ma',), 'epoch each block statistic was last 0'),
    ('sprt.last_gross', S, VIEW, i8, ('ma',), 'epoch of the last gross sample'),
    ('monitor.active', M, ARG, b1, ('m',), 'active mask'),
    ('monitor.stamp_ring', M, ARG, f8, ('stamp_ring',), 'stamps of the last epochs (onsets)'),
    ('guard.ring', G, ARG, f8, ('guard_ring', 'ma'), 'parity of the last epochs'),
    ('guard.scale', G, ARG, f8, ('guard_ring',), 'test scale of the last epochs'),
    ('kf.x_bar', K, ARG, f8, ('kn',), 'bias-free state (calibrating)'),
    ('kf.P_bar', K, ARG, f8, ('kn', 'kn'), 'its covariance'),
    ('kf.b_hat', K, ARG, f8, ('km',), 'bias state'),
    ('kf.P_b', K, ARG, f8, ('km', 'km'), 'its covariance'),
    ('kf.blend', K, ARG, f8, ('kn', 'km'), 'blending matrix'),
))
SPEC: dict[str, Field] = {f.name: f for f in FIELDS}
OWNERS = tuple(dict.fromkeys(f.owner for f in FIELDS))


@dataclass(frozen=True)
class Dims:
    """
    The sizes a state's shapes are in.

    m sensors, ma active, ndev devices of the active set with dmax channels at most; while
    calibrating the KF's r = ma - 3 parity, kn = 3 ma and km = ma (otherwise r = 0 and the
    KF's arrays are placeholders of kn = 3, km = 1); the rings' lengths; the rates the lag
    regressor holds (core/lag.py RateSlope: span + 1; 1 without it); the block means the
    low-frequency test's re-measure window holds (BlockMeanTest.window_blocks; 1 without it).
    """

    m: int
    ma: int
    ndev: int
    dmax: int
    calibrating: bool
    stamp_ring: int
    guard_ring: int
    slope_ring: int = 1
    window: int = 1

    def size(self, s) -> int:
        if isinstance(s, int):
            return s
        if s == 'r':
            return self.ma - 3 if self.calibrating else 0
        if s == 'kn':
            return 3 * self.ma if self.calibrating else 3
        if s == 'km':
            return self.ma if self.calibrating else 1
        return int(getattr(self, s))

    def shape(self, field: Field) -> tuple[int, ...]:
        return tuple(self.size(s) for s in field.shape)


def spec_order() -> dict[str, tuple[str, ...]]:
    """Return the packed fields per buffer in the table's order, scalars first."""
    out: dict[str, list[str]] = {'cf': [], 'ci': [], 'fb': [], 'ib': []}
    for scalars in (True, False):
        for f in FIELDS:
            if f.kind != ARG and (f.shape == ()) == scalars:
                out[f.store].append(f.name)
    return {k: tuple(v) for k, v in out.items()}


def prepare(dims: Dims, layout: dict[str, Iterable[str]] | None = None) -> None:
    """Compute the plan of a state at ``dims`` ahead of need (a set an isolation reaches)."""
    _plan(dims, spec_order() if layout is None else layout)


class MonitorState:
    """
    The fields of :data:`FIELDS` for one configuration (:class:`Dims`), by name.

    ``layout`` gives each buffer's fields in the order a reader wants them (the kernel's); it
    must name every packed field of the table once (a field missing or extra is refused by
    name). ``cf``, ``ci``, ``fb``, ``ib`` are the buffers, ``args`` the owners' arrays.
    """

    def __init__(self, dims: Dims, layout: dict[str, Iterable[str]] | None = None) -> None:
        self.dims = dims
        plan = _plan(dims, spec_order() if layout is None else layout)
        self.layout = plan.layout
        self.views: dict[str, np.ndarray] = {}
        #: (buffer, index) of each scalar field: a hand-over's puts and gets index these
        self._slots: dict[str, tuple[np.ndarray, int]] = {}
        views, slots = self.views, self._slots
        for store, (size, dtype, fields) in plan.stores.items():
            buf = np.zeros(size, dtype=dtype)
            setattr(self, store, buf)
            for name, pos, end, shape in fields:
                views[name] = buf[pos:end].reshape(shape)
                if shape == ():
                    slots[name] = (buf, pos)
        self.args: dict[str, np.ndarray] = {
            name: np.zeros(shape, dtype=dtype) for name, shape, dtype in plan.args
        }

    # ------------------------------------------------------------ owners' side
    def put(self, name: str, value) -> None:
        """Write a const or copy field (the value's shape must be the field's)."""
        slot = self._slots.get(name)
        if slot is not None and type(value) in _SCALARS:
            slot[0][slot[1]] = value
            return
        v = self.views[name]
        if np.shape(value) != v.shape:
            raise ValueError(f'monitor state field {name}: shape {np.shape(value)}, '
                             f'the spec says {v.shape}')
        v[...] = value

    def get(self, name: str):
        """Return a copy field: a Python float for a scalar, else the state's view (copy it)."""
        slot = self._slots.get(name)
        return float(slot[0][slot[1]]) if slot is not None else self.views[name]

    def share(self, name: str, current: np.ndarray) -> np.ndarray:
        """Return the view an owner keeps as its array ``current`` (its values copied in)."""
        v = self.views[name]
        if current is not v:
            _check_array(name, current, v.shape, v.dtype)
            v[...] = current
        return v

    def bind(self, name: str, array: np.ndarray) -> None:
        """Pass an owner's array to the kernel as it is (an arg field)."""
        want = self.args[name]
        if array is not want:
            _check_array(name, array, want.shape, want.dtype)
            self.args[name] = array

    def take(self, name: str, current: np.ndarray | None) -> np.ndarray:
        """Return what an owner holds for a view / arg field: its own array, or a copy of ours."""
        v = self.args[name] if name in self.args else self.views[name]
        return current if current is v else v.copy()

    # ------------------------------------------------------------ the reader's side
    def array(self, name: str) -> np.ndarray:
        """Return the named field: a view of a buffer, or the bound owner's array."""
        return self.args[name] if name in self.args else self.views[name]

    def check(self) -> None:
        """
        Refuse a state whose fields are not the table's, naming the first that differs.

        Every field present once, each of its dims' shape and its dtype (the buffers are
        C-ordered, the args too: the kernel reads them so).
        """
        names = set(self.views) | set(self.args)
        for name in sorted(set(SPEC) - names):
            raise ValueError(f'monitor state field {name}: missing from the state')
        for name in sorted(names - set(SPEC)):
            raise ValueError(f'monitor state field {name}: not in the spec')
        for name, shape, dtype in _shapes(self.dims):
            _check_array(name, self.array(name), shape, dtype)


@dataclass(frozen=True)
class _Plan:
    """Where each field of one (Dims, layout) lives: buffer sizes, offsets, shapes, args."""

    layout: dict[str, tuple[str, ...]]
    #: store -> (size, dtype, ((name, start, end, shape), ...))
    stores: dict[str, tuple[int, np.dtype, tuple]]
    args: tuple[tuple[str, tuple[int, ...], np.dtype], ...]


#: plans by (dims, layout): a configuration's state is built from sizes computed once (a
#: reconfiguration built them anew per field, ~100 np.prod calls, on the data path)
_PLANS: dict[tuple, _Plan] = {}


_LAYOUTS_CHECKED: set[tuple] = set()
_SHAPES: dict[Dims, tuple] = {}


def _shapes(dims: Dims) -> tuple[tuple[str, tuple[int, ...], np.dtype], ...]:
    """(name, shape, dtype) of every field at ``dims``, in the table's order (cached)."""
    got = _SHAPES.get(dims)
    if got is None:
        got = _SHAPES[dims] = tuple((f.name, dims.shape(f), f.dtype) for f in FIELDS)
    return got


def _plan(dims: Dims, layout: dict[str, Iterable[str]]) -> _Plan:
    """Return the (cached) plan of ``dims`` and ``layout`` (the layout checked once)."""
    layout = {k: tuple(v) for k, v in layout.items()}
    layout_key = tuple(sorted(layout.items()))
    key = (dims, layout_key)
    plan = _PLANS.get(key)
    if plan is not None:
        return plan
    if layout_key not in _LAYOUTS_CHECKED:
        _check_layout(layout)
        _LAYOUTS_CHECKED.add(layout_key)
    shapes = {name: shape for name, shape, _ in _shapes(dims)}
    stores = {}
    for store, names in layout.items():
        fields, pos = [], 0
        for name in names:
            shape = shapes[name]
            size = math.prod(shape)
            fields.append((name, pos, pos + size, shape))
            pos += size
        stores[store] = (pos, F8 if 'f' in store else I8, tuple(fields))
    args = tuple((f.name, shapes[f.name], f.dtype) for f in FIELDS if f.kind == ARG)
    plan = _PLANS[key] = _Plan(layout, stores, args)
    return plan


def _check_array(name: str, a, shape: tuple, dtype: np.dtype) -> None:
    if not isinstance(a, np.ndarray) or a.shape != shape or a.dtype != dtype \
            or not a.flags.c_contiguous:
        got = (f'{a.shape} {a.dtype}' + ('' if a.flags.c_contiguous else ' not C-ordered')
               if isinstance(a, np.ndarray) else type(a).__name__)
        raise ValueError(f'monitor state field {name}: {got}, the spec says {shape} {dtype}')


def _check_layout(layout: dict[str, tuple[str, ...]]) -> None:
    want = spec_order()
    for store in set(layout) - set(want):
        raise ValueError(f'monitor state layout: no buffer {store} (cf, ci, fb, ib)')
    for store, names in want.items():
        got = layout.get(store, ())
        for name in got:
            if name not in SPEC:
                raise ValueError(f'monitor state field {name}: not in the spec')
            if SPEC[name].store != store:
                raise ValueError(f'monitor state field {name}: in {store}, the spec keeps it in '
                                 f'{SPEC[name].store}')
        for name in names:
            if got.count(name) != 1:
                raise ValueError(f'monitor state field {name}: '
                                 + ('missing from' if name not in got else 'twice in')
                                 + f' the layout of {store}')
