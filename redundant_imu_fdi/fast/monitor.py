"""
FastMonitor.

core.monitor.Monitor with its common epoch in the numba kernel (fast/monitor_kernel.py); every
other epoch, and every other configuration, is the core's own code.

Covered configurations: method advanced or modified (the SPRT detectors), compensation modified
or none, the low-frequency test (``block_time`` > 0: its monitoring epochs, and those of its
re-measure window after an isolation or a calibration at rest, whose sums and block means are
kernel state; its block noise is measured where the calibration ends and where the window
ends (once per window: status WINDOW), in the core, and its alarms decided there; with
``block_window_trial`` the window's epochs run in the core), ``learn_lag``
(its regressor, the fused rate's slope, is kernel state; its KF steps in the core, as the
learning's steps do). Not covered
(the core runs every epoch): glt, px4, nikiforov, compensation "compensated" (its KF runs each
epoch). Not covered epochs in any configuration:
NO_FDI, an epoch with an active sensor missing or invalid, and an alarm's decision (the kernel
runs its body, the core decides); the calibration's warm-up (before the first noise estimate)
and its end (noise estimate, design); a calibration KF with a bias random walk (kf_bias_walk
> 0); after a calibration at rest, an epoch whose rate shows the misalignment it left unlearned
(the KF steps on it, core/compensator.py ``visible``) and the epochs after it until 0.5 s of
them showed nothing and none waits for its delayed KF step (``busy``); the pack is then built
anew (X and W changed). After a stored calibration with ``remeasure_noise``, the first
``calibration_time`` s of monitoring, while the noise is measured again (``noise_measuring``),
run in the core; at their end the set is configured for that noise and the pack built anew.
The kernel runs on one MonitorState (core/monitor_state.py: the one table of what it shares
with the core), built once per configuration (``_pack``) in the kernel's layout and checked
against the spec; at each hand-over the core exports its state into it and imports it back.
The accelerometers' Monitor is this class too (fast/swap.use_fast swaps both): its per-epoch
extra variance (``variance``, the lever-arm compensation) is a kernel input, into the test's
variance and, while calibrating, the KF's R; its motion reference (the fused value's running
mean, ``motion_reference_time``) is kernel state; an epoch held
(``testable=False``: no fused gyro rate) runs the core; its low-frequency test's window after
the gyros' calibration at rest starts between epochs (the pipeline: ``hold_block_for_motion``,
``start_block_window`` drop the pack) and runs compiled as the gyros' does. A field that a later
EpochResult gains takes its default here (``result_from_row``), so a field the Monitors must
fill needs its line there, or a ``not_covered`` reason.
"""
from __future__ import annotations

import copy

import numpy as np
from redundant_imu_fdi.core import decision
from redundant_imu_fdi.core.kalman import TwoStageKalmanFilter
from redundant_imu_fdi.core.monitor import EpochResult, Mode, Monitor, STAMP_RING
from redundant_imu_fdi.core.monitor_state import Dims, MonitorState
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
    if getattr(config, 'lag_model', False):
        return 'lag_model (the lag term, core/lag.py, runs in the core Monitor)'
    if getattr(config, 'motion_average_time', 0.0) > 0:
        return ('motion_average_time (the averaged per-group motion variance, '
                'core/variance_avg.py, runs in the core Monitor, calibration included)')
    return ''


class FastMonitor(Monitor):
    """
    A Monitor whose covered epochs run compiled; the results are the core's (to rounding).

    While epochs run compiled, the pack's MonitorState (core/monitor_state.py) holds the
    state: the core exported it there (``Monitor.export_state``: its arrays are the state's
    views), and imports it back (``Monitor.import_state``, in ``_to_core``) before any core
    code runs or any state is read (every public method and property that reads it is
    wrapped here). Nothing here reads or writes a core object's attributes.
    """

    def __init__(self, geometry, config, designer=None) -> None:
        self._pack: tuple | None = None
        self._ready_state: MonitorState | None = None
        self._owned = False  # the kernel's scalars are the live ones
        self._revision = -1  # the compensator's revision the pack's constants are of
        self._why = not_covered(config)
        super().__init__(geometry, config, designer)
        self._wk = np.empty(mk.work_size(self.m))
        self._width = mk.out_width(self.m)
        #: epochs that ran compiled / through the core (for the tests and the bench)
        self.fast_epochs = 0
        self.core_epochs = 0

    def __deepcopy__(self, memo: dict) -> FastMonitor:
        """
        Return an independent FastMonitor in this one's state (copy.deepcopy), the designer shared.

        The kernel's scalars go back to the core's objects first, and the copy builds a pack of
        its own at its first compiled epoch: the pack's arguments are views of its MonitorState,
        which copying them array by array would turn into arrays of their own. The designer (a
        lock, a thread pool) is a service the copies share, not state.
        """
        self._to_core()
        memo[id(self.designer)] = self.designer
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        for name, value in self.__dict__.items():
            new.__dict__[name] = None if name == '_pack' else copy.deepcopy(value, memo)
        return new

    # ------------------------------------------------------------ the core's API
    def _to_core(self) -> None:
        """Write the kernel's scalars back into the core's objects (before core code runs)."""
        if self._owned:
            self._owned = False
            self._store()

    def _configure(self, idx, kf='transfer') -> None:
        self._to_core()
        self._pack = None
        super()._configure(idx, kf)
        prep = self._adopted
        self._ready_state = None if prep is None else prep.ahead

    def _prepare_set(self, parent, idx, g, noise_in, noise, kf):
        """Build the core's prepared set and its pack's state buffers (outside any epoch)."""
        prep = yield from super()._prepare_set(parent, idx, g, noise_in, noise, kf)
        yield None
        devices = prep.motion[3]
        dims = Dims(m=self.m, ma=int(idx.size), ndev=len(devices),
                    dmax=max((len(t[0]) for t in devices.values()), default=1) or 1,
                    calibrating=False, stamp_ring=STAMP_RING, guard_ring=decision.RING,
                    slope_ring=self.slope_ring, window=self.block_window_rows)
        prep.ahead = MonitorState(dims, mk.LAYOUT)
        return prep

    def _configure_block(self, idx, g) -> None:
        """Drop the pack: the block test's constants change (its window's end too)."""
        self._pack = None
        super()._configure_block(idx, g)

    def hold_block_for_motion(self) -> None:
        """Drop the pack: the block test stops running (its constants change)."""
        self._to_core()
        self._pack = None
        super().hold_block_for_motion()

    def start_block_window(self) -> None:
        """Drop the pack: the window's sums become the kernel's (its constants change)."""
        self._to_core()
        self._pack = None
        super().start_block_window()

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
        return Monitor.inconsistent.fget(self)

    @property
    def motion_coefficients(self) -> tuple[float, float]:
        self._to_core()
        return Monitor.motion_coefficients.fget(self)

    @property
    def sensitivity(self) -> float:
        self._to_core()
        return Monitor.sensitivity.fget(self)

    @property
    def block_statistic(self):
        self._to_core()
        return Monitor.block_statistic.fget(self)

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
        if (not self.parity_ready or getattr(self.config, 'lag_model', False)
                or getattr(self.config, 'motion_average_time', 0.0) > 0):
            return False  # the lag term and the averaged variance run in the core, calibration too
        mode = self.mode
        if mode is Mode.CALIBRATING:  # after the warm-up, with the paper's constant bias
            kf = self.kalman
            return type(kf) is TwoStageKalmanFilter and kf.config.bias_walk == 0.0
        return (
            not self._why
            and mode in _FAST_MODES
            and isinstance(self.detector, ParitySPRT)
            and (self.config.compensation == 'none' or hasattr(self.compensator, 'X'))
            # the KF learning what a calibration at rest did not see, while the rate shows
            # it (core/compensator.py ``visible``, ``busy``), runs in the core
            and not self.compensator.busy
            # the noise measured again after a stored calibration (``remeasure_noise``: its
            # first calibration_time s of monitoring) runs in the core
            and not self.noise_measuring
            # the re-measure window with its trial (``block_window_trial``: each block weighed
            # on the spread of the window's blocks before it, and the window may run past its
            # length while a run is under way) runs in the core; without it, compiled
            and not (self.block_measuring and getattr(self.config, 'block_window_trial', False))
        )

    @property
    def state(self) -> MonitorState | None:
        """Return the state the kernel runs on (None until a covered epoch packs it)."""
        return None if self._pack is None else self._pack[0]

    def _build_pack(self) -> tuple:
        """
        Build the configuration's state (constants, then the state), checked against the spec.

        Laid out in the kernel's order (monitor_kernel.LAYOUT), every field checked by name,
        dtype and shape (MonitorState.check), the buffers' sizes against the kernel's cursors.
        """
        dims, ready = self.state_dims(), self._ready_state
        self._ready_state = None
        # the state built ahead for a set an isolation reached (Monitor._prepare_set), if it is
        # this configuration's
        st = ready if ready is not None and ready.dims == dims else MonitorState(dims, mk.LAYOUT)
        self.export_constants(st)
        self.export_state(st)
        st.check()
        d = st.dims
        if d.calibrating:  # scratch allocated by numpy (monitor_kernel.monitor_epochs says why)
            r, n = d.ma - 3, 3 * d.ma
            scratch = (np.empty((r, n)), np.empty((r, n)), np.empty(n))
        else:
            scratch = ()
        args, kfa = self._args(st, scratch)
        named = dict(zip(mk.PACK_ARGS, args))
        named.update(zip(mk.KF_ARGS, kfa))
        mk.check_shapes(named, _shapes(d))
        return st, args, kfa, scratch

    def _args(self, st: MonitorState, scratch: tuple) -> tuple[tuple, tuple]:
        """monitor_epochs' per-set arguments from the state (PACK_ARGS, KF_ARGS)."""
        args = tuple(getattr(st, n) if n in _BUFFERS else st.args[n] for n in mk.PACK_ARGS[:-1])
        args += (self._wk,)
        kfa = tuple(st.args[n] for n in mk.KF_ARGS[:5]) + scratch if scratch else _EMPTY_KF
        return args, kfa

    def _load(self) -> None:
        """Hand the state to the kernel: the core's current values into the pack's state."""
        st, _, _, scratch = pack = self._pack
        self.export_state(st)
        args, kfa = self._args(st, scratch)
        if any(a is not b for a, b in zip(args + kfa, pack[1] + pack[2])):  # an array rebound
            named = dict(zip(mk.PACK_ARGS, args))
            named.update(zip(mk.KF_ARGS, kfa))
            d = st.dims
            mk.check_shapes(named, _shapes(d))
            self._pack = (st, args, kfa, scratch)

    def _store(self) -> None:
        """Hand the state back to the core."""
        self.import_state(self._pack[0])

    # ------------------------------------------------------------------ epochs
    def run_kernel(
        self,
        stamps: np.ndarray,
        rates: np.ndarray,
        invalid: np.ndarray | None,
        offsets: np.ndarray | None,
        has_off: np.ndarray,
        out: np.ndarray,
        variance: np.ndarray | None = None,
        has_var: np.ndarray | None = None,
        one_row: bool = False,
    ) -> tuple[int, int]:
        """
        Run the covered epochs of the (n,) stamps / (n, m) rates from the first.

        Into ``out`` (n, out_width) rows; (i, status) as monitor_kernel.monitor_epochs, but
        never WINDOW / WINDOW_ALARM: an epoch that completes the re-measure window has the
        window ended here in the core (:meth:`_end_block_window`), then the epochs after it
        run on (the new pack), or (i, ALARM) if it alarmed, or (i + 1, FALLBACK) if the next
        is not :meth:`covered`. ``variance`` (n, m): each sample's extra variance, in the
        epochs ``has_var`` (n,) marks (Monitor.update's ``variance``). The caller checked
        :meth:`covered`; after ALARM or FALLBACK the core's objects are current. ``one_row``:
        the caller made one epoch's inputs as (1, m) C-ordered views of (m,) rows it checked
        (:meth:`update`) and ``out`` as (1, out_width): monitor_kernel.check_epoch_inputs,
        which would find nothing, is skipped (about a quarter of a calibration epoch's cost on
        the per-sample path).
        """
        n = stamps.shape[0]
        if has_var is None:
            has_var = np.zeros(n, dtype=bool)
        start = 0
        while True:
            i, status = self._run_from(start, stamps, rates, invalid, offsets, has_off, out,
                                       variance, has_var, one_row)
            if status not in (mk.WINDOW, mk.WINDOW_ALARM):
                return i, status
            self._end_block_window()  # the core's (_run_from handed the state back)
            if status == mk.WINDOW_ALARM:
                return i, mk.ALARM
            start = i + 1
            if start == n:
                return n, mk.DONE
            if not self.covered():
                return start, mk.FALLBACK

    def _run_from(self, start: int, stamps, rates, invalid, offsets, has_off, out, variance,
                  has_var, one_row: bool) -> tuple[int, int]:
        """monitor_epochs on the epochs from ``start`` (the pack built or loaded); i of all."""
        pack = self._pack
        if pack is not None and not self._owned and self._revision != self.compensator.revision:
            pack = self._pack = None  # the core's KF stepped since: X and W are new constants
        if pack is None:
            self._to_core()
            pack = self._pack = self._build_pack()
            self._revision = self.compensator.revision
        if not self._owned:
            self._load()
            self._owned = True
            pack = self._pack
        if start:
            stamps, rates, has_off, out, has_var = (a[start:] for a in (
                stamps, rates, has_off, out, has_var))
            invalid = None if invalid is None else invalid[start:]
            offsets = None if offsets is None else offsets[start:]
            variance = None if variance is None else variance[start:]
        args, kfa = pack[1], pack[2]
        ma = pack[0].dims.ma
        cal = _EMPTY_CAL if kfa is _EMPTY_KF else np.empty((stamps.shape[0], ma + 3))
        if variance is None:
            variance = _EMPTY2
        if not one_row:
            mk.check_epoch_inputs(self.m, ma, stamps, rates, invalid, offsets, has_off,
                                  out, None if cal is _EMPTY_CAL else cal, variance, has_var)
        i, status = mk.monitor_epochs(
            stamps, rates, _EMPTYB if invalid is None else invalid, invalid is not None,
            _EMPTY2 if offsets is None else offsets, has_off, variance, has_var, *args, out,
            *kfa, cal)
        if cal is not _EMPTY_CAL:  # the core keeps (p, w) for the noise estimate
            rows = cal[:i + (1 if status == mk.CALIBRATED else 0)]
            self.record_calibration(rows[:, :ma], rows[:, ma:])
        if status != mk.DONE:
            self._to_core()
            if status == mk.CALIBRATED:
                self.end_calibration()
                self._pack = None
        return start + i, status

    def decide_alarm(self, stamp: float) -> list:
        """Return the core's decision on the epoch the kernel stopped at with ALARM."""
        return self.decide(stamp)

    def update(self, stamp, rates, invalid=None, offsets=None, variance=None,
               testable=True) -> EpochResult:
        self.poll_design()
        if not testable:  # a held epoch (rare: no fused gyro rate): the core's
            self._to_core()
            return self._core_epoch(stamp, rates, invalid, offsets, variance, testable)
        pack = self._pack
        if pack is not None and self._owned and offsets is None and pack[2] is _EMPTY_KF:
            # the per-sample path's common epoch (monitor_one: 1-D, C-ordered float / bool rows)
            rates = np.ascontiguousarray(rates, dtype=float)
            flags = _NO_FLAGS if invalid is None else np.ascontiguousarray(invalid, dtype=bool)
            own = _NO_VAR if variance is None else np.ascontiguousarray(variance, dtype=float)
            m = self.m
            if rates.shape == (m,) and (invalid is None or flags.shape == (m,)) and (
                    variance is None or own.shape == (m,)):
                # one short kernel call (monitor_one): each step costs here, every epoch
                mode, stamp, row = self.mode, float(stamp), np.empty(self._width)
                status = mk.monitor_one(stamp, rates, flags, invalid is not None, own,
                                        variance is not None, *pack[1], row)
                threshold = self.threshold  # the epoch's, before an isolation redesigns it
                events = ()
                if status != mk.DONE:  # not calibrating: never CALIBRATED
                    self._to_core()
                    if status == mk.FALLBACK:
                        return self._core_epoch(stamp, rates, invalid, None, variance)
                    if status != mk.ALARM:  # WINDOW (_ALARM): the window ends, in the core
                        self._end_block_window()
                    if status != mk.WINDOW:
                        events = tuple(self.decide_alarm(stamp))
                self.fast_epochs += 1
                return self.result_from_row(row, stamp, mode, threshold, np.isfinite(rates),
                                            events)
        # a pack exists only while covered; with one, the core keeps the epochs it took over
        # while the compensator is busy learning (its ``busy``: no hand-over per epoch)
        if (pack is None or not self._owned) and not self.covered():
            self._to_core()
            self.core_epochs += 1
            return super().update(stamp, rates, invalid, offsets, variance)
        # C-ordered rows: a row of a Fortran-ordered array is strided (check_epoch_inputs)
        rows = [None if a is None else np.ascontiguousarray(a, dtype=t)
                for a, t in ((rates, float), (invalid, bool), (offsets, float), (variance, float))]
        rates = rows[0]
        stamp = float(stamp)
        mode = self.mode
        out = np.empty((1, self._width))
        # (m,) rows are the one epoch's whole input, checked here (run_kernel's one_row)
        m = self.m
        i, status = self.run_kernel(
            np.array([stamp]), *(None if a is None else a.reshape(1, -1) for a in rows[:3]),
            _HAS_OFF[offsets is not None], out,
            None if variance is None else rows[3].reshape(1, -1), _HAS_OFF[variance is not None],
            one_row=all(a is None or a.shape == (m,) for a in rows))
        if status == mk.FALLBACK:
            return self._core_epoch(stamp, rates, invalid, offsets, variance)
        self.fast_epochs += 1
        events = ()
        threshold = self.threshold  # after a calibration ended: the one designed for it
        if status == mk.ALARM:
            events = tuple(self.decide_alarm(stamp))
        return self.result_from_row(out[0], stamp, mode, threshold, np.isfinite(rates), events,
                                    status == mk.CALIBRATED)

    def _core_epoch(self, stamp, rates, invalid, offsets, variance=None,
                    testable=True) -> EpochResult:
        """Run the epoch the kernel left untouched through the core."""
        self.core_epochs += 1
        return super().update(stamp, rates, invalid, offsets, variance, testable)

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
            active=self.active,
            present=present,
            events=events,
            motion_std=float(row[b + 4 * m]),
            calibrated=calibrated,
        )
        return r


def _shapes(d: Dims) -> dict[str, tuple[int, ...]]:
    """Return the shapes monitor_epochs indexes for a state of ``d``."""
    return mk.pack_shapes(d.m, d.ma, d.ndev, d.dmax, d.calibrating, d.slope_ring, d.window)


_BUFFERS = ('cf', 'ci', 'fb', 'ib')
_HAS_OFF = (np.zeros(1, dtype=bool), np.ones(1, dtype=bool))
_NO_FLAGS = np.zeros(1, dtype=bool)  # monitor_one's invalid without flags (not read)
_NO_VAR = np.zeros(1)  # monitor_one's variance without one (not read)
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
