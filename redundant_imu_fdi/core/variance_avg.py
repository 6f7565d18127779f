"""
Motion-aware variance, averaged and per group of parity components (``motion_average_time``).

The envelope of core/variance.py holds the peaks of a one-epoch estimate: with dof_D = 6 (four
co-aligned IMUs) that estimate is chi-square-noisy, and its envelope (instant attack, one second
of release) runs far above its mean (measured on a rough flight, Horizontal 16: the envelope's
mean 16.1 deg/s rms of model error, the unbiased one-epoch estimate's mean 6.2 deg/s). And one
s^2 serves every component, where the flights' deviations differ by axis (Horizontal 16: x
10.0, y 9.2, z 2.6 deg/s per sensor). The test then assumed a variance several times what
the healthy parity has (docs/results.md "The rough sessions").

This estimate keeps the single-fault robustness of the other (the device of the largest
normalised component is removed from the residual) and changes two things:

- per group g of parity components that V does not couple (|V_ij| = 0 between groups; co-aligned
  IMUs: one group per axis; a skewed set: one group, the whole parity), the one-epoch
  unbiased excess u_g = (E_g - E0_Dg) / dof_Dg, E_g = |p_g|^2 - p_Dg^T V_DgDg^+ p_Dg (exact: V is
  block-diagonal over the groups, so the residuals add up to the whole one);
- s_g^2 = max(a_g, learned_g), a_g the exponential mean of min(u_g, cap) over
  ``average_time`` (clipped at 0), learned_g = c_w,g^2 |w|^2 + c_a,g^2 |w_dot|^2 (the rate
  and the angular acceleration predict a manoeuvre at once), the cap the error budget or 10x
  the learned model as in core/variance.py.

Calibration (fault free): the whole parity of each group, as there. At the end of calibration
a_g carries on: a calibration in flight hands over its level, which falls to what monitoring
shows (the sensitivity starts low and rises; never high). Not in the compiled Monitor.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import Geometry
from .variance import LEARNED_MARGIN, MotionVariance, nnls2


def coupled_groups(v: np.ndarray, tol: float = 1e-9) -> list[np.ndarray]:
    """Return the groups of components V does not couple (components of the graph |V_ij| > tol)."""
    m = v.shape[0]
    label = np.full(m, -1)
    groups = []
    for start in range(m):
        if label[start] >= 0:
            continue
        label[start] = len(groups)
        stack, members = [start], []
        while stack:
            i = stack.pop()
            members.append(i)
            for j in np.flatnonzero(np.abs(v[i]) > tol):
                if label[j] < 0:
                    label[j] = label[start]
                    stack.append(j)
        groups.append(np.array(sorted(members)))
    return groups


class AveragedMotionVariance(MotionVariance):
    """s_g^2(t) of the module docstring; ``components`` holds it per parity component."""

    #: its groups remove a device's part of each group, whatever the number of devices
    channel_units = False

    def __init__(self, dt: float, average_time: float, **kw) -> None:
        super().__init__(dt, **kw)
        if not (math.isfinite(average_time) and average_time > 0):
            raise ValueError(f'average_time: must be finite and > 0, got {average_time}')
        self.average_time = float(average_time)
        self._groups: list[tuple] = []
        self._avg = np.zeros(0)
        self.coef = np.zeros((0, 2))
        self._sff = np.zeros((0, 2, 2))
        self._sfy = np.zeros((0, 2))
        self.components: np.ndarray | None = None

    def plan(self, geometry: Geometry, noise_std: np.ndarray, devices: np.ndarray) -> tuple:
        """
        Return the base plan, then the groups.

        Per group: (its components, per device (idx, V^+, E0, dof), E0, dof).
        """
        base = super().plan(geometry, noise_std, devices)
        v = geometry.projector
        vrv = (v * np.asarray(noise_std, float) ** 2) @ v
        dev_of = np.asarray(devices)
        groups = []
        for comp in coupled_groups(v):
            total = float(np.trace(vrv[np.ix_(comp, comp)]))
            rank_g = int(np.linalg.matrix_rank(v[np.ix_(comp, comp)], tol=1e-9))
            dev = {}
            for d in np.unique(dev_of):
                idx = comp[dev_of[comp] == d]
                if idx.size == 0:
                    dev[int(d)] = (idx, np.zeros((0, 0)), total, rank_g)
                    continue
                vdd = v[np.ix_(idx, idx)]
                inv = np.linalg.pinv(vdd, rcond=1e-9)
                rank = int(np.linalg.matrix_rank(vdd, tol=1e-9))
                e0 = total - float(np.trace(inv @ vrv[np.ix_(idx, idx)]))
                dev[int(d)] = (idx, inv, e0, rank_g - rank)
            groups.append((comp, dev, total, rank_g))
        return (*base, groups)

    def apply(self, plan: tuple) -> None:
        """Take a plan; the groups' state stays where their number does, else the largest's."""
        super().apply(plan[:-1])
        self._groups = plan[-1]
        n = len(self._groups)
        if self._avg.size != n:
            def spread(a: np.ndarray, shape: tuple) -> np.ndarray:
                return (np.broadcast_to(a.max(axis=0), shape).copy() if a.shape[0]
                        else np.zeros(shape))
            self._avg = np.full(n, self._avg.max() if self._avg.size else 0.0)
            self.coef = spread(self.coef, (n, 2))
            self._sff = spread(self._sff, (n, 2, 2))
            self._sfy = spread(self._sfy, (n, 2))
        self.components = None

    def reset_envelope(self) -> None:
        super().reset_envelope()
        self._avg[:] = 0.0
        self.components = None

    def update(self, parity: np.ndarray, rate: np.ndarray, dt: float, fault_free: bool,
               learn: bool) -> float:
        """s_g^2 per group (``components`` per component); returns the largest."""
        w2, acc2, prev = self._features(rate, dt)
        budget = self._budget2[0] * w2 + self._budget2[1] * acc2
        dev = None if fault_free else int(self._dev_of[np.argmax(np.abs(parity) / self._sp)])
        gain = min(1.0, dt / self.average_time) if dt > 0 else 0.0
        out = np.empty(self._m)
        for g, (comp, devs, total, rank_g) in enumerate(self._groups):
            pg = parity[comp]
            resid = float(pg @ pg)
            if fault_free:
                e0, dof = total, rank_g
            else:
                idx, inv, e0, dof = devs[dev]
                if idx.size:
                    pd = parity[idx]
                    resid -= float(pd @ inv @ pd)
            model = float(self.coef[g] @ (w2, acc2))
            if dof > 0:
                u = (resid - e0) / dof
                if learn and prev is not None and budget > self._noise2:
                    self._learn_group(g, w2, acc2, u)
                cap = max(budget, LEARNED_MARGIN * model)
                self._avg[g] += gain * (min(u, cap) - self._avg[g])
            out[comp] = max(self._avg[g], model, 0.0)
        self.components = out
        self.s2 = float(out.max()) if out.size else 0.0
        return self.s2

    def _features(self, rate: np.ndarray, dt: float) -> tuple[float, float, np.ndarray | None]:
        """(|w|^2 or its departure's, |w_dot|^2, the last rate), as in MotionVariance.update."""
        prev = self._prev_rate
        self._prev_rate = rate
        if prev is None or dt <= 0:
            self.acc, acc2 = self._zero3, 0.0
        else:
            self.acc = (rate - prev) / dt
            acc2 = float(self.acc @ self.acc)
        if self.reference_time > 0:
            ref = rate if self._ref is None else (
                self._ref + (rate - self._ref) * min(1.0, dt / self.reference_time)
                if dt > 0 else self._ref)
            self._ref = ref
            u = rate - ref
            return float(u @ u), acc2, prev
        return float(rate @ rate), acc2, prev

    def _learn_group(self, g: int, w2: float, acc2: float, y: float) -> None:
        """MotionVariance._learn for group g."""
        lam = math.exp(-self.dt / self.learn_time)
        f = np.array([w2, acc2])
        self._sff[g] = lam * self._sff[g] + np.outer(f, f)
        self._sfy[g] = lam * self._sfy[g] + f * y
        self._n += 1
        if self._n % 64 == 0:
            self.coef[g] = nnls2(self._sff[g], self._sfy[g])

    def state(self) -> dict[str, list[float]]:
        """Return the learned model of the group of the largest c_w (the stored form: one)."""
        g = int(np.argmax(self.coef[:, 0])) if self.coef.shape[0] else None
        if g is None:
            return {'coef': [0.0, 0.0], 'sff': [0.0] * 4, 'sfy': [0.0, 0.0]}
        return {'coef': self.coef[g].tolist(), 'sff': self._sff[g].ravel().tolist(),
                'sfy': self._sfy[g].tolist()}

    def load(self, state: dict) -> None:
        """One stored model for every group."""
        n = max(len(self._groups), 1)
        self.coef = np.tile(np.asarray(state['coef'], float).reshape(1, 2), (n, 1))
        self._sff = np.tile(np.asarray(state['sff'], float).reshape(1, 2, 2), (n, 1, 1))
        self._sfy = np.tile(np.asarray(state['sfy'], float).reshape(1, 2), (n, 1))
