"""
The Monitor's common epoch as one numba kernel (core/monitor.py Monitor.update).

Covered: a complete epoch (every active sensor valid) in MONITORING or DETECTION_ONLY,
compensation "modified" or "none", the SPRT detectors (advanced, modified); motion model,
tracking, calibration covariance, error budget, unsynchronised offsets, each sample's own extra
variance (the accelerometers' lever-arm compensation: the test's variance and the calibration
KF's R), the motion model's reference (accelerometers: gravity), the low-frequency test
(core/block_test.py: its sums per epoch, its step at a block's end; after an isolation or a
calibration at rest its re-measure window's sums and block means, the window's end the
core's: status WINDOW), the learning KF's lag regressor (``learn_lag``: the fused rate's
slope, core/lag.py RateSlope; the KF's steps run in the core, as every learning step does) and
the cascade guard's latch as configured. The kernel does, in the core's order and with its
arithmetic, health counters -> fused rate and covariance -> parity -> modified parity (21) ->
motion variance -> test scale -> SPRT step -> block test -> guard record -> tracking of b ->
the window's sums; an alarm (not latched; the block test's at a
block's end) stops it with the epoch's body done (status ALARM) and the caller runs the core's
decision on it. Anything else stops it
before the epoch (status FALLBACK) and the caller runs the core's update: so does an epoch
whose rate shows the X a calibration at rest left unlearned (``compensator.learning``:
_visible, Compensator.visible), on which the core may step the KF, unless a fault hypothesis
holds (some S_i at or over Compensator.hold_gate B before the step: the core would queue
nothing, the kernel runs it).
Results agree with the core's to rounding (summation order of the small products), see
test/test_fast_equivalence.py. Each step is one helper named as the core's
(docs/architecture.md, "The compiled Monitor").

Layout: the Monitor's state (core/monitor_state.py, one table of every field shared with
the core) packed into four buffers in the order ``LAYOUT`` below declares: the per-set
constants in ``cf`` / ``ci``, the state in ``fb`` / ``ib`` (the core's arrays are views of
them; scalars travel in ``sc``, the SC_* slots), read back here with the same cursor order;
the rings, the active mask and the calibration KF's arrays are the core's, passed as they
are and updated in place.
"""
from __future__ import annotations

import math

import numba
from numba import carray, njit
from numba.core import types as nbtypes
from numba.extending import intrinsic
import numpy as np
from redundant_imu_fdi.core.decision import RING as GUARD_RING
from redundant_imu_fdi.core.monitor import STAMP_RING

DONE, FALLBACK, ALARM, CALIBRATED = 0, 1, 2, 3
#: epoch i's body done and it completed the block test's re-measure window (its block means
#: all gathered): the caller ends the window in the core (Monitor._end_block_window), then,
#: WINDOW_ALARM, decides on the epoch's alarm as after ALARM
WINDOW, WINDOW_ALARM = 4, 5
#: the Monitor's state (core/monitor_state.py FIELDS) in the order this kernel reads each
#: buffer: a scalar's slot is its position here, the arrays follow in the cursor order of
#: _int_constants, _float_constants and _state_arrays. FastMonitor lays the state out so and
#: refuses a field missing or extra by name.
LAYOUT = {
    'ci': (
        'monitor.ma', 'monitor.m', 'monitor.full', 'monitor.raw_parity', 'monitor.motion_model',
        'monitor.calibration_covariance', 'compensator.tracking', 'sprt.control',
        'monitor.isolate', 'monitor.budget', 'motion.ndev', 'motion.dmax', 'monitor.calibrating',
        'compensator.learning', 'block.on', 'block.n', 'block.isolating', 'block.model',
        'slope.on', 'slope.ring', 'window.on', 'window.blocks',
        # arrays
        'monitor.idx', 'motion.dev_of', 'motion.dev_count', 'motion.dev_dof',
        'motion.dev_learn', 'motion.dev_idx',
    ),
    'cf': (
        'monitor.threshold', 'health.timeout', 'compensator.gain', 'motion.dt',
        'motion.release_time', 'motion.learn_time', 'motion.noise2', 'budget.misalignment2',
        'budget.scale_factor2', 'budget.bias2', 'monitor.learn_gate', 'motion.budget_rate2',
        'motion.budget_accel2', 'motion.learned_margin', 'monitor.calibration_time', 'kf.a',
        'kf.qx', 'kf.gate', 'motion.e0_all', 'motion.q_all', 'motion.dof_all',
        'monitor.evidence_n', 'monitor.settle_n', 'compensator.learn_fraction',
        'monitor.evidence_dn', 'monitor.cap_n', 'sprt.gross_z', 'sprt.gross_share',
        'motion.reference_time', 'compensator.hold_gate', 'block.threshold', 'block.hi',
        'block.lo',
        # arrays
        'monitor.pinv', 'monitor.cov', 'monitor.noise2_act', 'monitor.axes_act', 'monitor.V',
        'compensator.X', 'compensator.sp2', 'compensator.vii', 'compensator.v2',
        'compensator.W', 'compensator.rest_rate', 'compensator.rest_inv', 'motion.sp',
        'sprt.gain', 'sprt.half', 'sprt.inv_sigma',
        'motion.dev_e0', 'motion.dev_q', 'motion.dev_inv',
        'block.scores', 'block.diag', 'block.alpha', 'block.half', 'kf.u', 'kf.r_y',
    ),
    'fb': (
        'health.epochs', 'health.consec_nonzero', 'health.restart_clocks', 'health.prev_stamp',
        'monitor.k', 'motion.s2', 'motion.env', 'motion.n_learned', 'motion.last_excess',
        'motion.has_prev_rate', 'guard.latched', 'guard.k0', 'monitor.has_prev_fused',
        'compensator.has_scale', 'motion.coef_changed', 'monitor.calib_elapsed', 'kf.stepped',
        'motion.has_ref', 'block.count', 'block.k', 'slope.n', 'slope.run', 'window.count',
        'window.k', 'window.n',
        # arrays
        'sprt.llr', 'compensator.b', 'compensator.db', 'motion.sff', 'motion.sfy', 'motion.coef',
        'motion.prev_rate', 'motion.acc', 'monitor.prev_fused', 'motion.ref',
        'compensator.scale_last',
        'health.last_valid', 'block.llr', 'block.total', 'block.regressor',
        'sprt.gross_left', 'slope.rates', 'slope.dts', 'slope.value', 'window.total',
        'window.regressor', 'window.means',
    ),
    'ib': (
        'sprt.last_reset', 'sprt.k', 'health.samples', 'health.invalid', 'health.missing',
        'health.consec', 'block.last_reset', 'sprt.last_gross',
    ),
}
_SC, _CI, _CF = LAYOUT['fb'].index, LAYOUT['ci'].index, LAYOUT['cf'].index
# scalar state slots
SC_EPOCHS = _SC('health.epochs')
SC_CONSEC_NZ = _SC('health.consec_nonzero')
SC_RESTART = _SC('health.restart_clocks')
SC_PREV_STAMP = _SC('health.prev_stamp')
SC_K = _SC('monitor.k')
SC_S2 = _SC('motion.s2')
SC_ENV = _SC('motion.env')
SC_NLEARN = _SC('motion.n_learned')
SC_EXCESS = _SC('motion.last_excess')
SC_HAS_PREV_RATE = _SC('motion.has_prev_rate')
SC_LATCHED = _SC('guard.latched')
SC_K0 = _SC('guard.k0')
SC_HAS_PREV_FUSED = _SC('monitor.has_prev_fused')
SC_HAS_SCALE = _SC('compensator.has_scale')
SC_COEF_CHANGED = _SC('motion.coef_changed')
SC_CALIB_ELAPSED = _SC('monitor.calib_elapsed')
SC_KF_STEPPED = _SC('kf.stepped')
SC_HAS_REF = _SC('motion.has_ref')
SC_BLOCK_COUNT = _SC('block.count')
SC_BLOCK_K = _SC('block.k')
SC_SLOPE_N = _SC('slope.n')
SC_SLOPE_RUN = _SC('slope.run')
SC_WINDOW_COUNT = _SC('window.count')
SC_WINDOW_K = _SC('window.k')
SC_WINDOW_N = _SC('window.n')
SC_SIZE = _SC('sprt.llr')  # the first array
# int constants (header)
CI_MA = _CI('monitor.ma')
CI_M = _CI('monitor.m')
CI_FULL = _CI('monitor.full')
CI_COMP = _CI('monitor.raw_parity')
CI_MOTION = _CI('monitor.motion_model')
CI_CALCOV = _CI('monitor.calibration_covariance')
CI_TRACK = _CI('compensator.tracking')
CI_CONTROL = _CI('sprt.control')
CI_ISOLATE = _CI('monitor.isolate')
CI_BUDGET = _CI('monitor.budget')
CI_NDEV = _CI('motion.ndev')
CI_DMAX = _CI('motion.dmax')
CI_CALIBRATING = _CI('monitor.calibrating')
CI_LEARNING = _CI('compensator.learning')
CI_BLOCK_ON = _CI('block.on')
CI_BLOCK_N = _CI('block.n')
CI_BLOCK_ISOLATING = _CI('block.isolating')
CI_BLOCK_MODEL = _CI('block.model')
CI_SLOPE_ON = _CI('slope.on')
CI_SLOPE_RING = _CI('slope.ring')
CI_WINDOW_ON = _CI('window.on')
CI_WINDOW_BLOCKS = _CI('window.blocks')
CI_HEADER = _CI('monitor.idx')
# float constants (header)
CF_THRESHOLD = _CF('monitor.threshold')
CF_TIMEOUT = _CF('health.timeout')
CF_GAIN = _CF('compensator.gain')
CF_MDT = _CF('motion.dt')
CF_RELEASE = _CF('motion.release_time')
CF_LEARN_TIME = _CF('motion.learn_time')
CF_NOISE2 = _CF('motion.noise2')
CF_BMIS = _CF('budget.misalignment2')
CF_BSF = _CF('budget.scale_factor2')
CF_BBIAS = _CF('budget.bias2')
CF_LEARN_GATE = _CF('monitor.learn_gate')
CF_BUDGET_RATE2 = _CF('motion.budget_rate2')
CF_BUDGET_ACCEL2 = _CF('motion.budget_accel2')
CF_LEARNED_MARGIN = _CF('motion.learned_margin')
CF_CALIB_TIME = _CF('monitor.calibration_time')
CF_KF_A = _CF('kf.a')
CF_KF_QX = _CF('kf.qx')
CF_KF_GATE = _CF('kf.gate')
CF_E0_ALL = _CF('motion.e0_all')
CF_Q_ALL = _CF('motion.q_all')
CF_DOF_ALL = _CF('motion.dof_all')
CF_EVIDENCE_N = _CF('monitor.evidence_n')
CF_SETTLE_N = _CF('monitor.settle_n')
CF_LEARN_FRACTION = _CF('compensator.learn_fraction')
CF_EVIDENCE_DN = _CF('monitor.evidence_dn')
CF_CAP_N = _CF('monitor.cap_n')
CF_GROSS_Z = _CF('sprt.gross_z')
CF_GROSS_SHARE = _CF('sprt.gross_share')
CF_REF_TIME = _CF('motion.reference_time')
CF_HOLD_GATE = _CF('compensator.hold_gate')
CF_BLOCK_THRESHOLD = _CF('block.threshold')
CF_BLOCK_HI = _CF('block.hi')
CF_BLOCK_LO = _CF('block.lo')
CF_HEADER = _CF('monitor.pinv')
#: the epoch's steps are inlined into monitor_epochs (numba's IR): one function again for LLVM,
#: so a step costs what its body did in the loop (a call would count references on every
#: array it is handed, each epoch)
_STEP = 'always'
# The rings' lengths are the core's. The kernel reads them from the arrays' shapes, not as
# these globals: numba freezes a global into the compiled code and its on-disk cache is
# keyed on this file only, so a changed core constant would not reach a cached kernel.


def work_size(m: int) -> int:
    """Floats of scratch the kernel needs (``wk``)."""
    return 11 * m + 22 + m


def state_sizes(m: int, ma: int, slope_ring: int = 1, window: int = 1) -> tuple[int, int]:
    """
    (floats, ints) of the state buffers for m sensors, ma of them active.

    ``slope_ring``: the rates the lag regressor holds (core/lag.py RateSlope; 1 without it);
    ``window``: the block means the re-measure window holds (1 without the block test).
    """
    return (SC_SIZE + 11 * ma + 20 + m + 4 * slope_ring + 3 + 5 * ma + window * ma,
            3 * ma + 1 + 4 * m)


def out_width(m: int) -> int:
    """
    Columns of the per-epoch output row.

    Fused (3), covariance (9), parity, modified, controlled, llr (m each), motion_std.
    """
    return 12 + 4 * m + 1


#: monitor_epochs' per-set arguments, in call order: the state's buffers and arg fields
#: (core/monitor_state.py), then scratch
PACK_ARGS = ('cf', 'ci', 'fb', 'ib', 'monitor.active', 'monitor.stamp_ring', 'guard.ring',
             'guard.scale', 'wk')
#: its calibration KF's arguments (the state's arg fields, then scratch), in call order
KF_ARGS = ('kf.x_bar', 'kf.P_bar', 'kf.b_hat', 'kf.P_b', 'kf.blend', 'kf_k1', 'kf_k2', 'kf_x')
_INT_ARGS = ('ci', 'ib')
_BOOL_ARGS = ('monitor.active',)


def pack_sizes(ma: int, ndev: int, dmax: int, calibrating: bool) -> tuple[int, int]:
    """
    (floats, ints) of ``cf`` / ``ci`` as _float_constants / _int_constants' cursors read them.

    cf: header, pinv 3ma, cov 9, noise2 ma, axes 3ma, V ma^2, X 3ma, sp2 ma, vii ma, v2 ma^2,
    W 16ma, rest rate 3, rest inverse 9, motion sp ma, SPRT gain, half, 1/sigma ma each, per
    device e0, q and inverse (dmax^2), the block test's scores ma^2, Sigma_ii, alpha and
    alpha / 2 ma each, calibrating: U r ma and R_y r^2 (r = ma - 3). ci:
    header, idx and device of each active sensor, per device count, dof and whether it is
    learned from, device index table
    (ndev x dmax).
    """
    r = ma - 3 if calibrating else 0
    floats = CF_HEADER + 35 * ma + 3 * ma * ma + 21 + 2 * ndev + ndev * dmax * dmax \
        + r * ma + r * r
    ints = CI_HEADER + 2 * ma + 3 * ndev + ndev * dmax
    return floats, ints


def pack_shapes(m: int, ma: int, ndev: int, dmax: int, calibrating: bool,
                slope_ring: int = 1, window: int = 1) -> dict[str, tuple[int, ...]]:
    """Shape of every per-set array monitor_epochs indexes, by argument name."""
    nf, ni = pack_sizes(ma, ndev, dmax, calibrating)
    sf, si = state_sizes(m, ma, slope_ring, window)
    shapes = {
        'cf': (nf,), 'ci': (ni,), 'fb': (sf,), 'ib': (si,), 'monitor.active': (m,),
        'monitor.stamp_ring': (STAMP_RING,), 'guard.ring': (GUARD_RING, ma),
        'guard.scale': (GUARD_RING,), 'wk': (work_size(m),),
    }
    if calibrating:
        n3, r = 3 * ma, ma - 3
        shapes.update({'kf.x_bar': (n3,), 'kf.P_bar': (n3, n3), 'kf.b_hat': (ma,),
                       'kf.P_b': (ma, ma), 'kf.blend': (n3, ma), 'kf_k1': (r, n3),
                       'kf_k2': (r, n3), 'kf_x': (n3,)})
    return shapes


def check_shapes(arrays: dict[str, np.ndarray], shapes: dict[str, tuple[int, ...]]) -> None:
    """
    Refuse an array whose shape or dtype is not the one the kernel indexes, naming it.

    numba does not check bounds: a short array would be read and written past its end.
    """
    for name, shape in shapes.items():
        a = arrays[name]
        want = np.int64 if name in _INT_ARGS else (
            np.bool_ if name in _BOOL_ARGS else np.float64)
        if a.shape != shape or a.dtype != want:
            raise ValueError(
                f'monitor kernel argument {name}: shape {a.shape} {a.dtype}, the kernel '
                f'indexes {shape} {np.dtype(want)}'
            )


def check_epoch_inputs(m: int, ma: int, stamps: np.ndarray, rates: np.ndarray,
                       invalid: np.ndarray | None, offsets: np.ndarray | None,
                       has_off: np.ndarray, out: np.ndarray, cal: np.ndarray | None,
                       variance: np.ndarray | None = None,
                       has_var: np.ndarray | None = None) -> None:
    """
    Refuse per-call inputs of monitor_epochs (n epochs) that it would index out of bounds.

    And arrays that are not C-contiguous: warm() compiled the kernel for C-ordered ones; a
    strided one (a row of a Fortran-ordered array) compiles a second specialization at its first
    call (25-30 s of CPU on this machine) and walks its rows strided.
    """
    n = stamps.shape[0]
    shapes = {'stamps': (stamps, (n,)), 'rates': (rates, (n, m)), 'has_off': (has_off, (n,))}
    if invalid is not None:
        shapes['invalid'] = (invalid, (n, m))
    if offsets is not None and has_off.any():
        shapes['offsets'] = (offsets, (n, m))
    if has_var is not None:
        shapes['has_var'] = (has_var, (n,))
        if has_var.any():
            shapes['variance'] = (variance, (n, m))
    if cal is not None:
        shapes['cal'] = (cal, (n, ma + 3))
    for name, (a, shape) in shapes.items():
        if a.shape != shape:
            raise ValueError(f'monitor kernel input {name}: shape {a.shape}, expected {shape}')
        if not a.flags.c_contiguous:
            raise ValueError(f'monitor kernel input {name}: not C-contiguous (strides '
                             f'{a.strides}); np.ascontiguousarray it')
    if out.ndim != 2 or out.shape[0] < n or out.shape[1] != out_width(m):
        raise ValueError(
            f'monitor kernel output out: shape {out.shape}, expected ({n}, {out_width(m)})'
        )
    if not out.flags.c_contiguous:
        raise ValueError(f'monitor kernel output out: not C-contiguous (strides {out.strides})')


@njit(cache=True)
def _nnls2(a, b, out):
    """Solve as core.variance.nnls2 does (2 x 2 normal equations, c >= 0), into ``out``."""
    a00 = a[0, 0] + 1e-300
    a11 = a[1, 1] + 1e-300
    a01 = a[0, 1]
    a10 = a[1, 0]
    # LU with partial pivoting, as LAPACK's getrf/getrs for 2 x 2
    if abs(a10) > abs(a00):
        p00, p01, p10, p11, q0, q1 = a10, a11, a00, a01, b[1], b[0]
    else:
        p00, p01, p10, p11, q0, q1 = a00, a01, a10, a11, b[0], b[1]
    ok = p00 != 0.0
    c0 = -1.0
    c1 = -1.0
    if ok:
        l10 = p10 / p00
        u11 = p11 - l10 * p01
        if u11 != 0.0:
            y1 = q1 - l10 * q0
            c1 = y1 / u11
            c0 = (q0 - p01 * c1) / p00
    if c0 >= 0.0 and c1 >= 0.0:
        out[0] = c0
        out[1] = c1
        return
    b0 = 0.0
    b1 = 0.0
    for k in range(2):
        if a[k, k] > 0:
            ck = max(0.0, b[k] / a[k, k])
            x0 = ck if k == 0 else 0.0
            x1 = ck if k == 1 else 0.0
            cand = (x0 * (a[0, 0] * x0 + a[0, 1] * x1) + x1 * (a[1, 0] * x0 + a[1, 1] * x1)) \
                - 2 * (x0 * b[0] + x1 * b[1])
            best = (b0 * (a[0, 0] * b0 + a[0, 1] * b1) + b1 * (a[1, 0] * b0 + a[1, 1] * b1)) \
                - 2 * (b0 * b[0] + b1 * b[1])
            if cand < best:
                b0 = x0
                b1 = x1
    out[0] = b0
    out[1] = b1


@njit(cache=True)
def _int_constants(ci):
    """
    Read ``ci``'s arrays after the header, in pack_sizes' cursor order.

    The active sensors' indices, then the motion model's device table (each active sensor's
    device; per device its count, dof, whether it is learned from, and sensors).
    """
    ma = ci[CI_MA]
    ndev = ci[CI_NDEV]
    dmax = ci[CI_DMAX]
    pos = CI_HEADER
    idx = ci[pos:pos + ma]
    pos += ma
    dev_of = ci[pos:pos + ma]
    pos += ma
    dev_count = ci[pos:pos + ndev]
    pos += ndev
    dev_dof = ci[pos:pos + ndev]
    pos += ndev
    dev_learn = ci[pos:pos + ndev]
    pos += ndev
    dev_idx = ci[pos:pos + ndev * dmax].reshape((ndev, dmax))
    return idx, dev_of, dev_count, dev_dof, dev_learn, dev_idx


@njit(cache=True)
def _float_constants(cf, ma, ndev, dmax, calibrating):
    """
    Read ``cf``'s arrays after the header, in pack_sizes' cursor order, grouped by owner.

    Returns (fusion, V, comp, motion_dev, sprt, kf, block): fusion (pinv, cov0, noise2_act,
    axes); comp (X, sp2, vii, v2, W, rest_rate, rest_inv); motion_dev (sp, e0, q, inv per
    device); sprt (gain, half, 1/sigma); kf (U, R_y), empty unless calibrating; block (scores,
    Sigma_ii, alpha, alpha / 2) of the low-frequency test.
    """
    pos = CF_HEADER
    pinv = cf[pos:pos + 3 * ma].reshape((3, ma))
    pos += 3 * ma
    cov0 = cf[pos:pos + 9].reshape((3, 3))
    pos += 9
    noise2_act = cf[pos:pos + ma]
    pos += ma
    axes = cf[pos:pos + 3 * ma].reshape((ma, 3))
    pos += 3 * ma
    V = cf[pos:pos + ma * ma].reshape((ma, ma))
    pos += ma * ma
    X = cf[pos:pos + 3 * ma].reshape((ma, 3))
    pos += 3 * ma
    sp2 = cf[pos:pos + ma]
    pos += ma
    vii = cf[pos:pos + ma]
    pos += ma
    v2 = cf[pos:pos + ma * ma].reshape((ma, ma))
    pos += ma * ma
    W = cf[pos:pos + 16 * ma].reshape((ma, 4, 4))
    pos += 16 * ma
    rest_rate = cf[pos:pos + 3]
    pos += 3
    rest_inv = cf[pos:pos + 9].reshape((3, 3))
    pos += 9
    msp = cf[pos:pos + ma]
    pos += ma
    dgain = cf[pos:pos + ma]
    pos += ma
    dhalf = cf[pos:pos + ma]
    pos += ma
    dinv = cf[pos:pos + ma]
    pos += ma
    dev_e0 = cf[pos:pos + ndev]
    pos += ndev
    dev_q = cf[pos:pos + ndev]
    pos += ndev
    dev_inv = cf[pos:pos + ndev * dmax * dmax].reshape((ndev, dmax, dmax))
    pos += ndev * dmax * dmax
    scores = cf[pos:pos + ma * ma].reshape((ma, ma))
    pos += ma * ma
    bdiag = cf[pos:pos + ma]
    pos += ma
    balpha = cf[pos:pos + ma]
    pos += ma
    bhalf = cf[pos:pos + ma]
    pos += ma
    r_kf = ma - 3 if calibrating else 0
    u_kf = cf[pos:pos + r_kf * ma].reshape((r_kf, ma))
    pos += r_kf * ma
    ry_kf = cf[pos:pos + r_kf * r_kf].reshape((r_kf, r_kf))
    return ((pinv, cov0, noise2_act, axes), V, (X, sp2, vii, v2, W, rest_rate, rest_inv),
            (msp, dev_e0, dev_q, dev_inv), (dgain, dhalf, dinv), (u_kf, ry_kf),
            (scores, bdiag, balpha, bhalf))


@njit(cache=True)
def _state_arrays(fb, ib, ci):
    """
    Read the state's arrays (views of fb / ib in LAYOUT's order, sized by ``ci``), by owner.

    Returns (sprt, comp, motion, health, block, slope, window): sprt (llr, last_reset, k,
    last_gross, gross_left); comp (b, db, scale_last, prev_fused); motion (sff, sfy, coef,
    prev_rate, acc, ref); health (samples, invalid, missing, consec, last_valid); block (llr,
    total, regressor, last_reset); slope (rates (ring, 3), dts (ring), value (3)); window
    (total, regressor (ma, 4), means (blocks, ma)) of the re-measure window.
    """
    ma, m, ring, nwin = ci[CI_MA], ci[CI_M], ci[CI_SLOPE_RING], ci[CI_WINDOW_BLOCKS]
    q = SC_SIZE
    llr = fb[q:q + ma]
    q += ma
    comp_b = fb[q:q + ma]
    q += ma
    comp_db = fb[q:q + ma]
    q += ma
    sff = fb[q:q + 4].reshape((2, 2))
    q += 4
    sfy = fb[q:q + 2]
    q += 2
    coef = fb[q:q + 2]
    q += 2
    prev_rate = fb[q:q + 3]
    q += 3
    acc = fb[q:q + 3]
    q += 3
    prev_fused = fb[q:q + 3]
    q += 3
    ref = fb[q:q + 3]
    q += 3
    scale_last = fb[q:q + ma]
    q += ma
    last_valid = fb[q:q + m]
    q += m
    bllr = fb[q:q + ma]
    q += ma
    btotal = fb[q:q + ma]
    q += ma
    breg = fb[q:q + 4 * ma].reshape((ma, 4))
    q += 4 * ma
    gross_left = fb[q:q + ma]
    q += ma
    srates = fb[q:q + 3 * ring].reshape((ring, 3))
    q += 3 * ring
    sdts = fb[q:q + ring]
    q += ring
    svalue = fb[q:q + 3]
    q += 3
    wtotal = fb[q:q + ma]
    q += ma
    wreg = fb[q:q + 4 * ma].reshape((ma, 4))
    q += 4 * ma
    wmeans = fb[q:q + nwin * ma].reshape((nwin, ma))
    q = 0
    last_reset = ib[q:q + ma]
    q += ma
    state_k = ib[q:q + 1]
    q += 1
    samples = ib[q:q + m]
    q += m
    n_invalid = ib[q:q + m]
    q += m
    n_missing = ib[q:q + m]
    q += m
    consec = ib[q:q + m]
    q += m
    blast = ib[q:q + ma]
    q += ma
    last_gross = ib[q:q + ma]
    return ((llr, last_reset, state_k, last_gross, gross_left),
            (comp_b, comp_db, scale_last, prev_fused),
            (sff, sfy, coef, prev_rate, acc, ref), (samples, n_invalid, n_missing, consec,
                                                    last_valid), (bllr, btotal, breg, blast),
            (srates, sdts, svalue), (wtotal, wreg, wmeans))


@njit(cache=True)
def _scratch(wk, ma, dmax):
    """
    Cut the scratch vectors of one epoch out of ``wk`` (work_size floats).

    Returns (mact, p, ps, pst, pc, var, along, skew, tmp, step, bvar, fused, wdot, v4, cov,
    u3, pd).
    """
    w = 0
    mact = wk[w:w + ma]
    w += ma
    p = wk[w:w + ma]
    w += ma
    ps = wk[w:w + ma]
    w += ma
    pst = wk[w:w + ma]
    w += ma
    pc = wk[w:w + ma]
    w += ma
    var = wk[w:w + ma]
    w += ma
    along = wk[w:w + ma]
    w += ma
    skew = wk[w:w + ma]
    w += ma
    tmp = wk[w:w + ma]
    w += ma
    step = wk[w:w + ma]
    w += ma
    bvar = wk[w:w + ma]
    w += ma
    fused = wk[w:w + 3]
    w += 3
    wdot = wk[w:w + 3]
    w += 3
    v4 = wk[w:w + 4]
    w += 4
    cov = wk[w:w + 9].reshape((3, 3))
    w += 9
    u3 = wk[w:w + 3]
    w += 3
    pd = wk[w:w + dmax]
    return (mact, p, ps, pst, pc, var, along, skew, tmp, step, bvar, fused, wdot, v4, cov, u3,
            pd)


@njit(cache=True)
def monitor_epochs(stamps, rates, invalid, has_invalid, offsets, has_off, variance, has_var,
                   cf, ci, fb, ib, active, mring, gring, gscale, wk, out, x_bar, P_bar,
                   b_hat, P_b, blend, kf_k1, kf_k2, kf_x, cal_out):
    """
    Epochs i = 0.. of the inputs until one is not covered.

    Returns (i, status): DONE (all n), FALLBACK (epoch i untouched) or ALARM (epoch i's body done,
    the decision pending), CALIBRATED (epoch i ended the calibration: the core finishes it). ``fb``
    / ``ib``: the float / int state (state_sizes), ``wk`` scratch of at least work_size(m) floats.
    Calibrating (CI_CALIBRATING): the two-stage KF's arrays are updated in place and each epoch's
    (p, w) goes to ``cal_out`` rows; ``kf_k1``, ``kf_k2`` (r x 3m) and ``kf_x`` (3m) are scratch
    allocated by numpy: OpenBLAS's small products depend on where their operands lie, and results
    held there give the core's bits (test_fast_equivalence). Each epoch's steps are
    Monitor.update's, one helper each (docs/architecture.md, "The compiled Monitor").
    """
    # the per-set arrays bare (_bare: the caller holds them for the call): the steps' views of
    # them cost no reference counting per epoch (a per-epoch atomic count on each, else)
    cf, ci, fb, ib, wk = _bare(cf), _bare(ci), _bare(fb), _bare(ib), _bare(wk)
    mring, gring, gscale = _bare(mring), _bare(gring), _bare(gscale)
    n, ma, m, threshold = stamps.shape[0], ci[CI_MA], ci[CI_M], cf[CF_THRESHOLD]
    full, comp_none, isolate = ci[CI_FULL] != 0, ci[CI_COMP] == 1, ci[CI_ISOLATE] != 0
    calibrating, learning = ci[CI_CALIBRATING] != 0, ci[CI_LEARNING] != 0
    idx, dev_of, dev_count, dev_dof, dev_learn, dev_idx = _int_constants(ci)
    fusion, V, comp, motion_dev, sprt, kf, block = _float_constants(
        cf, ma, ci[CI_NDEV], ci[CI_DMAX], calibrating)
    msp, dev_e0, dev_q, dev_inv = motion_dev
    devices = (msp, dev_of, dev_count, dev_dof, dev_learn, dev_idx, dev_e0, dev_q, dev_inv)
    sprt_state, comp_state, motion, health, block_state, slope, win = _state_arrays(fb, ib, ci)
    block_on, window_on = ci[CI_BLOCK_ON] != 0 and not calibrating, ci[CI_WINDOW_ON] != 0
    llr = sprt_state[0]
    sc = fb[0:SC_SIZE]
    (mact, p, ps, pst, pc, var, along, skew, tmp, step, bvar, fused, wdot, v4, cov, u3,
     pd) = _scratch(wk, ma, ci[CI_DMAX])
    valid = np.empty(m, np.bool_)
    for i in range(n):
        stamp = stamps[i]
        # ---- coverage (nothing mutated before this passes)
        all_valid = _all_valid(rates, i, valid)
        if not all_valid and not _active_valid(valid, idx):
            return i, FALLBACK
        vis = False
        if learning and _unlearned_visible(rates, i, idx, fusion[0], comp, cf, mact, fused, v4):
            # Compensator.visible: the KF may step on this epoch, in the core, unless a fault
            # hypothesis holds (Compensator.hold_gate): the kernel runs it, the motion model
            # not learning
            if not _fault_held(llr, ma, cf[CF_HOLD_GATE] * threshold):
                return i, FALLBACK
            vis = True
        dt = _health_step(stamp, i, invalid, has_invalid, valid, all_valid, sc, health, cf)
        _fused_rate(rates, i, idx, fusion, ci[CI_BUDGET] != 0, cf, mact, fused, along, bvar, cov)
        np.dot(V, mact, p)  # parity
        if calibrating:
            done = _calibration_epoch(i, p, fused, dt, variance, has_var, idx, kf, x_bar, P_bar,
                                      b_hat, P_b, blend, kf_k1, kf_k2, kf_x, ci[CI_MOTION] != 0,
                                      sc, motion, devices, cf, tmp, ps, pd, u3)
            _write_out(out[i], fused, cov, p, ps, ps, llr, False, sc[SC_S2], idx, full)
            _write_calibration_row(cal_out[i], p, fused)
            if done:
                return i, CALIBRATED
            continue
        s2, scaled = _compensate(i, p, fused, dt, offsets, has_off, variance, has_var, comp_none,
                                 ci, cf, sc, idx, fusion[3], comp, comp_state, motion, devices,
                                 tmp, ps, pst, var, along, skew, wdot, v4, pd, u3, vis, slope)
        k = _stamp_ring(stamp, sc, mring)
        _settle(pst, k, cf[CF_SETTLE_N])
        smax = _sprt_step(pst, pc, k, sprt, sprt_state, ci[CI_CONTROL] != 0, threshold, cf)
        block_done = block_on and _block_step(pst, fused, k, cf[CF_SETTLE_N], scaled,
                                              comp_state[2], comp[4], ci, cf, sc, block,
                                              block_state, tmp, step)  # scratch: tmp, step
        _guard_record(k, ps, comp_state[2], scaled, sc, gring, gscale)
        if not comp_none:
            _track(ps, smax, threshold, ci[CI_TRACK] != 0, V, comp_state, sc, cf, tmp, step)
        window_done = window_on and _window_step(pst, fused, k, cf[CF_SETTLE_N], scaled,
                                                 comp_state[2], comp[4], ci, sc, block[1], win)
        _write_out(out[i], fused, cov, p, ps, pc, llr, True, s2, idx, full)
        status = _epoch_status(isolate, llr, smax, threshold, sc, block_done, block_state[0],
                               cf[CF_BLOCK_THRESHOLD], window_done)
        if status != DONE:
            return i, status
    return n, DONE


@njit(cache=True, inline=_STEP)
def _epoch_status(isolate, llr, smax, threshold, sc, block_done, bllr, block_threshold,
                  window_done):
    """
    Return the epoch's status: ALARM (the per-sample test's, the block test's at a block's end).

    WINDOW / WINDOW_ALARM: the epoch completed the re-measure window, which the core ends
    before it decides (Monitor.update: the window's step comes before the decision).
    """
    alarm = isolate and _decide(llr, smax, threshold, sc)
    if window_done:
        return WINDOW_ALARM if alarm else WINDOW
    if alarm:
        return ALARM
    if isolate and block_done and sc[SC_LATCHED] == 0.0 and _block_alarm(bllr, block_threshold):
        return ALARM  # Monitor.update's _decide_block, in the core's decide
    return DONE


@njit(cache=True, inline=_STEP)
def _all_valid(rates, i, valid):
    """Mark epoch i's finite rates in ``valid``; True if all are."""
    all_valid = True
    for j in range(valid.shape[0]):
        v = rates[i, j]
        valid[j] = not (math.isinf(v) or math.isnan(v))
        if not valid[j]:
            all_valid = False
    return all_valid


@njit(cache=True, inline=_STEP)
def _active_valid(valid, idx):
    """Every active sensor has a valid rate (the epoch is complete)."""
    for a in range(idx.shape[0]):
        if not valid[idx[a]]:
            return False
    return True


@njit(cache=True, inline=_STEP)
def _unlearned_visible(rates, i, idx, pinv, comp, cf, mact, fused, v4):
    """Compensator.visible on epoch i's fused rate (the caller falls back to the core)."""
    X, sp2, vii, v2, W, rest_rate, rest_inv = comp
    for a in range(idx.shape[0]):
        mact[a] = rates[i, idx[a]]
    np.dot(pinv, mact, fused)
    return _visible(fused, rest_rate, rest_inv, W, sp2, cf[CF_LEARN_FRACTION], v4)


@njit(cache=True, inline=_STEP)
def _fault_held(llr, ma, hold):
    """
    Return True if some S_i is at or over ``hold`` (Compensator.hold_gate B) before the step.

    Every S_i falls by at most B / n_d in one step, so one stays at or over learn_gate B and the
    core would queue nothing for the KF: the kernel runs the epoch (0: no gate).
    """
    if hold <= 0.0 or ma == 0:
        return False
    for a in range(ma):
        if llr[a] >= hold:
            return True
    return False


@njit(cache=True, inline=_STEP)
def _health_step(stamp, i, invalid, has_invalid, valid, all_valid, sc, health, cf):
    """
    SensorHealth.update on a complete epoch (no sensor fails); returns dt.

    dt = stamp - previous stamp, 0 at the first epoch and where the clocks restart (a backward
    stamp, a gap over the timeout, notify_time_jump).
    """
    samples, n_invalid, n_missing, consec, last_valid = health
    m = valid.shape[0]
    sc[SC_EPOCHS] += 1.0
    if all_valid:
        for j in range(m):
            samples[j] += 1
        if sc[SC_CONSEC_NZ] != 0.0:
            for j in range(m):
                consec[j] = 0
            sc[SC_CONSEC_NZ] = 0.0
    else:
        for j in range(m):
            if has_invalid:
                bad = invalid[i, j] and not valid[j]
                if not valid[j] and not bad:
                    n_missing[j] += 1
            else:
                bad = not valid[j]
            if valid[j]:
                samples[j] += 1
                consec[j] = 0
            if bad:
                n_invalid[j] += 1
                consec[j] += 1
        sc[SC_CONSEC_NZ] = 1.0
    prev = sc[SC_PREV_STAMP]
    dt = 0.0 if prev != prev else stamp - prev
    if sc[SC_RESTART] != 0.0 or dt < 0 or dt > cf[CF_TIMEOUT]:
        for j in range(m):
            last_valid[j] = stamp
        sc[SC_RESTART] = 0.0
        dt = 0.0
    sc[SC_PREV_STAMP] = stamp
    for j in range(m):
        if valid[j]:
            last_valid[j] = stamp
    return dt


@njit(cache=True, inline=_STEP)
def _fused_rate(rates, i, idx, fusion, budget, cf, mact, fused, along, bvar, cov):
    """
    Fused rate (15) w = H+ m_act and its covariance, into ``fused`` / ``cov``.

    With the error budget: cov = H+ diag(noise^2 + budget(w)) H+^T (core/error_budget.py),
    else the configuration's. Matrix-vector products through BLAS (np.dot), as numpy's @ does:
    the same sums.
    """
    pinv, cov0, noise2_act, axes = fusion
    ma = idx.shape[0]
    for a in range(ma):
        mact[a] = rates[i, idx[a]]
    np.dot(pinv, mact, fused)
    if budget:
        bmis = cf[CF_BMIS]
        bsf = cf[CF_BSF]
        bbias = cf[CF_BBIAS]
        ww = np.dot(fused, fused)
        np.dot(axes, fused, along)
        for a in range(ma):
            al = along[a]
            perp2 = max(ww - al * al, 0.0)
            bvar[a] = noise2_act[a] + (bmis * perp2 + bsf * al * al + bbias)
        for r in range(3):
            for c in range(3):
                s = 0.0
                for a in range(ma):
                    s += (pinv[r, a] * bvar[a]) * pinv[c, a]
                cov[r, c] = s
    else:
        for r in range(3):
            for c in range(3):
                cov[r, c] = cov0[r, c]


@njit(cache=True)
def _calibration_epoch(i, p, fused, dt, variance, has_var, idx, kf, x_bar, P_bar, b_hat, P_b,
                       blend, kf_k1, kf_k2, kf_x, motion_model, sc, motion, devices, cf, tmp, ps,
                       pd, u3):
    """
    Run Monitor._calibration_epoch; True when the calibration ends.

    The motion model on the residual before the update, then the KF step (12)-(19) and the
    parity it compensates, into ``ps``.
    """
    _kf_parity(p, fused, x_bar, blend, b_hat, kf_x, tmp, ps)
    if motion_model:
        _motion_variance(ps, fused, dt, True, True, sc, motion, devices, cf, pd, u3)
    sc[SC_CALIB_ELAPSED] += dt
    u_kf, ry_kf = kf
    _kf_step(p, fused, x_bar, P_bar, b_hat, P_b, blend, u_kf, ry_kf, cf[CF_KF_A], cf[CF_KF_QX],
             idx.shape[0], kf_k1, kf_k2, _largest_own_variance(variance, has_var, i, idx),
             cf[CF_KF_GATE])
    sc[SC_KF_STEPPED] = 1.0
    _kf_parity(p, fused, x_bar, blend, b_hat, kf_x, tmp, ps)
    return sc[SC_CALIB_ELAPSED] >= cf[CF_CALIB_TIME]


@njit(cache=True, inline=_STEP)
def _kf_parity(p, fused, x_bar, blend, b_hat, kf_x, tmp, ps):
    """Compensate the parity with the calibration KF's X and b: p - X w - b, into ``ps``."""
    _kf_x(x_bar, blend, b_hat, kf_x)
    np.dot(kf_x.reshape((ps.shape[0], 3)), fused, tmp)
    for a in range(ps.shape[0]):
        ps[a] = (p[a] - tmp[a]) - b_hat[a]


@njit(cache=True, inline=_STEP)
def _largest_own_variance(variance, has_var, i, idx):
    """Return the largest of epoch i's own variances over the active sensors (the KF's R)."""
    extra = 0.0
    if has_var[i]:
        for a in range(idx.shape[0]):
            v = variance[i, idx[a]]
            if a == 0 or v > extra:
                extra = v
    return extra


@njit(cache=True, inline=_STEP)
def _write_calibration_row(co, p, fused):
    """One calibration epoch's (p, w) for the core's noise estimate."""
    ma = p.shape[0]
    for a in range(ma):
        co[a] = p[a]
    co[ma] = fused[0]
    co[ma + 1] = fused[1]
    co[ma + 2] = fused[2]


@njit(cache=True, inline=_STEP)
def _write_out(o, fused, cov, p, ps, pc, llr, has_llr, s2, idx, full):
    """
    One output row: fused (3), covariance (9), parity, modified, controlled, llr, motion_std.

    In sensor order, 0 for inactive sensors; llr 0 unless ``has_llr`` (calibration).
    """
    o[0] = fused[0]
    o[1] = fused[1]
    o[2] = fused[2]
    for r in range(3):
        for c in range(3):
            o[3 + 3 * r + c] = cov[r, c]
    base = 12
    m = (o.shape[0] - 13) // 4
    if not full:
        for j in range(4 * m):
            o[base + j] = 0.0
    for a in range(idx.shape[0]):
        j = idx[a]
        o[base + j] = p[a]
        o[base + m + j] = ps[a]
        o[base + 2 * m + j] = pc[a]
        o[base + 3 * m + j] = llr[a] if has_llr else 0.0
    o[base + 4 * m] = math.sqrt(s2)


@njit(cache=True, inline=_STEP)
def _compensate(i, p, fused, dt, offsets, has_off, variance, has_var, comp_none, ci, cf, sc, idx,
                axes, comp, comp_state, motion, devices, tmp, ps, pst, var, along, skew, wdot, v4,
                pd, u3, held, slope):
    """
    Monitor._compensate: the modified parity (21) into ``ps`` and the test's into ``pst``.

    "modified": p_s = p - X w - b, the motion variance s^2, the skew of unsynchronised stamps
    and each sample's own variance, the test scale; "none": p_s = p. Returns (s^2, scaled).
    ``held``: a visible epoch run under a fault hypothesis (_fault_held): the motion model does
    not learn on it. With ``learn_lag`` the lag regressor steps ("modified" only, _rate_slope).
    """
    s2 = 0.0
    if comp_none:
        for a in range(ps.shape[0]):
            ps[a] = p[a]
            pst[a] = p[a]
        return s2, False
    X = comp[0]
    comp_b, prev_fused = comp_state[0], comp_state[3]
    _modified_parity(p, fused, X, comp_b, tmp, ps)
    if ci[CI_SLOPE_ON] != 0:
        moved = ci[CI_LEARNING] != 0 and _rest_distance(fused, comp[5], comp[6]) > 1.0
        _rate_slope(fused, dt, moved, sc, slope)
    motion_model = ci[CI_MOTION] != 0
    if motion_model:
        s2 = _motion_variance(ps, fused, dt, False, sc[SC_LATCHED] == 0.0 and not held, sc,
                              motion, devices, cf, pd, u3)
    has_skew = _skew_variance(i, fused, dt, offsets, has_off, variance, has_var, idx, axes,
                              prev_fused, sc, wdot, along, skew)
    prev_fused[0] = fused[0]
    prev_fused[1] = fused[1]
    prev_fused[2] = fused[2]
    sc[SC_HAS_PREV_FUSED] = 1.0
    calcov = ci[CI_CALCOV] != 0
    if calcov or motion_model or has_skew:
        _test_scale(ps, fused, s2, has_skew, skew, calcov, comp, comp_state[2], sc, var, tmp,
                    v4, pst)
        return s2, True
    for a in range(ps.shape[0]):
        pst[a] = ps[a]
    return s2, False


@njit(cache=True, inline=_STEP)
def _rate_slope(fused, dt, moved, sc, slope):
    """
    RateSlope.update: w_dot = (w_k - w_{k-N}) / (dt_{k-N+1} + ... + dt_k), the lag regressor.

    The rates oldest first (the oldest dropped once N + 1 are held), restarted where dt is not
    > 0; the intervals summed in order, as the core sums them; 0 until two rates. ``moved``
    (Compensator.moved) counts the epochs in a row that moved, at most N + 1 (``slope.run``).
    """
    rates, dts, value = slope
    ring = rates.shape[0]
    n = int(sc[SC_SLOPE_N])
    if n > 0 and not dt > 0:
        n = 0
        sc[SC_SLOPE_RUN] = 0.0
    if n == ring:
        for k in range(ring - 1):
            for r in range(3):
                rates[k, r] = rates[k + 1, r]
        for k in range(ring - 2):
            dts[k] = dts[k + 1]
        n -= 1
    for r in range(3):
        rates[n, r] = fused[r]
    if n > 0:
        dts[n - 1] = dt
    n += 1
    sc[SC_SLOPE_N] = n
    sc[SC_SLOPE_RUN] = min(sc[SC_SLOPE_RUN] + 1.0, float(ring)) if moved else 0.0
    span = 0.0
    for k in range(n - 1):
        span += dts[k]
    for r in range(3):
        value[r] = (rates[n - 1, r] - rates[0, r]) / span if span > 0 else 0.0


@njit(cache=True, inline=_STEP)
def _modified_parity(p, fused, X, comp_b, tmp, ps):
    """Compensator.modified (21): p_s = p - X w - b, into ``ps``."""
    np.dot(X, fused, tmp)
    for a in range(ps.shape[0]):
        ps[a] = (p[a] - tmp[a]) - comp_b[a]


@njit(cache=True, inline=_STEP)
def _skew_variance(i, fused, dt, offsets, has_off, variance, has_var, idx, axes, prev_fused, sc,
                   wdot, along, skew):
    """
    Sum the test's extra variance per active sensor into ``skew``; False if there is none.

    Unsynchronised stamps: (h_j . w_dot dt_j)^2, w_dot the fused rate differenced over the
    epoch; plus each sample's own variance (accelerometers: lever arm).
    """
    ma = idx.shape[0]
    has_skew = False
    if has_off[i] and sc[SC_HAS_PREV_FUSED] != 0.0 and dt > 0:
        for r in range(3):
            wdot[r] = (fused[r] - prev_fused[r]) / dt
        np.dot(axes, wdot, along)
        for a in range(ma):
            e = along[a] * offsets[i, idx[a]]
            skew[a] = e * e
        has_skew = True
    if has_var[i]:
        for a in range(ma):
            own = variance[i, idx[a]]
            skew[a] = skew[a] + own if has_skew else own
        has_skew = True
    return has_skew


@njit(cache=True, inline=_STEP)
def _homogeneous(fused, v4):
    """Write v = (w, 1) into ``v4``."""
    v4[0] = fused[0]
    v4[1] = fused[1]
    v4[2] = fused[2]
    v4[3] = 1.0


@njit(cache=True, inline=_STEP)
def _quadratic_form(W, a, v4):
    """v^T W_a v: the variance of sensor a's compensation error X w + b, v = (w, 1)."""
    q = 0.0
    for x in range(4):
        t = 0.0
        for y in range(4):
            t += W[a, x, y] * v4[y]
        q += v4[x] * t
    return q


@njit(cache=True, inline=_STEP)
def _test_scale(ps, fused, s2, has_skew, skew, calcov, comp, scale_last, sc, var, tmp, v4, pst):
    """
    Compensator.scale: p_s sqrt(sigma_p^2 / var) into ``pst``, the scale into ``scale_last``.

    var = sigma_p^2 + V_ii s^2 (+ V^2 skew) (+ max(v^T W v, 0) with the calibration covariance).
    """
    X, sp2, vii, v2, W, rest_rate, rest_inv = comp
    ma = ps.shape[0]
    for a in range(ma):
        var[a] = sp2[a] + vii[a] * s2
    if has_skew:
        np.dot(v2, skew, tmp)
        for a in range(ma):
            var[a] = var[a] + tmp[a]
    if calcov:
        _homogeneous(fused, v4)
        for a in range(ma):
            var[a] = var[a] + max(_quadratic_form(W, a, v4), 0.0)
    for a in range(ma):
        scale_last[a] = math.sqrt(sp2[a] / var[a])
        pst[a] = ps[a] * scale_last[a]
    sc[SC_HAS_SCALE] = 1.0


@njit(cache=True, inline=_STEP)
def _stamp_ring(stamp, sc, mring):
    """Put the epoch's stamp into the onset ring; returns the epoch's k."""
    k = int(sc[SC_K])
    mring[k % mring.shape[0]] = stamp
    sc[SC_K] = k + 1
    return k


@njit(cache=True, inline=_STEP)
def _settle(pst, k, settle_n):
    """Ramp the sensitivity after calibration: (k + 1) / n_s for the first n_s epochs."""
    if k < settle_n:
        ramp = (k + 1) / settle_n
        for a in range(pst.shape[0]):
            pst[a] = pst[a] * ramp


@njit(cache=True, inline=_STEP)
def _sprt_step(pst, pc, k, sprt, sprt_state, control, threshold, cf):
    """
    ParitySPRT.step (4)-(6) / (22)-(24) with the bound; returns the largest statistic.

    The control (22) into ``pc``, then llr <- max(0, llr + gain (|pc| - half)), the increment
    limited as ParitySPRT.limit_increment does (cap +B/n_c plus a gross sample's credit, floor
    -B/n_f; core/sequential.py bound_steps).
    """
    dgain, dhalf, dinv = sprt
    llr, last_reset, state_k, last_gross, gross_left = sprt_state
    _control(pst, pc, dhalf, dinv, control)
    evidence_n = cf[CF_EVIDENCE_N]
    evidence_dn = cf[CF_EVIDENCE_DN]
    smax = -np.inf
    for a in range(pc.shape[0]):
        ap = abs(pc[a])
        if evidence_n > 0.0:
            ap = _gross_cap(ap, a, k, dgain, dhalf, dinv, last_gross, gross_left, threshold,
                            cf)
            if evidence_dn > 0.0:
                lo = dhalf[a] - threshold / (dgain[a] * evidence_dn)
                if ap < lo:
                    ap = lo
        v = llr[a] + dgain[a] * (ap - dhalf[a])
        if v < 0.0:
            v = 0.0
        llr[a] = v
        if v == 0.0:
            last_reset[a] = k
        if v > smax:
            smax = v
    state_k[0] = k
    return smax


@njit(cache=True, inline=_STEP)
def _gross_cap(ap, a, k, dgain, dhalf, dinv, last_gross, gross_left, threshold, cf):
    """|p*_a| capped at +B/n_c, a gross sample's credit added (ParitySPRT._bounded)."""
    hi = dhalf[a] + threshold / (dgain[a] * cf[CF_CAP_N])
    capped = ap if ap < hi else hi
    if ap * dinv[a] >= cf[CF_GROSS_Z]:
        credit = min(1.0 / cf[CF_GROSS_SHARE],
                     gross_left[a] + (k - last_gross[a]) * (1.0 / cf[CF_EVIDENCE_N]))
        used = min((ap - capped) * dgain[a] / threshold, credit)
        capped = capped + used * threshold / dgain[a]
        gross_left[a] = credit - used
        last_gross[a] = k
    return capped


@njit(cache=True, inline=_STEP)
def _control(pst, pc, dhalf, dinv, control):
    """(22): every component but the largest (in sigma) clipped to +-half, into ``pc``."""
    ma = pst.shape[0]
    if control:
        jmax = 0
        best = -1.0
        for a in range(ma):
            z = abs(pst[a]) * dinv[a]
            if z > best or a == 0:
                best = z
                jmax = a
        for a in range(ma):
            if abs(pst[a]) > dhalf[a] and a != jmax:
                pc[a] = math.copysign(dhalf[a], pst[a])
            else:
                pc[a] = pst[a]
    else:
        for a in range(ma):
            pc[a] = pst[a]


@njit(cache=True, inline=_STEP)
def _guard_record(k, ps, scale_last, scaled, sc, gring, gscale):
    """CascadeGuard.record: the parity under one scale per epoch (their mean) into the ring."""
    ma = ps.shape[0]
    sbar = 1.0
    if scaled:
        s = 0.0
        for a in range(ma):
            s += scale_last[a]
        sbar = s / ma
    if sc[SC_K0] != sc[SC_K0]:
        sc[SC_K0] = k
    g = k % gscale.shape[0]
    for a in range(ma):
        gring[g, a] = ps[a] * sbar
    gscale[g] = sbar


@njit(cache=True, inline=_STEP)
def _track(ps, smax, threshold, tracking, V, comp_state, sc, cf, tmp, step):
    """
    Compensator.learn (tracking of b): b += V (gain s^2 p_s), while no statistic rises.

    Gated as the core gates it (Monitor._track): the guard not latched and every per-sample
    statistic under learn_gate B (the block statistics do not gate it).
    """
    comp_b, comp_db, scale_last, prev_fused = comp_state
    learn = sc[SC_LATCHED] == 0.0 and smax < cf[CF_LEARN_GATE] * threshold
    if tracking and learn and sc[SC_HAS_SCALE] != 0.0:
        gain = cf[CF_GAIN]
        for a in range(ps.shape[0]):
            tmp[a] = gain * scale_last[a] ** 2 * ps[a]
        np.dot(V, tmp, step)
        for a in range(ps.shape[0]):
            comp_db[a] += step[a]
            comp_b[a] += step[a]


@njit(cache=True, inline=_STEP)
def _block_step(pst, fused, k, settle_n, scaled, scale_last, W, ci, cf, sc, block, block_state,
                pbar, z):
    """
    BlockMeanTest.step: add the test parity (and s_k,i [w_k; 1]); True at a block's end.

    The scale s_k,i is the one ``pst`` carries (Monitor._block_step): the test scale (1 if
    unscaled) times the settle ramp. At the end: _block_end, then the sums start again.
    """
    bllr, total, reg, blast = block_state
    _block_sum(pst, fused, k, settle_n, scaled, scale_last, ci[CI_BLOCK_MODEL] != 0, total, reg)
    count = sc[SC_BLOCK_COUNT] + 1.0
    sc[SC_BLOCK_K] = k
    if count < ci[CI_BLOCK_N]:
        sc[SC_BLOCK_COUNT] = count
        return False
    _block_end(k, W, ci, cf, block, block_state, pbar, z)
    sc[SC_BLOCK_COUNT] = 0.0
    return True


@njit(cache=True, inline=_STEP)
def _block_sum(pst, fused, k, settle_n, scaled, scale_last, model, total, reg):
    """
    BlockMeanTest.block_mean's sums: total += the test parity; model: reg += s_k,i [w_k; 1].

    The scale s_k,i is the one ``pst`` carries (Monitor._block_step): the test scale (1 if
    unscaled) times the settle ramp.
    """
    ma = pst.shape[0]
    for a in range(ma):
        total[a] += pst[a]
    if model:
        ramp = k < settle_n
        r = (k + 1) / settle_n if ramp else 1.0
        for a in range(ma):
            s = (scale_last[a] * r if ramp else scale_last[a]) if scaled else r
            reg[a, 0] += s * fused[0]
            reg[a, 1] += s * fused[1]
            reg[a, 2] += s * fused[2]
            reg[a, 3] += s


@njit(cache=True, inline=_STEP)
def _block_pbar(W, n, model, diag, total, reg, pbar):
    """
    Write the block's scaled mean pbar_i = r_i total_i / n (BlockMeanTest.block_mean).

    r_i = sqrt(D_i / (D_i + max(u_i^T W_i u_i, 0))) (model_scale), u_i the regressor's mean
    (model), else 1.
    """
    for a in range(total.shape[0]):
        if model:
            q = 0.0
            for x in range(4):
                t = 0.0
                for y in range(4):
                    t += W[a, x, y] * (reg[a, y] / n)
                q += (reg[a, x] / n) * t
            r = math.sqrt(diag[a] / (diag[a] + max(q, 0.0)))
            pbar[a] = r * total[a] / n
        else:
            pbar[a] = total[a] / n


@njit(cache=True, inline=_STEP)
def _window_step(pst, fused, k, settle_n, scaled, scale_last, W, ci, sc, diag, window):
    """
    Step the re-measure window (Monitor._block_window_step, measuring): True at its end.

    The block test's sums (_block_sum) into the window's; at a block's end its scaled mean
    (_block_pbar) is the window's next row and the sums start again; True once it holds
    window.blocks rows (the caller ends the window in the core: BlockMeanTest.remeasure).
    """
    total, reg, means = window
    if sc[SC_WINDOW_N] >= ci[CI_WINDOW_BLOCKS]:
        return True  # full (the core ends a window as it fills, never hands one over so)
    model = ci[CI_BLOCK_MODEL] != 0
    _block_sum(pst, fused, k, settle_n, scaled, scale_last, model, total, reg)
    count = sc[SC_WINDOW_COUNT] + 1.0
    sc[SC_WINDOW_K] = k
    if count < ci[CI_BLOCK_N]:
        sc[SC_WINDOW_COUNT] = count
        return False
    row = int(sc[SC_WINDOW_N])
    _block_pbar(W, float(ci[CI_BLOCK_N]), model, diag, total, reg, means[row])
    for a in range(total.shape[0]):
        total[a] = 0.0
        for x in range(4):
            reg[a, x] = 0.0
    sc[SC_WINDOW_COUNT] = 0.0
    sc[SC_WINDOW_N] = row + 1.0
    return row + 1 >= ci[CI_WINDOW_BLOCKS]


@njit(cache=True, inline=_STEP)
def _block_end(k, W, ci, cf, block, block_state, pbar, z):
    """
    Step the block test at a block's end: the scaled mean, its scores z, the bounded CUSUM.

    pbar_i = r_i total_i / n_b, r_i = sqrt(D_i / (D_i + max(u_i^T W_i u_i, 0))), u_i the
    regressor's mean; S <- max(0, S + clip(alpha (|z| - alpha / 2), lo, hi)), isolating: only
    the largest |z| may rise.
    """
    scores, diag, alpha, half = block
    bllr, total, reg, blast = block_state
    ma = total.shape[0]
    _block_pbar(W, float(ci[CI_BLOCK_N]), ci[CI_BLOCK_MODEL] != 0, diag, total, reg, pbar)
    np.dot(scores, pbar, z)
    jmax = 0
    for a in range(ma):
        z[a] = abs(z[a])
        if z[a] > z[jmax]:
            jmax = a
    isolating = ci[CI_BLOCK_ISOLATING] != 0
    lo, hi = cf[CF_BLOCK_LO], cf[CF_BLOCK_HI]
    for a in range(ma):
        inc = alpha[a] * (z[a] - half[a])
        if isolating and a != jmax and inc > 0.0:
            inc = 0.0
        v = bllr[a] + min(max(inc, lo), hi)
        if v < 0.0:
            v = 0.0
        bllr[a] = v
        if v == 0.0:
            blast[a] = k
        total[a] = 0.0
        for x in range(4):
            reg[a, x] = 0.0


@njit(cache=True, inline=_STEP)
def _block_alarm(bllr, threshold):
    """BlockMeanTest.alarm: some block statistic at or over B_b (the core decides which)."""
    for a in range(bllr.shape[0]):
        if bllr[a] >= threshold:
            return True
    return False


@njit(cache=True, inline=_STEP)
def _decide(llr, smax, threshold, sc):
    """
    Monitor._decide's part the kernel holds: a latched guard; True on an alarm (for the core).

    Latched: the statistics held at B until all are under RELEASE_FRACTION B.
    """
    if sc[SC_LATCHED] != 0.0:
        ma = llr.shape[0]
        rmax = -np.inf
        for a in range(ma):
            if llr[a] > threshold:
                llr[a] = threshold
            if llr[a] > rmax:
                rmax = llr[a]
        if ma == 0 or rmax < 0.1 * threshold:  # core.decision.RELEASE_FRACTION
            sc[SC_LATCHED] = 0.0
        return False
    return smax >= threshold


@njit(cache=True, inline=_STEP)
def _visible(fused, rest_rate, rest_inv, W, sp2, fraction, v4):
    """Compensator.visible: the rate moved off calibration's and X w shows against sigma_p."""
    if _rest_distance(fused, rest_rate, rest_inv) <= 1.0:
        return False
    _homogeneous(fused, v4)
    for a in range(sp2.shape[0]):
        if _quadratic_form(W, a, v4) > fraction * sp2[a]:
            return True
    return False


@njit(cache=True, inline=_STEP)
def _rest_distance(fused, rest_rate, rest_inv):
    """Compensator.rest_distance: (w - w_c)^T C^-1 (w - w_c) / REST_SIGMA^2."""
    d2 = 0.0
    for r in range(3):
        t = 0.0
        for c in range(3):
            t += rest_inv[r, c] * (fused[c] - rest_rate[c])
        d2 += (fused[r] - rest_rate[r]) * t
    return d2


@njit(cache=True, inline=_STEP)
def _motion_variance(ps, fused, dt, fault_free, learn, sc, motion, devices, cf, pd, u3):
    """
    MotionVariance.update: s^2 of the model error the motion leaves in the parity; returns it.

    Features |w|^2 (or |w - ref|^2) and |w_dot|^2; the residual is the whole parity's energy
    (``fault_free``: calibration) or what the device of the largest |p_s|/sigma leaves out of
    it; envelope and learned model as core/variance.py.
    """
    sff, sfy, coef, prev_rate, acc, ref = motion
    has_prev = sc[SC_HAS_PREV_RATE] != 0.0
    acc2 = _rate_change(fused, dt, has_prev, prev_rate, acc)
    sc[SC_HAS_PREV_RATE] = 1.0
    w2 = _feature_w2(fused, dt, sc, ref, cf[CF_REF_TIME], u3)
    if fault_free:
        resid = np.dot(ps, ps)
        e0 = cf[CF_E0_ALL]
        q = cf[CF_Q_ALL]
        dof = int(cf[CF_DOF_ALL])
        robust = True
    else:
        resid, e0, q, dof, robust = _device_residual(ps, devices, pd)
    budget = cf[CF_BUDGET_RATE2] * w2 + cf[CF_BUDGET_ACCEL2] * acc2
    if dof > 0:
        inst = max(0.0, resid - q * e0) / dof
        excess = (resid - e0) / dof
        sc[SC_EXCESS] = excess
        if learn and robust and has_prev and budget > cf[CF_NOISE2]:
            _learn(w2, acc2, excess, sc, sff, sfy, coef, cf[CF_MDT], cf[CF_LEARN_TIME])
    else:
        inst = 0.0
    model = coef[0] * w2 + coef[1] * acc2
    cap = max(budget, cf[CF_LEARNED_MARGIN] * model)
    decay = math.exp(-dt / cf[CF_RELEASE]) if dt > 0 else 1.0
    env = max(min(inst, cap), sc[SC_ENV] * decay)
    sc[SC_ENV] = env
    s2 = max(env, model)
    sc[SC_S2] = s2
    return s2


@njit(cache=True, inline=_STEP)
def _rate_change(fused, dt, has_prev, prev_rate, acc):
    """w_dot = (w - w_prev) / dt into ``acc`` (0 without a previous rate); returns |w_dot|^2."""
    if not has_prev or dt <= 0:
        acc[0] = 0.0
        acc[1] = 0.0
        acc[2] = 0.0
        acc2 = 0.0
    else:
        acc[0] = (fused[0] - prev_rate[0]) / dt
        acc[1] = (fused[1] - prev_rate[1]) / dt
        acc[2] = (fused[2] - prev_rate[2]) / dt
        acc2 = np.dot(acc, acc)
    prev_rate[0] = fused[0]
    prev_rate[1] = fused[1]
    prev_rate[2] = fused[2]
    return acc2


@njit(cache=True, inline=_STEP)
def _device_residual(ps, devices, pd):
    """
    |p_s|^2 less the part in the span of the device of the largest |p_s| / sigma.

    Returns (residual, e0, q, dof, learned from) of that device (core/variance.py
    MotionVariance.plan: a unit is a device, or a channel where too few devices are left).
    """
    msp, dev_of, dev_count, dev_dof, dev_learn, dev_idx, dev_e0, dev_q, dev_inv = devices
    energy = np.dot(ps, ps)
    j = 0
    best = -1.0
    for a in range(ps.shape[0]):
        z = abs(ps[a]) / msp[a]
        if z > best or a == 0:
            best = z
            j = a
    d = dev_of[j]
    nd = dev_count[d]
    pdv = pd[:nd]
    for r in range(nd):
        pdv[r] = ps[dev_idx[d, r]]
    if nd == dev_inv.shape[1]:
        inv = dev_inv[d]
    else:
        inv = np.ascontiguousarray(dev_inv[d, :nd, :nd])
    quad = np.dot(np.dot(pdv, inv), pdv)
    return energy - quad, dev_e0[d], dev_q[d], dev_dof[d], dev_learn[d] != 0


@njit(cache=True, inline=_STEP)
def _feature_w2(fused, dt, sc, ref, ref_time, u3):
    """
    MotionVariance.update's first feature: |w|^2, or |w - ref|^2 with a reference.

    reference_time > 0 (accelerometers: gravity): ref is the fused value's running mean,
    ref + (w - ref) min(1, dt / reference_time), the first epoch's w to begin with.
    """
    if ref_time <= 0:
        return np.dot(fused, fused)
    if sc[SC_HAS_REF] == 0.0:
        ref[0] = fused[0]
        ref[1] = fused[1]
        ref[2] = fused[2]
        sc[SC_HAS_REF] = 1.0
    elif dt > 0:
        g = min(1.0, dt / ref_time)
        ref[0] = ref[0] + (fused[0] - ref[0]) * g
        ref[1] = ref[1] + (fused[1] - ref[1]) * g
        ref[2] = ref[2] + (fused[2] - ref[2]) * g
    u3[0] = fused[0] - ref[0]
    u3[1] = fused[1] - ref[1]
    u3[2] = fused[2] - ref[2]
    return np.dot(u3, u3)


@njit(cache=True)
def _kf_x(x_bar, blend, b_hat, out):
    """TwoStageKalmanFilter.x: x_bar + blend b_hat, into ``out``."""
    bb = np.dot(blend, b_hat)
    for j in range(out.shape[0]):
        out[j] = x_bar[j] + bb[j]


@njit(cache=True)
def _kf_step(parity, w, x_bar, P_bar, b_hat, P_b, blend, u, r_y, a, qx, m, k1, k2, extra,
             gate):
    """
    TwoStageKalmanFilter.step(parity, w, extra, robust), bias_walk = 0, in place.

    ``gate`` > 0: robust, an outlier's innovation covariance scaled to put it at the gate
    (core/kalman.py).
    """
    n = 3 * m
    r = m - 3
    # predict (P_b^- = P_b: three scalings)
    for j in range(n):
        x_bar[j] *= a
    aa = a * a
    for j in range(n):
        for c in range(n):
            P_bar[j, c] *= aa
    for j in range(n):
        for c in range(m):
            blend[j, c] *= a
    for j in range(n):
        P_bar[j, j] += qx
    # update, as TwoStageKalmanFilter.update orders it
    h = np.empty((r, n))
    for q in range(r):
        for i in range(m):
            for j in range(3):
                h[q, 3 * i + j] = u[q, i] * w[j]
    y = np.dot(u, parity)
    hp = np.dot(h, P_bar)
    s = np.dot(h, blend)
    for q in range(r):
        for c in range(m):
            s[q, c] += u[q, c]
    sp = np.dot(s, P_b)
    s_bar = np.dot(hp, h.T)
    for q in range(r):
        for c in range(r):
            s_bar[q, c] += r_y[q, c]
    if extra != 0.0:  # U (extra I) U^T = extra I
        for q in range(r):
            s_bar[q, q] += extra
    s_b = np.dot(sp, s.T)
    for q in range(r):
        for c in range(r):
            s_b[q, c] += s_bar[q, c]
    innov_bar = y - np.dot(h, x_bar)
    innov = innov_bar - np.dot(s, b_hat)
    if gate > 0.0:  # core.kalman.outlier_scale: R + (k - 1) s_b, s_b -> k s_b
        chi2 = np.dot(innov, np.linalg.solve(s_b, innov))
        if chi2 > gate:
            k = chi2 / gate
            for q in range(r):
                for c in range(r):
                    s_bar[q, c] += (k - 1.0) * s_b[q, c]
                    s_b[q, c] *= k
    rhs1 = np.zeros((r, n))
    rhs1[:, :m] = sp
    k1[:, :] = np.linalg.solve(s_bar, hp)
    k2[:, :] = np.linalg.solve(s_b, rhs1)
    k_bar = k1
    k_b = np.ascontiguousarray(k2[:, :m])
    x_bar += np.dot(innov_bar, k_bar)
    P_bar -= np.dot(k_bar.T, hp)
    b_hat += np.dot(innov, k_b)
    P_b -= np.dot(k_b.T, sp)
    for j in range(n):
        for c in range(j, n):
            v = (P_bar[j, c] + P_bar[c, j]) * 0.5
            P_bar[j, c] = v
            P_bar[c, j] = v
    for j in range(m):
        for c in range(j, m):
            v = (P_b[j, c] + P_b[c, j]) * 0.5
            P_b[j, c] = v
            P_b[c, j] = v
    blend -= np.dot(k_bar.T, s)


@njit(cache=True)
def _learn(w2, acc2, excess, sc, sff, sfy, coef, mdt, learn_time):
    """MotionVariance._learn."""
    lam = math.exp(-mdt / learn_time)
    f0 = w2
    f1 = acc2
    for r in range(2):
        for c in range(2):
            sff[r, c] *= lam
    sfy[0] *= lam
    sfy[1] *= lam
    sff[0, 0] += f0 * f0
    sff[0, 1] += f0 * f1
    sff[1, 0] += f1 * f0
    sff[1, 1] += f1 * f1
    sfy[0] += f0 * excess
    sfy[1] += f1 * excess
    nl = sc[SC_NLEARN] + 1.0
    sc[SC_NLEARN] = nl
    if int(nl) % 64 == 0:
        _nnls2(sff, sfy, coef)
        sc[SC_COEF_CHANGED] = 1.0


@intrinsic
def _data(typingctx, arr):
    """Return the data pointer of ``arr`` (for numba.carray)."""
    sig = nbtypes.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


@njit(cache=True)
def _bare(a):
    """
    Return ``a`` as an array without a MemInfo: its views cost no reference counting.

    monitor_epochs makes ~60 views of its arguments and hands them to its steps each epoch;
    numba counts references on each with atomic operations, ~1 us per call (most of the
    per-sample kernel's set-up) and more per epoch in its steps. Only for arrays the caller
    keeps alive for the whole call (the arguments from Python), and C-ordered ones (carray
    reads the data in C order: anything else is refused).
    """
    if not a.flags.c_contiguous:
        raise ValueError('monitor kernel: an argument is not C-contiguous')
    return carray(_data(a), a.shape)


@njit(cache=True)
def monitor_one(stamp, rates, invalid, has_invalid, variance, has_var, cf, ci, fb, ib, active,
                mring, gring, gscale, wk, out):
    """
    monitor_epochs for one epoch without offsets, not calibrating; (m,) rows, ``out`` 1-D.

    Its one-row and unused arguments are made here: numba's dispatch from Python costs about
    0.1 us per argument, so the per-sample path passes 16, not 27; the others go on as bare
    arrays (_bare: the Python caller holds them). ``variance`` (m,) is read if ``has_var``.
    Returns the status.
    """
    m = rates.shape[0]
    if m != ci[CI_M] or (has_invalid and invalid.shape[0] != m) or (
            has_var and variance.shape[0] != m):
        raise ValueError('rates / invalid / variance: wrong number of channels')
    # the epoch's rows and the unused arguments: views of one allocation
    buf = np.zeros(2 * m + 14)
    buf[0] = stamp
    for j in range(m):
        buf[1 + j] = rates[j]
    if has_var:
        for j in range(m):
            buf[1 + m + j] = variance[j]
    z = buf[2 * m + 1:]
    zb = np.zeros(2 + m, dtype=np.bool_)
    zb[1] = has_var
    if has_invalid:
        for j in range(m):
            zb[2 + j] = invalid[j]
    _i, status = monitor_epochs(
        buf[:1], buf[1:m + 1].reshape((1, m)), zb[2:].reshape((1, m)), has_invalid,
        z[:1].reshape((1, 1)), zb[:1], buf[1 + m:2 * m + 1].reshape((1, m)), zb[1:2], _bare(cf),
        _bare(ci), _bare(fb), _bare(ib), _bare(active),
        _bare(mring), _bare(gring), _bare(gscale), _bare(wk),
        _bare(out).reshape((1, out.shape[0])),
        z[:3], z[:9].reshape((3, 3)), z[:1], z[:1].reshape((1, 1)), z[:3].reshape((3, 1)),
        z[:3].reshape((1, 3)), z[:3].reshape((1, 3)), z[:3], z[:0].reshape((0, 4)))
    return status


def warm() -> None:
    """
    Load the kernel (numba's on-disk cache, or compile once) with the real calls' types.

    So a run does not pay it at its first epoch.
    """
    ci = np.zeros(CI_HEADER, dtype=np.int64)
    cf = np.zeros(pack_sizes(0, 0, 1, False)[0])
    ci[CI_M] = 1
    ci[CI_DMAX] = 1
    ci[CI_SLOPE_RING] = 1
    fb = np.zeros(state_sizes(1, 0)[0])
    ib = np.zeros(state_sizes(1, 0)[1], dtype=np.int64)
    z2, b2 = np.zeros((0, 1)), np.zeros((0, 1), dtype=np.bool_)
    monitor_epochs(
        np.zeros(0),
        z2,
        b2,
        False,
        z2,
        np.zeros(0, dtype=np.bool_),
        z2,
        np.zeros(0, dtype=np.bool_),
        cf,
        ci,
        fb,
        ib,
        np.zeros(1, dtype=np.bool_),
        np.zeros(STAMP_RING),
        np.zeros((GUARD_RING, 1)),
        np.zeros(GUARD_RING),
        np.zeros(work_size(1)),
        np.zeros((0, out_width(1))),
        np.zeros(3),
        np.zeros((3, 3)),
        np.zeros(1),
        np.zeros((1, 1)),
        np.zeros((3, 1)),
        np.zeros((1, 3)),
        np.zeros((1, 3)),
        np.zeros(3),
        np.zeros((0, 4)),
    )
    one = (0.0, np.zeros(1), np.zeros(1, dtype=np.bool_), False, np.zeros(1), False, cf, ci, fb,
           ib, np.zeros(1, dtype=np.bool_),
           np.zeros(STAMP_RING), np.zeros((GUARD_RING, 1)), np.zeros(GUARD_RING),
           np.zeros(work_size(1)),
           np.zeros(out_width(1)))
    monitor_one.compile(tuple(numba.typeof(a) for a in one))  # compiled, not run
