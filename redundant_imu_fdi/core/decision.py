"""
The decision: cascade guard over the detector's alarms.

A single fault, even of a whole device (IMU), puts the parity in the span of that
device's columns of V. When more is inconsistent than one fault explains, isolating the
largest statistic is a guess that can take healthy sensors down one after another (the
real-array cascade: 14 healthy channels in 0.2 s). The guard turns such an alarm into one
"inconsistent" event (nothing isolated, latched until the statistics clear):

1. statistics at/over B on channels of two or more devices at once;
2. an alarm on another device within ``window`` s of an isolation ("still inconsistent
   after an isolation"), unless rule 3 can judge it (a quiet window) and finds it one
   device's fault: a second fault 100 ms after the first is then isolated, not held back
   until reset (rule 2 guards where the parity carries systematic errors);
3. the mean parity since the alarm's onset (each epoch under one scale, the mean of the
   test's), x_bar over n epochs, is not explained by
   the alarmed sensor's device D: with r = |x_bar|^2 - x_D^T V_DD^+ x_D, the residual
   n r dof / E0_D ~ chi2(dof) without a second fault; inconsistent when it exceeds the
   1e-4 quantile *and* r is over a fifth of |x_bar|^2 (two equal faults leave half; a
   large single fault leaves a small relative residual even where the scale differs
   slightly between components). Only over a quiet window (mean test scale >=
   QUIET_SCALE; a fault moves the LS rate and with it the motion budget, so a double
   fault at rest is seen at ~0.86):
   in motion, or with the misalignment unlearned, the parity carries systematic errors
   that do not average down over n epochs (a single ramp in motion read 32 % residual),
   and rules 1 and 2 remain.
A single real fault passes all three at the epoch of its alarm: no added delay.
"""
from __future__ import annotations

import math

import numpy as np

from . import chi_square
from .geometry import Geometry
from .monitor_state import MonitorState

RING = 1 << 12  # epochs of test parity kept for the consistency check
P_INCONSISTENT = 1e-4
RESIDUAL_FRACTION = 0.2
#: the latch releases when every statistic is below this fraction of B (one of the clipped
#: statistic's values at rates that are multiples of 5 Hz: rounding may move the release by one
#: epoch, when every statistic is at it or under it anyway)
RELEASE_FRACTION = 0.1
#: rule 3 needs the test at (nearly) full sensitivity over its window
QUIET_SCALE = 0.75


class CascadeGuard:
    """The three rules of the module docstring for the active set."""

    def __init__(self, window: float) -> None:
        self.window = float(window)
        self.latched = False
        self._last_iso_stamp = -math.inf
        self._last_iso_device = -1

    def configure(self, geometry: Geometry, noise_std: np.ndarray, devices: np.ndarray) -> None:
        self.apply(self.plan(geometry, noise_std, devices))

    @staticmethod
    def plan(geometry: Geometry, noise_std: np.ndarray, devices: np.ndarray) -> tuple:
        """
        Return the active set's per-device projections (no state: built off the data path).

        Per device D: (its channels, V_DD^+, E0_D, dof_D, the chi2 critical value).
        """
        v = geometry.projector
        m = geometry.m
        vrv = (v * np.asarray(noise_std, float) ** 2) @ v
        total = float(np.trace(vrv))
        devices = np.asarray(devices)
        sub: dict[int, tuple[np.ndarray, np.ndarray, float, int, float]] = {}
        for d in np.unique(devices):
            idx = np.flatnonzero(devices == d)
            vdd = v[np.ix_(idx, idx)]
            inv = np.linalg.pinv(vdd, rcond=1e-9)
            dof = (m - 3) - int(np.linalg.matrix_rank(vdd, tol=1e-9))
            e0 = total - float(np.trace(inv @ vrv[np.ix_(idx, idx)]))
            crit = chi_square.isf(P_INCONSISTENT, dof) if dof > 0 else math.inf
            sub[int(d)] = (idx, inv, e0, dof, crit)
        return m, devices, sub

    def apply(self, plan: tuple) -> None:
        """Take a :meth:`plan` for the active set: empty rings, the latch as it was."""
        m, self._devices, self._sub = plan
        self._ring = np.zeros((RING, m))
        self._scale = np.ones(RING)
        self._k0: int | None = None

    def record(self, k: int, x: np.ndarray, scale: float = 1.0) -> None:
        if self._k0 is None:
            self._k0 = k
        self._ring[k % RING] = x
        self._scale[k % RING] = scale

    def isolated(self, stamp: float, device: int) -> None:
        self._last_iso_stamp = stamp
        self._last_iso_device = device

    def check(self, j: int, stat: np.ndarray, threshold: float, onset_k: int, k: int,
              stamp: float, device_global: int, global_device_of_local: np.ndarray) -> str:
        """'' if the alarm on local sensor j may be acted on, else why it is inconsistent."""
        over = global_device_of_local[stat >= threshold]
        if np.unique(over).size > 1:
            return 'alarms on several devices at once'
        judged, why = self._one_device(j, onset_k, k)
        if why:
            return why
        if (not judged and stamp - self._last_iso_stamp <= self.window
                and device_global != self._last_iso_device):
            return (
                f'a second device alarmed {stamp - self._last_iso_stamp:.3f} s after an isolation'
            )
        return ''

    def _one_device(self, j: int, onset_k: int, k: int) -> tuple[bool, str]:
        """Rule 3: (whether it could judge, '' or why the parity is not one device's fault)."""
        idx, inv, e0, dof, crit = self._sub[int(self._devices[j])]
        if dof <= 0 or self._k0 is None:
            return False, ''
        first = max(onset_k, self._k0, k - RING + 1)
        n = k - first + 1
        if n < 1:
            return False, ''
        rows = np.arange(first, k + 1) % RING
        if float(self._scale[rows].mean()) < QUIET_SCALE:
            return False, ''
        xbar = self._ring[rows].mean(axis=0)
        total = float(xbar @ xbar)
        xd = xbar[idx]
        r = total - float(xd @ inv @ xd)
        if total > 0 and n * r * dof / e0 > crit and r > RESIDUAL_FRACTION * total:
            return True, (f"the parity since the onset is not one device's fault (residual "
                          f'{r / total:.0%} of it over {n} epochs)')
        return True, ''

    def release(self, stat: np.ndarray, threshold: float) -> bool:
        """Unlatch once every statistic is below RELEASE_FRACTION * B; True when it did."""
        if self.latched and (stat.size == 0 or float(stat.max()) < RELEASE_FRACTION * threshold):
            self.latched = False
            return True
        return False

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_state(self, st: MonitorState) -> None:
        """Copy the latch and first epoch into ``st``; pass the rings as they are."""
        st.put('guard.latched', self.latched)
        st.put('guard.k0', math.nan if self._k0 is None else self._k0)
        st.bind('guard.ring', self._ring)
        st.bind('guard.scale', self._scale)

    def import_state(self, st: MonitorState) -> None:
        self.latched = bool(st.get('guard.latched'))
        k0 = st.get('guard.k0')
        self._k0 = None if k0 != k0 else int(k0)
        self._ring = st.take('guard.ring', self._ring)
        self._scale = st.take('guard.scale', self._scale)
