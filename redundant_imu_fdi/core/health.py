"""
Sensor health.

timeouts, invalid data and counters (in the manner of PX4's DataValidator: one class, one check per
failure). Decisions are in the Monitor's module docstring.
"""
from __future__ import annotations

import math

import numpy as np

from .events import Reason
from .monitor_state import MonitorState


class SensorHealth:
    """
    Per-sensor counters (``samples``, ``invalid``, ``missing``) and the two failure checks.

    :meth:`update` reports an active sensor as failing with reason timeout (no valid sample for
    ``timeout`` s of stamp time) or invalid_data (``max_invalid`` invalid samples in a row); no
    flag is kept here: the Monitor isolates the sensor.
    """

    def __init__(self, m: int, timeout: float, max_invalid: int) -> None:
        self.m = m
        self.timeout = float(timeout)
        self.max_invalid = int(max_invalid)
        self.samples = np.zeros(m, dtype=np.int64)
        self.invalid = np.zeros(m, dtype=np.int64)
        self.missing = np.zeros(m, dtype=np.int64)
        self.epochs = 0
        self.restart()

    def restart(self) -> None:
        """Clocks and consecutive counts start again (reset, time jump); counters are kept."""
        self._consec = np.zeros(self.m, dtype=np.int64)
        self._consec_nonzero = False
        self._last_valid = np.zeros(self.m)
        self._restart_clocks = True
        self._prev_stamp: float | None = None

    def notify_time_jump(self) -> None:
        self._restart_clocks = True
        self._prev_stamp = None

    def update(self, stamp: float, valid: np.ndarray, all_valid: bool, invalid: np.ndarray | None,
               active: np.ndarray) -> tuple[float, list[tuple[int, Reason]]]:
        """
        Count this epoch.

        Returns the stamp step dt (0 after a restart or a gap longer than the timeout) and the
        active sensors that fail now, with their reason.
        """
        self.epochs += 1
        if all_valid:  # the common epoch: no counter but samples moves, no clock can expire
            self.samples += 1
            if self._consec_nonzero:
                self._consec[:] = 0
                self._consec_nonzero = False
        else:
            if invalid is None:
                inv = ~valid
            else:
                inv = invalid & ~valid
                self.missing += ~valid & ~inv
            self.samples += valid
            self.invalid += inv
            self._consec[inv] += 1
            self._consec[valid] = 0
            self._consec_nonzero = True
        prev = self._prev_stamp
        dt = 0.0 if prev is None else stamp - prev
        if self._restart_clocks or dt < 0 or dt > self.timeout:
            # no epoch at all for a while means the whole input stopped: not one sensor's fault
            self._last_valid[:] = stamp
            self._restart_clocks = False
            dt = 0.0
        self._prev_stamp = stamp
        if all_valid:
            self._last_valid.fill(stamp)
            return dt, []
        self._last_valid[valid] = stamp
        timed_out = active & (stamp - self._last_valid > self.timeout)
        bad = active & (self._consec >= self.max_invalid)
        failing = [(int(i), Reason.TIMEOUT if timed_out[i] else Reason.INVALID_DATA)
                   for i in np.flatnonzero(timed_out | bad)]
        return dt, failing

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState) -> None:
        st.put('health.timeout', self.timeout)

    def export_state(self, st: MonitorState) -> None:
        """Counters and clocks into ``st``; the arrays become its views."""
        st.put('health.epochs', self.epochs)
        st.put('health.consec_nonzero', self._consec_nonzero)
        st.put('health.restart_clocks', self._restart_clocks)
        st.put('health.prev_stamp', math.nan if self._prev_stamp is None else self._prev_stamp)
        self._last_valid = st.share('health.last_valid', self._last_valid)
        self.samples = st.share('health.samples', self.samples)
        self.invalid = st.share('health.invalid', self.invalid)
        self.missing = st.share('health.missing', self.missing)
        self._consec = st.share('health.consec', self._consec)

    def import_state(self, st: MonitorState) -> None:
        self.epochs = int(st.get('health.epochs'))
        self._consec_nonzero = bool(st.get('health.consec_nonzero'))
        self._restart_clocks = bool(st.get('health.restart_clocks'))
        ps = st.get('health.prev_stamp')
        self._prev_stamp = None if ps != ps else ps
        self._last_valid = st.take('health.last_valid', self._last_valid)
        self.samples = st.take('health.samples', self.samples)
        self.invalid = st.take('health.invalid', self.invalid)
        self.missing = st.take('health.missing', self.missing)
        self._consec = st.take('health.consec', self._consec)
