"""
Motion-aware variance of the parity: what white noise does not explain.

On a real array the sensors disagree more when the body turns fast or accelerates
(scale-factor nonlinearity, g-sensitivity, filter and sampling differences). The model
adds to each sensor an error of variance s^2(t), the same for all sensors (isotropic),
so the parity gains s^2(t) V (w is the fused value: a rate for gyros, a specific force
for accelerometers, whose first feature is then its departure from a slow mean,
``reference_time``: see docs/architecture.md):

    var p_i(t) = (V R V)_ii + v^T W_i v + V_ii s^2(t)          (docs/architecture.md)

s^2(t) = max(s_env^2(t), c_w^2 |w|^2 + c_a^2 |w_dot|^2), two estimates of one thing:

- Instantaneous, single-fault robust: remove from the parity the subspace of the device
  of the largest normalised component (a single fault, even of a whole IMU, lies in it),
  and what energy is left beyond the noise's is model error:
  E = |p|^2 - p_D^T V_DD^+ p_D, E[E | no model error] = E0_D,
  s_hat^2 = max(0, E - q E0_D) / dof_D, dof_D = m - 3 - rank V_DD, and q the 1 - 1e-4
  quantile of chi2(dof)/dof, so that noise alone almost never counts as motion (at 99 %
  one epoch in 100 did, and the envelope then held the sensitivity down for a second:
  the six tactical gyros lost 30 % of it in smooth motion). A
  fault cannot inflate it; s_env^2 is its envelope (instant attack, release with
  ``release_time``), so a burst of motion lowers sensitivity at once and it comes back
  at rest.
- Learned: c_w, c_a by least squares of the unbiased (E - E0_D) / dof_D on |w|^2 and
  |w_dot|^2, exponentially weighted over ``learn_time``: predicts the error at the start
  of a manoeuvre. Single-fault robust for the same reason.
The instantaneous part is capped by an error budget of consumer MEMS,
(BUDGET_RATE |w|)^2 + (BUDGET_ACCEL |w_dot|)^2 (10 % of the rate: scale-factor
nonlinearity, g-sensitivity and mounting left after calibration; 2 ms of rate change:
filter and sampling differences; twice the real array's deviation where it is largest
relative to the rate, 1.5-2.7 deg/s at 0.5-1 rad/s; at 5 % and 1 ms a turn right after
a calibration at rest, before anything was learned, reached 1.4 B on one recording),
or by 10x the learned model where that is larger: what motion cannot explain is not
motion. Without the cap, two faults on two devices at rest left each other's energy in the
residual, the test scaled itself down and neither was seen.
With dof_D = 0 (two IMUs) only the learned part, which then learns during calibration
from the whole parity (no fault assumed there, the paper's assumption (a)).

Fewer than MIN_REST_DEVICES devices left once D is removed (three co-aligned IMUs: one
pair, dof_D = 3): what is left is the pair that agrees best, chosen after the fact, and a
pair cannot say which of the two moved, so the third device's own motion-driven error is
not in it (on flights it read 0.2-2 deg/s where four IMUs read 3-4.6). There the unit
removed is the channel of the largest normalised component instead of its device: a fault
of one channel still lies in what is removed, and the other axes of that device stay in
the estimate (dof m - 4). A fault on several channels of one device can raise it, as far
as the cap: at rest not at all. Such a set is not learned from after calibration (not
robust to a device's fault, and the learned model is not capped); what was learned in
calibration, or while more devices remained, is kept.
"""
from __future__ import annotations

import math

import numpy as np

from . import chi_square
from .geometry import Geometry
from .monitor_state import MonitorState

BUDGET_RATE = 0.1  # rad/s of model error per rad/s of rate
BUDGET_ACCEL = 2e-3  # s: rad/s of model error per rad/s^2 of angular acceleration
LEARNED_MARGIN = 10.0  # the cap is at least this multiple of the learned variance
#: devices a single-fault-robust residual needs once the largest is removed: one pair cannot
#: tell which of its two devices moved (module docstring)
MIN_REST_DEVICES = 3


class MotionVariance:
    """s^2(t) of the module docstring for the active geometry."""

    #: a channel, not a device, is removed where a device's removal leaves too few devices
    channel_units = True

    def __init__(
        self,
        dt: float,
        release_time: float = 1.0,
        learn_time: float = 600.0,
        quantile: float = 1.0 - 1e-4,
        budget: tuple[float, float] = (BUDGET_RATE, BUDGET_ACCEL),
        reference_time: float = 0.0,
    ) -> None:
        self.dt = float(dt)
        #: s; > 0: the first feature is the value's departure from its own exponential mean
        #: over this time, not the value (accelerometers: gravity is always there, and what
        #: it does through scale and misalignment at a still pose the tracked bias absorbs)
        self.reference_time = float(reference_time)
        self._ref: np.ndarray | None = None
        self._budget2 = (float(budget[0]) ** 2, float(budget[1]) ** 2)
        self.release_time = float(release_time)
        self.learn_time = float(learn_time)
        self.quantile = float(quantile)
        self.coef = np.zeros(2)  # (c_w^2, c_a^2)
        self._sff = np.zeros((2, 2))
        self._sfy = np.zeros(2)
        self._n = 0
        self.s2 = 0.0
        self._env = 0.0
        self._prev_rate: np.ndarray | None = None
        self.last_excess = 0.0
        self._zero3 = np.zeros(3)
        self.acc = self._zero3

    def configure(self, geometry: Geometry, noise_std: np.ndarray, devices: np.ndarray) -> None:
        """Precompute the per-device projections for the active set (local devices)."""
        self.apply(self.plan(geometry, noise_std, devices))

    def plan(self, geometry: Geometry, noise_std: np.ndarray, devices: np.ndarray) -> tuple:
        """
        Return :meth:`configure`'s projections without touching the state (off the data path).

        Per removable unit U (a device; a channel where removing a device leaves fewer than
        MIN_REST_DEVICES, module docstring): (its channels, V_UU^+, E0_U, dof_U, q, learned
        from); then the unit of each channel, sigma_p, E0, dof, q of the whole parity and the
        mean noise variance.
        """
        v = geometry.projector
        m = geometry.m
        r = np.asarray(noise_std, float) ** 2
        vrv = (v * r) @ v
        total = float(np.sum(r * np.diag(v)))
        dev_of = np.asarray(devices)
        dev = {int(d): self._unit(v, vrv, total, np.flatnonzero(dev_of == d), True)
               for d in np.unique(dev_of)}
        if (self.channel_units and len(dev) - 1 < MIN_REST_DEVICES and m - 4 > 0
                and all(u[3] > 0 for u in dev.values())):
            dev_of = np.arange(m)
            dev = {c: self._unit(v, vrv, total, np.array([c]), False) for c in range(m)}
        q_all = chi_square.ppf(self.quantile, m - 3) / (m - 3) if m > 3 else math.inf
        return (m, dev_of, np.sqrt(np.diag(vrv)), dev, total, float(np.mean(r)), m - 3, q_all)

    def _unit(self, v: np.ndarray, vrv: np.ndarray, total: float, idx: np.ndarray,
              learned: bool) -> tuple[np.ndarray, np.ndarray, float, int, float, bool]:
        """(idx, V_UU^+, E0_U = tr(VRV) - tr(V_UU^+ (VRV)_UU), dof_U, q, learned) of unit idx."""
        vuu = v[np.ix_(idx, idx)]
        inv = np.linalg.pinv(vuu, rcond=1e-9)
        dof = (v.shape[0] - 3) - int(np.linalg.matrix_rank(vuu, tol=1e-9))
        e0 = total - float(np.trace(inv @ vrv[np.ix_(idx, idx)]))
        q = chi_square.ppf(self.quantile, dof) / dof if dof > 0 else math.inf
        return idx, inv, e0, dof, q, learned

    def apply(self, plan: tuple) -> None:
        """Take a :meth:`plan` for the active set (what was learned stays; the last rate goes)."""
        (self._m, self._dev_of, self._sp, self._dev, self._e0_all, self._noise2, self._dof_all,
         self._q_all) = plan
        self._prev_rate = None

    def forget_rate(self) -> None:
        """Forget the last rate: the next epoch does not follow it (one was skipped), no change."""
        self._prev_rate = None

    def reset_envelope(self) -> None:
        self._env = 0.0
        self.s2 = 0.0
        self._prev_rate = None
        self._ref = None

    def update(self, parity: np.ndarray, rate: np.ndarray, dt: float, fault_free: bool,
               learn: bool) -> float:
        """
        s^2 for this epoch from the compensated parity (active set) and the LS rate.

        ``fault_free`` (calibration): the whole parity is model error or noise.
        """
        prev = self._prev_rate
        self._prev_rate = rate
        if prev is None or dt <= 0:
            self.acc, acc2 = self._zero3, 0.0
        else:
            self.acc = (rate - prev) / dt  # rad/s^2, the LS rate's change (for the skew term)
            acc2 = float(self.acc @ self.acc)
        if self.reference_time > 0:
            ref = self._ref
            if ref is None:
                ref = rate
            elif dt > 0:
                ref = ref + (rate - ref) * min(1.0, dt / self.reference_time)
            self._ref = ref
            u = rate - ref
            w2 = float(u @ u)
        else:
            w2 = float(rate @ rate)
        energy = float(parity @ parity)
        if fault_free:
            e0, dof, q = self._e0_all, self._dof_all, self._q_all
            resid, robust = energy, True
        else:
            j = int(np.argmax(np.abs(parity) / self._sp))
            idx, inv, e0, dof, q, robust = self._dev[int(self._dev_of[j])]
            pd = parity[idx]
            resid = energy - float(pd @ inv @ pd)
        budget = self._budget2[0] * w2 + self._budget2[1] * acc2
        if dof > 0:
            inst = max(0.0, resid - q * e0) / dof
            self.last_excess = (resid - e0) / dof
            # learn only where motion could matter (its budget above the noise): at rest
            # the features are noise and the fit would only model the noise's scatter
            if learn and robust and prev is not None and budget > self._noise2:
                self._learn(w2, acc2, self.last_excess)
        else:
            inst = 0.0
        model = self.coef[0] * w2 + self.coef[1] * acc2
        cap = max(budget, LEARNED_MARGIN * model)
        decay = math.exp(-dt / self.release_time) if dt > 0 else 1.0
        self._env = max(min(inst, cap), self._env * decay)
        self.s2 = max(self._env, model)
        return self.s2

    def _learn(self, w2: float, acc2: float, y: float) -> None:
        lam = math.exp(-self.dt / self.learn_time)
        # the outer product f f^T and f y of f = (w2, acc2), element by element (the same
        # products as np.outer, without building the arrays each epoch)
        sff, sfy = self._sff, self._sfy
        sff *= lam
        sfy *= lam
        sff[0, 0] += w2 * w2
        sff[0, 1] += w2 * acc2
        sff[1, 0] += acc2 * w2
        sff[1, 1] += acc2 * acc2
        sfy[0] += w2 * y
        sfy[1] += acc2 * y
        self._n += 1
        if self._n % 64 == 0:
            self.coef = nnls2(self._sff, self._sfy)

    def state(self) -> dict[str, list[float]]:
        return {
            'coef': self.coef.tolist(),
            'sff': self._sff.ravel().tolist(),
            'sfy': self._sfy.tolist(),
        }

    def load(self, state: dict) -> None:
        self.coef = np.asarray(state['coef'], float).reshape(2)
        self._sff = np.asarray(state['sff'], float).reshape(2, 2)
        self._sfy = np.asarray(state['sfy'], float).reshape(2)

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def device_dims(self) -> tuple[int, int]:
        """Return (units of the active set, channels of the largest): the state's ndev, dmax."""
        return len(self._dev), max((len(t[0]) for t in self._dev.values()), default=1) or 1

    def export_constants(self, st: MonitorState) -> None:
        """Write the per-device projections (slots in device order) and the constants."""
        devs = list(self._dev.items())
        slot = {d: s for s, (d, _) in enumerate(devs)}
        ndev, dmax = st.dims.ndev, st.dims.dmax
        dev_idx = np.zeros((ndev, dmax), dtype=np.int64)
        dev_inv = np.zeros((ndev, dmax, dmax))
        for s, (_, (didx, inv, *_rest)) in enumerate(devs):
            dev_idx[s, :len(didx)] = didx
            dev_inv[s, :len(didx), :len(didx)] = inv
        st.put('motion.ndev', ndev)
        st.put('motion.dmax', dmax)
        st.put('motion.dev_of', np.array([slot[int(d)] for d in self._dev_of], dtype=np.int64))
        st.put('motion.dev_count', np.array([len(t[0]) for _, t in devs], dtype=np.int64))
        st.put('motion.dev_dof', np.array([t[3] for _, t in devs], dtype=np.int64))
        st.put('motion.dev_idx', dev_idx)
        st.put('motion.dev_e0', np.array([t[2] for _, t in devs], float))
        st.put('motion.dev_q', np.array([t[4] for _, t in devs], float))
        st.put('motion.dev_learn', np.array([t[5] for _, t in devs], dtype=np.int64))
        st.put('motion.dev_inv', dev_inv)
        st.put('motion.dt', self.dt)
        st.put('motion.release_time', self.release_time)
        st.put('motion.learn_time', self.learn_time)
        st.put('motion.noise2', self._noise2)
        st.put('motion.budget_rate2', self._budget2[0])
        st.put('motion.budget_accel2', self._budget2[1])
        st.put('motion.learned_margin', LEARNED_MARGIN)
        st.put('motion.reference_time', self.reference_time)
        st.put('motion.e0_all', self._e0_all)
        st.put('motion.q_all', self._q_all)
        st.put('motion.dof_all', self._dof_all)
        st.put('motion.sp', self._sp)

    def export_state(self, st: MonitorState) -> None:
        """Scalars, the last rate, acc and coef copied; the learning sums become views."""
        st.put('motion.s2', self.s2)
        st.put('motion.env', self._env)
        st.put('motion.n_learned', self._n)
        st.put('motion.last_excess', self.last_excess)
        pr = self._prev_rate
        st.put('motion.has_prev_rate', pr is not None)
        if pr is not None:
            st.put('motion.prev_rate', pr)
        st.put('motion.acc', self.acc)
        st.put('motion.coef', self.coef)
        st.put('motion.coef_changed', False)
        ref = self._ref
        st.put('motion.has_ref', ref is not None)
        if ref is not None:
            st.put('motion.ref', ref)
        self._sff = st.share('motion.sff', self._sff)
        self._sfy = st.share('motion.sfy', self._sfy)

    def import_state(self, st: MonitorState) -> None:
        self.s2 = st.get('motion.s2')
        self._env = st.get('motion.env')
        self._n = int(st.get('motion.n_learned'))
        self.last_excess = st.get('motion.last_excess')
        if st.get('motion.has_prev_rate'):
            self._prev_rate = st.get('motion.prev_rate').copy()
            self.acc = st.get('motion.acc').copy()
        if st.get('motion.coef_changed'):
            self.coef = st.get('motion.coef').copy()
        self._ref = st.get('motion.ref').copy() if st.get('motion.has_ref') else None
        self._sff = st.take('motion.sff', self._sff)
        self._sfy = st.take('motion.sfy', self._sfy)


def nnls2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Min |A^1/2 c - ...| over c >= 0 for the 2x2 normal equations A c = b."""
    try:
        c = np.linalg.solve(a + 1e-300 * np.eye(2), b)
    except np.linalg.LinAlgError:
        c = np.array([-1.0, -1.0])
    if np.all(c >= 0):
        return c
    best = np.zeros(2)
    for k in (0, 1):
        if a[k, k] > 0:
            ck = max(0.0, b[k] / a[k, k])
            cand = np.zeros(2)
            cand[k] = ck
            if cand @ a @ cand - 2 * cand @ b < best @ a @ best - 2 * best @ b:
                best = cand
    return best
