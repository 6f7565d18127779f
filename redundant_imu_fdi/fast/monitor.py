"""
FastMonitor.

core.monitor.Monitor with its common epoch in the numba kernel (fast/monitor_kernel.py); every
other epoch, and every other configuration, is the core's own code.

Covered configurations: method advanced or modified (the SPRT detectors), compensation
modified or none. Not covered (the core runs every epoch): glt, px4, nikiforov,
compensation "compensated" (its KF runs each epoch). Not covered epochs in any
configuration: calibration, NO_FDI, an epoch with an active sensor missing or invalid,
and an alarm's decision (the kernel runs its body, the core decides); the calibration's
warm-up (before the first noise estimate) and its end (noise estimate, design); a
calibration KF with a bias random walk (kf_bias_walk > 0). Per-set constants are packed
once per configuration (``_pack``), rebuilt after a reconfiguration or whenever the core
rebound an array the kernel writes. A Monitor of other channels (accelerometers) is not
this class: a pipeline swaps in a FastMonitor for its gyro Monitor only
(fast/replay.use_fast), so such a Monitor keeps running the core; a field that a later
EpochResult gains takes its default here (``result_from_row``), so a field the gyro path
must fill needs its line there, or a ``not_covered`` reason.
"""
from __future__ import annotations

import numpy as np
from redundant_imu_fdi.core import monitor as core_monitor
from redundant_imu_fdi.core import variance as core_variance
from redundant_imu_fdi.core.kalman import TwoStageKalmanFilter
from redundant_imu_fdi.core.monitor import EpochResult, Mode, Monitor
from redundant_imu_fdi.core.sequential import ParitySPRT

from . import monitor_kernel as mk

_FAST_MODES = (Mode.MONITORING, Mode.DETECTION_ONLY)
_EMPTY2 = np.zeros((1, 1))
_EMPTYB = np.zeros((1, 1), dtype=bool)


def not_covered(config) -> str:
    """Why a MonitorConfig is outside the kernel ('' if covered)."""
    if config.detector.method not in ('advanced', 'modified'):
        return f'method {config.detector.method} (the kernel covers advanced and modified)'
    if config.compensation not in ('modified', 'none'):
        return f'compensation {config.compensation} (the kernel covers modified and none)'
    return ''


class FastMonitor(Monitor):
    """
    A Monitor whose covered epochs run compiled; the results are the core's (to rounding).

    While epochs run compiled, the kernel's buffers hold the state: the core's arrays are
    adopted as views of them (``_adopt``), its scalars are written back (``_to_core``)
    before any core code runs or any state is read (every public method and property
    that reads it is wrapped here).
    """

    def __init__(self, geometry, config, designer=None) -> None:
        self._pack: tuple | None = None
        self._owned = False  # the kernel's scalars are the live ones
        self._why = not_covered(config)
        super().__init__(geometry, config, designer)
        self._wk = np.empty(mk.work_size(self.m))
        self._width = mk.out_width(self.m)
        #: epochs that ran compiled / through the core (for the tests and the bench)
        self.fast_epochs = 0
        self.core_epochs = 0

    # ------------------------------------------------------------ the core's API
    def _to_core(self) -> None:
        """Write the kernel's scalars back into the core's objects (before core code runs)."""
        if self._owned:
            self._owned = False
            self._store_scalars()

    def _configure(self, idx, kf='transfer') -> None:
        self._to_core()
        self._pack = None
        super()._configure(idx, kf)

    def reset(self) -> None:
        self._to_core()
        self._pack = None
        super().reset()

    def _switch_design(self, b: float) -> None:
        """Put the exact B in place of the bound: a new detector, so a new pack."""
        self._to_core()
        self._pack = None
        super()._switch_design(b)

    def recalibrate(self) -> None:
        self._to_core()
        self._pack = None
        super().recalibrate()

    def notify_time_jump(self) -> None:
        self._to_core()
        super().notify_time_jump()

    def isolate(self, index, reason, stamp, onset=None):
        self._to_core()
        self._pack = None
        return super().isolate(index, reason, stamp, onset)

    def isolate_group(self, indices, reason, stamp, onset=None):
        self._to_core()
        self._pack = None
        return super().isolate_group(indices, reason, stamp, onset)

    def load_calibration(self, state: dict) -> None:
        self._to_core()
        self._pack = None
        super().load_calibration(state)
        self._pack = None

    def calibration_state(self) -> dict | None:
        self._to_core()
        return super().calibration_state()

    @property
    def epochs(self) -> int:
        self._to_core()
        return self.health.epochs

    @property
    def inconsistent(self) -> bool:
        self._to_core()
        return self._guard.latched

    @property
    def motion_coefficients(self) -> tuple[float, float]:
        self._to_core()
        return Monitor.motion_coefficients.fget(self)

    @property
    def sensitivity(self) -> float:
        self._to_core()
        return Monitor.sensitivity.fget(self)

    @property
    def health(self):
        self._to_core()
        return self._health

    @health.setter
    def health(self, value) -> None:
        self._health = value

    # ------------------------------------------------------------ packing
    def covered(self) -> bool:
        """Return the next complete epoch can run compiled."""
        if self._V is None or self._pinv is None:
            return False
        if self._mode is Mode.CALIBRATING:  # after the warm-up, with the paper's constant bias
            kf = self._kf
            return type(kf) is TwoStageKalmanFilter and kf._qb == 0.0
        return (
            not self._why
            and self._mode in _FAST_MODES
            and isinstance(self._det, ParitySPRT)
            and self._state is not None
            and (self.config.compensation == 'none' or hasattr(self._comp, 'X'))
        )

    def _build_pack(self) -> tuple:
        """Pack the per-set constants in the kernel's cursor order (monitor_epochs)."""
        cfg = self.config
        comp, motion, det = self._comp, self._motion, self._det
        idx = np.asarray(self._idx, dtype=np.int64)
        ma, m = idx.size, self.m
        devs = list(motion._dev.items())
        slot = {d: s for s, (d, _) in enumerate(devs)}
        ndev = len(devs)
        dmax = max((len(t[0]) for _, t in devs), default=1) or 1
        dev_of = np.array([slot[int(d)] for d in motion._dev_of], dtype=np.int64)
        dev_count = np.array([len(t[0]) for _, t in devs], dtype=np.int64)
        dev_dof = np.array([t[3] for _, t in devs], dtype=np.int64)
        dev_idx = np.zeros((ndev, dmax), dtype=np.int64)
        dev_inv = np.zeros((ndev, dmax, dmax))
        for s, (_, (didx, inv, _e0, _dof, _q)) in enumerate(devs):
            dev_idx[s, :len(didx)] = didx
            dev_inv[s, :len(didx), :len(didx)] = inv
        dev_e0 = np.array([t[2] for _, t in devs], float)
        dev_q = np.array([t[4] for _, t in devs], float)
        calibrating = self._mode is Mode.CALIBRATING
        modified = cfg.compensation == 'modified' and not calibrating
        sprt = isinstance(det, ParitySPRT) and not calibrating
        kf = self._kf
        ci = np.concatenate(
            [
                np.array(
                    [
                        ma,
                        m,
                        int(self._full),
                        0 if modified else 1,
                        int(cfg.motion_model),
                        int(cfg.calibration_covariance),
                        int(bool(comp.tracking)),
                        int(sprt and bool(det._control)),
                        int(cfg.isolate),
                        int(self._budget),
                        ndev,
                        dmax,
                        int(calibrating),
                    ],
                    dtype=np.int64,
                ),
                idx,
                dev_of,
                dev_count,
                dev_dof,
                dev_idx.ravel(),
            ]
        )
        bt = self._budget_terms
        header = np.array(
            [
                self._threshold,
                self._health.timeout,
                comp._gain,
                motion.dt,
                motion.release_time,
                motion.learn_time,
                motion._noise2,
                bt._mis,
                bt._sf,
                bt._bias,
                core_monitor.LEARN_GATE,
                core_variance.BUDGET_RATE**2,
                core_variance.BUDGET_ACCEL**2,
                core_variance.LEARNED_MARGIN,
                cfg.calibration_time,
                kf._a if calibrating else 0.0,
                kf._qx if calibrating else 0.0,
                motion._e0_all,
                motion._q_all,
                motion._dof_all,
                self.config.evidence_time * self.config.sample_rate if sprt else 0.0,
                self._settle_n,
            ],
            float,
        )
        W = getattr(comp, 'W', None) if cfg.calibration_covariance and not calibrating else None
        zeros = np.zeros(ma)
        cf = np.concatenate(
            [
                header,
                np.asarray(self._pinv, float).ravel(),
                np.asarray(self._cov, float).ravel(),
                np.asarray(self._noise2_act, float).ravel(),
                np.asarray(self._axes_act, float).ravel(),
                np.asarray(self._V, float).ravel(),
                (np.asarray(comp.X, float) if modified else np.zeros((ma, 3))).ravel(),
                np.asarray(comp._sp2, float).ravel(),
                np.asarray(comp._vii, float).ravel(),
                np.asarray(comp._v2, float).ravel(),
                (np.zeros((ma, 4, 4)) if W is None else np.asarray(W, float)).ravel(),
                np.asarray(motion._sp, float).ravel(),
                *(
                    (
                        np.asarray(det._gain, float).ravel(),
                        np.asarray(det._half, float).ravel(),
                        np.asarray(det._inv_sigma, float).ravel(),
                    )
                    if sprt
                    else (zeros, zeros, zeros)
                ),
                dev_e0,
                dev_q,
                dev_inv.ravel(),
                *(
                    (np.asarray(kf._u, float).ravel(), np.asarray(kf._r_y, float).ravel())
                    if calibrating
                    else ()
                ),
            ]
        )
        fb, ib, views = self._adopt(ma)
        cf, ci = np.ascontiguousarray(cf), np.ascontiguousarray(ci)
        # what every call passes: stable while the pack is (every rebinding path rebuilds it)
        args = (
            cf,
            ci,
            fb,
            ib,
            self._active,
            self._ring,
            self._guard._ring,
            self._guard._scale,
            self._wk,
        )
        if calibrating:  # scratch allocated by numpy (monitor_kernel.monitor_epochs says why)
            kfa = (
                kf.x_bar,
                kf.P_bar,
                kf.b_hat,
                kf.P_b,
                kf.blend,
                np.empty((kf.r, kf.n)),
                np.empty((kf.r, kf.n)),
                np.empty(kf.n),
            )
        else:
            kfa = _EMPTY_KF
        named = dict(zip(mk.PACK_ARGS, args))
        named.update(zip(mk.KF_ARGS, kfa))
        mk.check_shapes(named, mk.pack_shapes(m, ma, ndev, dmax, calibrating))
        return cf, ci, fb, ib, views, args, kfa

    def _adopt(self, ma: int) -> tuple:
        """State buffers in the kernel's order; the core's arrays become views of them."""
        m = self.m
        nf, ni = mk.state_sizes(m, ma)
        fb, ib = np.zeros(nf), np.zeros(ni, dtype=np.int64)
        h, comp, mo, st = self._health, self._comp, self._motion, self._state
        q = mk.SC_SIZE
        views = {}

        def take(buf, pos, n, src=None, shape=None):
            v = buf[pos:pos + n]
            if shape is not None:
                v = v.reshape(shape)
            if src is not None:
                v[...] = src
            return v, pos + n

        sprt = st is not None and isinstance(self._det, ParitySPRT)
        if sprt:
            st.llr, q = take(fb, q, ma, st.llr)
        else:  # calibrating: no detector yet, or one the kernel does not run
            q += ma
        if hasattr(comp, 'b') and np.size(comp.b) == ma:
            comp.b, q = take(fb, q, ma, comp.b)
        else:
            q += ma
        if comp.db.size == ma:
            comp.db, q = take(fb, q, ma, comp.db)
        else:
            q += ma
        mo._sff, q = take(fb, q, 4, mo._sff, (2, 2))
        mo._sfy, q = take(fb, q, 2, mo._sfy)
        views['coef'], q = take(fb, q, 2)
        views['prev_rate'], q = take(fb, q, 3)
        views['acc'], q = take(fb, q, 3)
        views['prev_fused'], q = take(fb, q, 3)
        views['scale'], q = take(fb, q, ma)
        h._last_valid, q = take(fb, q, m, h._last_valid)
        q = 0
        if sprt:
            st.last_reset, q = take(ib, q, ma, st.last_reset)
            st.k, q = take(ib, q, 1, st.k, ())
        else:
            q += ma + 1
        h.samples, q = take(ib, q, m, h.samples)
        h.invalid, q = take(ib, q, m, h.invalid)
        h.missing, q = take(ib, q, m, h.missing)
        h._consec, q = take(ib, q, m, h._consec)
        views['sc'] = fb[:mk.SC_SIZE]
        views['adopted'] = self._adopted()
        return fb, ib, views

    def _adopted(self) -> tuple:
        """Return the core's arrays that are views of the state buffers (identity, for _valid)."""
        st, comp, h, mo = self._state, self._comp, self._health, self._motion
        return (
            getattr(st, 'llr', None),
            getattr(st, 'last_reset', None),
            getattr(comp, 'b', None),
            comp.db,
            mo._sff,
            mo._sfy,
            h._last_valid,
            h.samples,
            h.invalid,
            h.missing,
            h._consec,
            self._kf,
        )

    def _valid(self, pack) -> bool:
        """After the core ran an epoch: the pack still describes the objects (nothing rebound)."""
        return all(a is b for a, b in zip(pack[4]['adopted'], self._adopted()))

    # ------------------------------------------------------------------ scalars
    def _load_scalars(self) -> None:
        v = self._pack[4]
        sc, h, mo, comp, g = v['sc'], self._health, self._motion, self._comp, self._guard
        sc[mk.SC_EPOCHS] = h.epochs
        sc[mk.SC_CONSEC_NZ] = h._consec_nonzero
        sc[mk.SC_RESTART] = h._restart_clocks
        sc[mk.SC_PREV_STAMP] = np.nan if h._prev_stamp is None else h._prev_stamp
        sc[mk.SC_K] = self._k
        sc[mk.SC_S2] = mo.s2
        sc[mk.SC_ENV] = mo._env
        sc[mk.SC_NLEARN] = mo._n
        sc[mk.SC_EXCESS] = mo.last_excess
        pr = mo._prev_rate
        sc[mk.SC_HAS_PREV_RATE] = pr is not None
        if pr is not None:
            v['prev_rate'][:] = pr
        v['acc'][:] = mo.acc
        sc[mk.SC_LATCHED] = g.latched
        sc[mk.SC_K0] = np.nan if g._k0 is None else g._k0
        pf = self._prev_fused
        sc[mk.SC_HAS_PREV_FUSED] = pf is not None
        if pf is not None:
            v['prev_fused'][:] = pf
        s = comp.scale_last
        sc[mk.SC_HAS_SCALE] = s is not None
        if s is not None:
            v['scale'][:] = s
        sc[mk.SC_COEF_CHANGED] = 0.0
        v['coef'][:] = mo.coef
        sc[mk.SC_CALIB_ELAPSED] = self._calib_elapsed

    def _store_scalars(self) -> None:
        v = self._pack[4]
        sc, h, mo, comp, g = v['sc'], self._health, self._motion, self._comp, self._guard
        h.epochs = int(sc[mk.SC_EPOCHS])
        h._consec_nonzero = bool(sc[mk.SC_CONSEC_NZ])
        h._restart_clocks = bool(sc[mk.SC_RESTART])
        ps = float(sc[mk.SC_PREV_STAMP])
        h._prev_stamp = None if ps != ps else ps
        self._k = int(sc[mk.SC_K])
        mo.s2 = float(sc[mk.SC_S2])
        mo._env = float(sc[mk.SC_ENV])
        mo._n = int(sc[mk.SC_NLEARN])
        mo.last_excess = float(sc[mk.SC_EXCESS])
        if sc[mk.SC_HAS_PREV_RATE]:
            mo._prev_rate = v['prev_rate'].copy()
            mo.acc = v['acc'].copy()
        g.latched = bool(sc[mk.SC_LATCHED])
        k0 = sc[mk.SC_K0]
        g._k0 = None if k0 != k0 else int(k0)
        if sc[mk.SC_HAS_PREV_FUSED]:
            self._prev_fused = v['prev_fused'].copy()
        if sc[mk.SC_HAS_SCALE]:
            comp.scale_last = v['scale'].copy()
        if sc[mk.SC_COEF_CHANGED]:
            mo.coef = v['coef'].copy()
        self._calib_elapsed = float(sc[mk.SC_CALIB_ELAPSED])

    # ------------------------------------------------------------------ epochs
    def run_kernel(
        self,
        stamps: np.ndarray,
        rates: np.ndarray,
        invalid: np.ndarray | None,
        offsets: np.ndarray | None,
        has_off: np.ndarray,
        out: np.ndarray,
    ) -> tuple[int, int]:
        """
        Run the covered epochs of the (n,) stamps / (n, m) rates from the first.

        Into ``out`` (n, out_width) rows; (i, status) as monitor_kernel.monitor_epochs. The
        caller checked :meth:`covered`; after ALARM or FALLBACK the core's objects are current.
        """
        pack = self._pack
        if pack is None:
            self._to_core()
            pack = self._pack = self._build_pack()
        if not self._owned:
            self._load_scalars()
            self._owned = True
            self._just_calibrated = False
        args, kfa = pack[5], pack[6]
        if kfa is not _EMPTY_KF:
            ma = self._idx.size
            cal = np.empty((stamps.shape[0], ma + 3))
        else:
            cal = _EMPTY_CAL
        mk.check_epoch_inputs(self.m, self._idx.size, stamps, rates, invalid, offsets, has_off,
                              out, None if cal is _EMPTY_CAL else cal)
        i, status = mk.monitor_epochs(
            stamps, rates, _EMPTYB if invalid is None else invalid, invalid is not None,
            _EMPTY2 if offsets is None else offsets, has_off, *args, out, *kfa, cal)
        if cal is not _EMPTY_CAL:  # Monitor._calibration_epoch keeps (p, w) for the noise estimate
            done = i + (1 if status == mk.CALIBRATED else 0)
            room = max(0, core_monitor.CALIBRATION_KEPT - len(self._calib_p))
            rows = cal[:min(done, room)]
            self._calib_p.extend(rows[:, :ma])
            self._calib_w.extend(rows[:, ma:])
        if status != mk.DONE:
            self._to_core()
            if status == mk.CALIBRATED:
                self._finish_calibration()
                self._pack = None
        return i, status

    def decide_alarm(self, stamp: float) -> list:
        """Return the core's decision on the epoch the kernel stopped at with ALARM."""
        stat = self._det.statistic(self._state)
        events = self._decide(
            self._det, self._state, stat, self._threshold, self._idx, self._k - 1, float(stamp)
        )
        if self._pack is not None and not self._valid(self._pack):  # the core rebound an array
            self._pack = None
        return events

    def update(self, stamp, rates, invalid=None, offsets=None) -> EpochResult:
        if self._pending is not None:
            self._poll_design()
        pack = self._pack
        if pack is not None and self._owned and offsets is None and pack[6] is _EMPTY_KF:
            # the per-sample path's common epoch (monitor_one: 1-D, C-ordered float / bool rows)
            rates = np.ascontiguousarray(rates, dtype=float)
            flags = _NO_FLAGS if invalid is None else np.ascontiguousarray(invalid, dtype=bool)
            m = self.m
            if rates.shape == (m,) and (invalid is None or flags.shape == (m,)):
                # one short kernel call (monitor_one): each step costs here, every epoch
                mode, stamp, row = self._mode, float(stamp), np.empty(self._width)
                status = mk.monitor_one(stamp, rates, flags, invalid is not None, *pack[5], row)
                threshold = self._threshold  # the epoch's, before an isolation redesigns it
                events = ()
                if status != mk.DONE:  # ALARM or FALLBACK (not calibrating: never CALIBRATED)
                    self._to_core()
                    if status == mk.FALLBACK:
                        return self._core_epoch(stamp, rates, invalid, None)
                    events = tuple(self.decide_alarm(stamp))
                self.fast_epochs += 1
                return self.result_from_row(row, stamp, mode, threshold, np.isfinite(rates),
                                            events)
        if pack is None and not self.covered():  # a pack exists only while covered
            self._to_core()
            self.core_epochs += 1
            return super().update(stamp, rates, invalid, offsets)
        rates = np.asarray(rates, dtype=float)
        stamp = float(stamp)
        mode = self._mode
        out = np.empty((1, self._width))
        i, status = self.run_kernel(
            np.array([stamp]), rates.reshape(1, -1),
            None if invalid is None else np.asarray(invalid, dtype=bool).reshape(1, -1),
            None if offsets is None else np.asarray(offsets, dtype=float).reshape(1, -1),
            _HAS_OFF[offsets is not None], out)
        if status == mk.FALLBACK:
            return self._core_epoch(stamp, rates, invalid, offsets)
        self.fast_epochs += 1
        events = ()
        threshold = self._threshold  # after a calibration ended: the one designed for it
        if status == mk.ALARM:
            events = tuple(self.decide_alarm(stamp))
        return self.result_from_row(out[0], stamp, mode, threshold, np.isfinite(rates), events,
                                    status == mk.CALIBRATED)

    def _core_epoch(self, stamp, rates, invalid, offsets) -> EpochResult:
        """Run the epoch the kernel left untouched through the core."""
        self.core_epochs += 1
        r = super().update(stamp, rates, invalid, offsets)
        if self._pack is not None and not self._valid(self._pack):  # the core rebound an array
            self._pack = None
        return r

    def result_from_row(
        self,
        row: np.ndarray,
        stamp: float,
        mode: Mode,
        threshold: float,
        present: np.ndarray,
        events: tuple,
        calibrated: bool = False,
    ) -> EpochResult:
        """
        Build the EpochResult of a kernel output row (its arrays are views of ``row``).

        Built as the dataclass would be, without its __init__; the fields not set here (accel)
        read their defaults, the dataclass's class attributes.
        """
        m = self.m
        b = 12
        r = _new_result(EpochResult)
        r.__dict__.update(
            stamp=stamp,
            mode=mode,
            processed=True,
            fused_rate=row[0:3],
            fused_covariance=row[3:12].reshape(3, 3),
            parity=row[b:b + m],
            modified_parity=row[b + m:b + 2 * m],
            controlled_parity=row[b + 2 * m:b + 3 * m],
            llr=row[b + 3 * m:b + 4 * m],
            threshold=threshold,
            active=self._active.copy(),
            present=present,
            events=events,
            motion_std=float(row[b + 4 * m]),
            calibrated=calibrated,
        )
        return r


_HAS_OFF = (np.zeros(1, dtype=bool), np.ones(1, dtype=bool))
_NO_FLAGS = np.zeros(1, dtype=bool)  # monitor_one's invalid without flags (not read)
_EMPTY_CAL = np.zeros((0, 4))
_EMPTY_KF = (
    np.zeros(3),
    np.zeros((3, 3)),
    np.zeros(1),
    np.zeros((1, 1)),
    np.zeros((3, 1)),
    np.zeros((1, 3)),
    np.zeros((1, 3)),
    np.zeros(3),
)
_new_result = object.__new__
