"""
Kalman filters for the uncertain factors in the parity vector, eqs. (12)-(19).

Model (12), (16)::

    p_k = C_k x_k + b_k + V nu_k
    x = vec(V H*_m) row-major (X = V H*_m, m x 3),  C_k x = X w_hat_k   (13)-(15)
    x_{k+1} = a x_k + w_x,  a = exp(-dt/tau),  q_x = x_std^2 (1 - a^2)  (17), (19)
    b_{k+1} = b_k + w_b,    q_b = bias_walk^2 dt                        (18)

w_hat_k is the LS rate (15) of the same sample-set (``geometry.fused``).

Singular noise. The parity noise V nu has covariance V R V (sigma^2 V for equal noise),
of rank m - 3, so the m-dimensional measurement has no Kalman gain in the usual form.
Both filters therefore use the measurement in the orthonormal parity basis U
(U H = 0, U U^T = I, U^T U = V)::

    y = U p = (U C_k) x + U b + U nu,   cov(U nu) = U R U^T  (nonsingular, (m-3) x (m-3))

No information is lost: p = U^T y because p lies in range(V). The parts of X and b in
null(V) do not reach y; with isotropic priors (the defaults) every gain lies in
range(V), so those parts keep their zero prior mean and the estimates stay in range(V),
where the true X = V H*_m and b = V b*_s live.

Outliers (``KalmanConfig.robust``, the node's ``kf_robust``; the calibration's steps and the
learning KF's after a calibration at rest: core/compensator.py). R is Gaussian; a sample of
heavy-tailed noise, or a burst on one sensor, enters the parity and the fused rate (the
regressor) at once, so at rest X w fits it (X = the
burst's parity over its rate) and the covariance shrinks as if X had been seen. An epoch whose
innovation's chi2 under its covariance S exceeds the OUTLIER_QUANTILE of chi2(m - 3), the
gate, is weighed as one at it: R + (k - 1) S for it, k = chi2 / gate, so that its innovation
covariance is k S (outlier_scale). Off by default (the paper's Gaussian update).

Model error (``match_model_error``; the learning KF after a calibration at rest, the node's
``learn_model_error``). In motion the parity holds more than X w + b + noise: the sensors' lags
on w_dot, their filters, skew, vibration the rate drives. R is the noise alone, so the KF takes
each motion epoch for noise-only information on X and leaves a first burst of motion far surer
of X than it is (a real array: 7-12 times its own std). Covariance matching puts that error
into R as an isotropic variance in the parity basis (as the motion variance s^2 I enters the
test), estimated from the KF's own innovations over its last ``steps`` updates::

    S0_k = H P_k^- H^T + R_y + e_k I                       (e_k: the caller's extra_var)
    d_k  = (nu_k^T nu_k - tr S0_k) / (m - 3)
    q_k  = max(0, the mean of d_j over the last ``steps`` updates, k included, each weighed
               by 1 / var d_j, at its upper bound: ModelErrorMatch.update)
    S_k  = S0_k + q_k I,  i.e. R_k = R_y + (e_k + q_k) I

so that the innovations' mean square agrees with the covariance the gain uses (the trace form
of NIS = 1). The excess is over S0, which holds X's own uncertainty H P H^T: an X still unknown
is not counted as model error; what is counted is what no [X; b] explains. A bias that appears
while it learns raises q as well, so the KF learns less from every epoch (its X is not taught
the bias at a noise-only gain; the test, scaled by X's wider covariance, is less sensitive
meanwhile).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import chi_square
from .geometry import Geometry
from .monitor_state import MonitorState

#: an innovation's chi2(m - 3) beyond this quantile is an outlier R does not describe: Gaussian
#: noise reaches it once in 1e4 epochs (t(3) noise with bursts at rest: 4 % of them)
OUTLIER_QUANTILE = 1.0 - 1e-4


#: updates over which ModelErrorMatch weighs the innovations' excess (32 chi2(m - 3) excesses at
#: R's scale: a standard error of sqrt(2 / (32 (m - 3))) sigma^2, 0.14 at m = 6, 0.05 at m = 24;
#: about the length of a first hand motion the learning KF steps on, 33 epochs on a real array)
MODEL_ERROR_STEPS = 32
#: one-sided confidence of the upper bound ModelErrorMatch takes for q (one sigma: 84 %)
MODEL_ERROR_CONFIDENCE = 0.8413


class ModelErrorMatch:
    """The model-error variance q_k of the module docstring (covariance matching)."""

    def __init__(self, steps: int, r: int) -> None:
        if steps < 1 or r < 1:
            raise ValueError(f'steps, r: must be >= 1, got {steps}, {r}')
        self._d = np.zeros(int(steps))  # the excesses d_j
        self._w = np.zeros(int(steps))  # their weights 1 / var d_j
        self._n = 0
        self.r = int(r)
        self._eye = np.eye(self.r)
        #: the last q_k, (rad/s)^2
        self.q = 0.0

    def update(self, innov: np.ndarray, s0: np.ndarray) -> float:
        """
        Return q_k from the window, k included (module docstring), and keep it.

        Each d_j weighs w_j = 1 / var d_j = r^2 / (2 tr S_j^2) for Gaussian innovations
        (S_j = S0_j + q_(j-1) I): an epoch whose S0 X's own uncertainty dominates (the
        learning's first steps) says little on R. q_k is the weighted mean q_hat raised to its
        upper bound at MODEL_ERROR_CONFIDENCE, as for a variance from chi2(nu) data,

            q_k = max(0, q_hat + z / sqrt(sum w)),
            z = (nu / chi2_ppf(1 - c, nu) - 1) sqrt(nu / 2),
            nu = r (sum w)^2 / sum w^2  (the window's effective dof),

        so that z is one sigma over many samples (nu = 96: 1.17) and more over few (nu = 3:
        2.6). Why: the first steps, whose gain is the largest, set X's covariance at the R they
        use; a chance low excess there (an excess is bounded below by -tr S0 / r, so with
        few samples it lies low often) taught X at the noise alone, and X came out 1.4-1.8
        times surer than its error after 100-400 steps (1.0 with the bound).
        """
        i = self._n % self._d.size
        s = s0 + self.q * self._eye
        self._d[i] = (float(innov @ innov) - float(np.trace(s0))) / self.r
        self._w[i] = self.r**2 / (2.0 * float(np.sum(s * s)))
        self._n += 1
        n = min(self._n, self._d.size)
        w = self._w[:n]
        tot = float(w.sum())
        nu = self.r * tot**2 / float(w @ w)
        z = (nu / chi_square.ppf(1.0 - MODEL_ERROR_CONFIDENCE, nu) - 1.0) * np.sqrt(nu / 2.0)
        self.q = max(0.0, (float(w @ self._d[:n]) + z * np.sqrt(tot)) / tot)
        return self.q


def outlier_scale(s: np.ndarray, innov: np.ndarray, gate: float) -> float:
    """
    Return k = max(1, innov^T S^-1 innov / gate): the epoch's innovation covariance k S.

    R + (k - 1) S for this epoch puts its chi2 at the gate and shrinks its gain and its
    covariance reduction by 1 / k (a Huber-like weight); k = 1 below the gate.
    """
    chi2 = float(innov @ np.linalg.solve(s, innov))
    return chi2 / gate if chi2 > gate else 1.0


@dataclass(frozen=True)
class KalmanConfig:
    """
    Model parameters of (17)-(19); the node's kf_tau, kf_x_std, kf_bias_std, kf_bias_walk.

    tau: s, correlation time of the Markov model of x (17). Its process noise lets
        C x drift by about x_std |w| sqrt(2 t / tau) in t seconds; at 30 deg/s that is
        below 0.1 sigma_p over 100 s only for tau >~ 1e9 s (with tau = 1 h the filter
        forgets X within a few samples and the modified parity is off by ~sigma_p). The
        Table 1 factors are constant, so the default 1e9 s is "constant, still (17)".
    x_std: dimensionless prior (and stationary) std of the entries of V H*_m. Table 1
        gives 5e-4 rad misalignment and 5 ppm scale factor, i.e. entries of order 5e-4;
        2e-3 is a 4x margin (a wider prior costs nothing: x is observed to 1e-6 within
        seconds of motion).
    bias_std: rad/s, prior std of b (1 deg/h = 4.85e-6 rad/s in Table 1; 4x margin).
    bias_walk: rad/s/sqrt(s), random walk of b (18). 0 = constant bias, the paper's
        assumption (b) behind the modified parity (21).
    robust: the calibration's update, and the learning's after a calibration at rest, robust to
        outliers (module docstring); off, the paper's Gaussian update.
    """

    tau: float = 1e9
    x_std: float = 2e-3
    bias_std: float = 2e-5
    bias_walk: float = 0.0
    robust: bool = False

    def __post_init__(self) -> None:
        for name in ('tau', 'x_std', 'bias_std'):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f'{name}: must be finite and > 0, got {v!r}')
        if not (np.isfinite(self.bias_walk) and self.bias_walk >= 0):
            raise ValueError(f'bias_walk: must be finite and >= 0, got {self.bias_walk!r}')


class _ParityFilter:
    """Shared set-up, interface and reconfiguration of the two filters."""

    def __init__(
        self,
        geometry: Geometry,
        noise_std: Sequence[float] | np.ndarray,
        dt: float,
        config: KalmanConfig = KalmanConfig(),
    ) -> None:
        m = geometry.m
        if m < 4:
            raise ValueError(f'geometry: {m} sensors, the parity filter needs at least 4')
        noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (m,)).copy()
        if not np.all(np.isfinite(noise) & (noise > 0)):
            raise ValueError(f'noise_std: must be finite and > 0 for all {m} sensors')
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f'dt: must be finite and > 0, got {dt!r}')
        self.geometry = geometry
        self.noise_std = noise
        self.dt = float(dt)
        self.config = config
        self.m, self.n, self.r = m, 3 * m, m - 3
        self._u = geometry.basis
        self._r_y = (self._u * noise**2) @ self._u.T
        self._a = float(np.exp(-dt / config.tau))
        self._qx = config.x_std**2 * (1.0 - self._a**2)
        self._qb = config.bias_walk**2 * dt
        self._h = np.zeros((self.r, self.n))  # U C_k, rebuilt in place each update
        self._h3 = self._h.reshape(self.r, m, 3)
        self.innovation = np.zeros(self.r)  # y - U (C x_prior + b_prior), parity basis
        self.innovation_cov = np.zeros((self.r, self.r))
        #: chi2(m - 3) at OUTLIER_QUANTILE: the robust update's gate (0: the Gaussian update)
        self.gate = (chi_square.ppf(OUTLIER_QUANTILE, self.r)
                     if config.robust and self.r > 0 else 0.0)
        #: R's model error from the innovations (:meth:`match_model_error`; None: R_y alone)
        self.model_error: ModelErrorMatch | None = None

    def match_model_error(self, steps: int = MODEL_ERROR_STEPS) -> None:
        """From the next update on, R gains the model error q_k I (module docstring)."""
        if self.r > 0:
            self.model_error = ModelErrorMatch(steps, self.r)

    def set_noise(self, noise_std: np.ndarray) -> None:
        """Set a new white-noise std per sensor (estimated at the end of calibration)."""
        self.noise_std = np.asarray(noise_std, dtype=float).copy()
        self._r_y = (self._u * self.noise_std**2) @ self._u.T

    def _set_h(self, rate_hat: np.ndarray) -> np.ndarray:
        """U C_k: (U C)[r, 3i + j] = U[r, i] w_j."""
        np.multiply(self._u[:, :, None], rate_hat, out=self._h3)
        return self._h

    def step(self, parity: np.ndarray, rate_hat: np.ndarray, extra_var: float = 0.0,
             robust: bool = False) -> None:
        """Predict to this sample, then update with it (``extra_var``, ``robust``: update)."""
        self.predict()
        self.update(parity, rate_hat, extra_var, robust)

    @property
    def X(self) -> np.ndarray:
        """Estimate of V H*_m (m x 3)."""
        return self.x.reshape(self.m, 3)

    def compensation(self, rate_hat: np.ndarray) -> np.ndarray:
        """C_k x_hat = X_hat w_hat (m,): the misalignment/scale-factor part of p, (20)-(21)."""
        return self.X @ rate_hat

    # subclasses provide predict, update, x, b, P, _set_augmented

    def _kept(self, keep: Sequence[int], new_geometry: Geometry) -> list[int]:
        """``keep`` as a list, checked: distinct positions whose axes ``new_geometry`` has."""
        keep = [int(i) for i in keep]
        if len(set(keep)) != len(keep) or not all(0 <= i < self.m for i in keep):
            raise ValueError(f'keep: {keep} are not distinct positions in 0..{self.m - 1}')
        if new_geometry.m != len(keep) or not np.allclose(
            new_geometry.axes, self.geometry.axes[keep], atol=1e-12
        ):
            raise ValueError('new_geometry: axes are not those of the kept sensors')
        return keep

    def transfer(self, keep: Sequence[int], new_geometry: Geometry) -> '_ParityFilter':
        """
        Filter for the sensors at local positions ``keep`` (reconfiguration).

        With V' the new projector and S the row selection, V' H'_n = 0 gives
        V' X[keep] = V' (H*_m)[keep] and V' b[keep] = V' (b*_s)[keep] exactly, so
        x' = (V'S kron I_3) x and b' = V'S b, and the covariance follows by the same
        linear map. The directions in null(V'), which the new parity cannot see, get
        the prior back (their mean is 0): no estimate changes, and P_b stays invertible.
        """
        keep = self._kept(keep, new_geometry)
        new = type(self)(new_geometry, self.noise_std[keep], self.dt, self.config)
        vp = new_geometry.projector
        tb = np.zeros((new.m, self.m))  # V' S
        tb[:, keep] = vp
        tx = np.kron(tb, np.eye(3))
        t = np.zeros((4 * new.m, 4 * self.m))
        t[: new.n, : self.n] = tx
        t[new.n:, self.n:] = tb
        z = t @ np.concatenate([self.x, self.b])
        p = t @ self.P @ t.T
        null = np.eye(new.m) - vp
        p[: new.n, : new.n] += self.config.x_std**2 * np.kron(null, np.eye(3))
        p[new.n:, new.n:] += self.config.bias_std**2 * null
        new._set_augmented(z, 0.5 * (p + p.T))
        return new


class TwoStageKalmanFilter(_ParityFilter):
    """
    Optimal two-stage Kalman estimator (Hsieh & Chen, IEEE TAC 44(1), 1999).

    A modified bias-free filter (x_bar, P_bar) and a bias filter (b_hat, P_b), coupled by
    the blending matrix ``blend`` (their V_k): x_hat = x_bar + blend b_hat,
    P_x = P_bar + blend P_b blend^T, P_xb = blend P_b. Algebraically equal to
    :class:`AugmentedKalmanFilter`. With the paper's constant bias (bias_walk = 0) the
    time update is three scalings; otherwise it needs one m x m solve.
    """

    def __init__(self, geometry, noise_std, dt, config: KalmanConfig = KalmanConfig()) -> None:
        super().__init__(geometry, noise_std, dt, config)
        n, m = self.n, self.m
        self.x_bar = np.zeros(n)
        self.P_bar = np.eye(n) * config.x_std**2
        self.b_hat = np.zeros(m)
        self.P_b = np.eye(m) * config.bias_std**2
        self.blend = np.zeros((n, m))
        self._diag_n = np.arange(n)
        self._diag_m = np.arange(m)
        self._rhs = np.zeros((2, self.r, n))
        self._s2 = np.zeros((2, self.r, self.r))

    def predict(self) -> None:
        a = self._a
        if self._qb == 0.0:
            # P_b^- = P_b, so V_{k+1|k} = a V: no bias correction of x_bar or P_bar.
            self.x_bar *= a
            self.P_bar *= a * a
            self.blend *= a
        else:
            u_k = a * self.blend  # U_k = A V_k + B, B = 0
            pb_pred = self.P_b.copy()
            pb_pred[self._diag_m, self._diag_m] += self._qb
            upb = u_k @ self.P_b
            v_pred = np.linalg.solve(pb_pred, upb.T).T
            self.x_bar *= a
            self.x_bar += (u_k - v_pred) @ self.b_hat
            self.P_bar *= a * a
            self.P_bar += upb @ u_k.T - v_pred @ upb.T
            self.P_b = pb_pred
            self.blend = v_pred
        self.P_bar[self._diag_n, self._diag_n] += self._qx

    def update(self, parity: np.ndarray, rate_hat: np.ndarray, extra_var: float = 0.0,
               robust: bool = False) -> None:
        """
        Measurement update.

        ``extra_var`` (rad/s)^2 is an isotropic model-error variance per sensor added to R this
        epoch (core/variance.py): U (s^2 I) U^T = s^2 I. ``robust``: an outlier's R grows to
        put its innovation at the gate (module docstring).
        """
        # Both gains come from one batched solve: on (m-3) x (m-3) systems the call
        # overhead of np.linalg.solve, not the flops, is the cost.
        m = self.m
        h = self._set_h(rate_hat)
        y = self._u @ parity
        hp, sp = self._rhs[0], self._rhs[1, :, :m]
        np.matmul(h, self.P_bar, out=hp)  # H P_bar = (P_bar H^T)^T
        s = h @ self.blend
        s += self._u  # S_k = H V_{k|k-1} + D, (r, m)
        np.matmul(s, self.P_b, out=sp)  # S P_b
        s_bar, s_b = self._s2[0], self._s2[1]
        np.matmul(hp, h.T, out=s_bar)
        s_bar += self._r_y  # bias-free innovation covariance
        if extra_var:
            s_bar[np.diag_indices(self.r)] += extra_var
        np.matmul(sp, s.T, out=s_b)
        s_b += s_bar  # = innovation covariance of the augmented filter
        innov_bar = y - h @ self.x_bar
        innov = innov_bar - s @ self.b_hat
        if self.model_error is not None:
            q = self.model_error.update(innov, s_b)
            if q > 0.0:  # R + q I: into s_bar, and s_b = S P_b S^T + s_bar
                s_bar[np.diag_indices(self.r)] += q
                s_b[np.diag_indices(self.r)] += q
        if robust and self.gate > 0.0:
            g = outlier_scale(s_b, innov, self.gate)
            if g > 1.0:  # R + (g - 1) s_b: into s_bar, and s_b = S P_b S^T + s_bar becomes g s_b
                s_bar += (g - 1.0) * s_b
                s_b *= g
        k = np.linalg.solve(self._s2, self._rhs)  # [K_bar^T, K_b^T (padded)]
        k_bar, k_b = k[0], k[1, :, :m]
        self.x_bar += innov_bar @ k_bar
        self.P_bar -= k_bar.T @ hp
        self.b_hat += innov @ k_b
        self.P_b -= k_b.T @ sp
        # symmetric by construction, not in rounding: with MEMS-wide priors and tactical
        # noise P spans 1e8 and the asymmetry grew into a diverging X (a trial: X error
        # from 1.3e-6 back to 6e-6 within 8 s of 10 deg/s motion)
        self.P_bar += self.P_bar.T
        self.P_bar *= 0.5
        self.P_b += self.P_b.T
        self.P_b *= 0.5
        self.blend -= k_bar.T @ s
        self.innovation = innov
        self.innovation_cov = s_b.copy()

    @property
    def x(self) -> np.ndarray:
        return self.x_bar + self.blend @ self.b_hat

    @property
    def b(self) -> np.ndarray:
        return self.b_hat.copy()

    @property
    def P(self) -> np.ndarray:
        """Augmented covariance of [x; b] (4m x 4m), reconstructed."""
        n = self.n
        vpb = self.blend @ self.P_b
        p = np.empty((n + self.m, n + self.m))
        p[:n, :n] = self.P_bar + vpb @ self.blend.T
        p[:n, n:] = vpb
        p[n:, :n] = vpb.T
        p[n:, n:] = self.P_b
        return p

    def _set_augmented(self, z: np.ndarray, p: np.ndarray) -> None:
        n = self.n
        self.P_b = p[n:, n:].copy()
        self.blend = np.linalg.solve(self.P_b, p[n:, :n]).T
        self.P_bar = p[:n, :n] - self.blend @ p[n:, :n]
        self.b_hat = z[n:].copy()
        self.x_bar = z[:n] - self.blend @ self.b_hat

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState) -> None:
        """Write the time update's constants and the parity basis into ``st``."""
        st.put('kf.a', self._a)
        st.put('kf.qx', self._qx)
        st.put('kf.gate', self.gate)
        st.put('kf.u', self._u)
        st.put('kf.r_y', self._r_y)

    def export_state(self, st: MonitorState) -> None:
        """Pass the filter's arrays as they are (the kernel steps them in place)."""
        for name in ('x_bar', 'P_bar', 'b_hat', 'P_b', 'blend'):
            st.bind('kf.' + name, getattr(self, name))

    def import_state(self, st: MonitorState) -> None:
        for name in ('x_bar', 'P_bar', 'b_hat', 'P_b', 'blend'):
            setattr(self, name, st.take('kf.' + name, getattr(self, name)))


class AugmentedKalmanFilter(_ParityFilter):
    """Plain Kalman filter on z = [x; b] (4m states): the reference for the two-stage one."""

    def __init__(self, geometry, noise_std, dt, config: KalmanConfig = KalmanConfig()) -> None:
        super().__init__(geometry, noise_std, dt, config)
        n, m = self.n, self.m
        self.z = np.zeros(n + m)
        self._P = np.diag(np.r_[np.full(n, config.x_std**2), np.full(m, config.bias_std**2)])
        f = np.r_[np.full(n, self._a), np.ones(m)]
        self._f = f
        self._ff = np.outer(f, f)
        self._diag = np.arange(n + m)
        self._ha = np.zeros((self.r, n + m))  # [U C_k, U]
        self._ha[:, n:] = self._u
        self._hp = np.zeros((self.r, n + m))
        self._h = self._ha  # _set_h writes U C_k into the view below
        self._h3 = self._ha[:, :n].reshape(self.r, m, 3)

    def predict(self) -> None:
        self.z *= self._f
        self._P *= self._ff
        n = self.n
        self._P[self._diag[:n], self._diag[:n]] += self._qx
        self._P[self._diag[n:], self._diag[n:]] += self._qb

    def update(self, parity: np.ndarray, rate_hat: np.ndarray, extra_var: float = 0.0,
               robust: bool = False) -> None:
        h = self._set_h(rate_hat)
        y = self._u @ parity
        hp = self._hp
        np.matmul(h, self._P, out=hp)  # H P = (P H^T)^T
        s = hp @ h.T
        s += self._r_y
        if extra_var:
            s[np.diag_indices(self.r)] += extra_var
        innov = y - h @ self.z
        if self.model_error is not None:
            q = self.model_error.update(innov, s)
            if q > 0.0:
                s[np.diag_indices(self.r)] += q
        if robust and self.gate > 0.0:
            s *= outlier_scale(s, innov, self.gate)
        k = np.linalg.solve(s, hp)  # K^T
        self.z += innov @ k
        self._P -= k.T @ hp
        self.innovation = innov
        self.innovation_cov = s

    @property
    def x(self) -> np.ndarray:
        return self.z[: self.n].copy()

    @property
    def b(self) -> np.ndarray:
        return self.z[self.n:].copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    def _set_augmented(self, z: np.ndarray, p: np.ndarray) -> None:
        self.z = z.copy()
        self._P = p.copy()


class LagKalmanFilter(TwoStageKalmanFilter):
    """
    The two-stage filter with each sensor's clock lag as a state beside X (``learn_lag``).

    Sensor j, tau_j s late, measures h_j . w(t - tau_j) ~ h_j . w - tau_j h_j . w_dot, so
    (12) gains a term the angular acceleration drives (core/lag.py)::

        p_k = C_k x_k - V (g_k o tau) + b_k + V nu_k,   g_k = H w_dot_k

    tau joins the bias-free state, x' = [vec X; tau] (4m), its measurement row -U diag(g_k),
    its time update (17) with X's a and q = lag_std^2 (1 - a^2): X and the lag are estimated
    jointly, so a take-off whose w_dot follows w (the rate's rise) does not teach the lag to X.
    Gauge: a lag common to all sensors moves no parity (V diag(H w_dot) 1 = V H w_dot = 0; for
    co-aligned IMUs one per axis), so those directions keep their prior: zero mean, the least-
    norm lag of core/lag.py, and no gain into X. ``x``, ``X``, ``b`` and ``P`` are those of
    [X; b] (what the compensator, the test scale and a stored calibration read); ``lag`` and
    ``lag_cov`` the lag's. Built from a filter that has stepped (:meth:`from_filter`).
    """

    def __init__(self, geometry, noise_std, dt, config: KalmanConfig = KalmanConfig(),
                 lag_std: float = 0.02) -> None:
        super().__init__(geometry, noise_std, dt, config)
        if not (np.isfinite(lag_std) and lag_std > 0):
            raise ValueError(f'lag_std: must be finite and > 0, got {lag_std!r}')
        m = self.m
        self.lag_std = float(lag_std)
        self.n = n = 4 * m
        self.x_bar = np.zeros(n)
        self.P_bar = np.diag(np.r_[np.full(3 * m, config.x_std**2), np.full(m, lag_std**2)])
        self.blend = np.zeros((n, m))
        self._diag_n = np.arange(n)
        self._rhs = np.zeros((2, self.r, n))
        self._qx = np.r_[np.full(3 * m, self._qx), np.full(m, lag_std**2 * (1.0 - self._a**2))]
        self._h = np.zeros((self.r, n))
        self._h3 = self._h[:, : 3 * m].reshape(self.r, m, 3)
        self._g = np.zeros(m)
        self._axes = geometry.axes

    @classmethod
    def from_filter(cls, kf: TwoStageKalmanFilter, lag_std: float) -> 'LagKalmanFilter':
        """Return ``kf`` with a lag state of prior N(0, lag_std^2 I), uncorrelated, added."""
        new = cls(kf.geometry, kf.noise_std, kf.dt, kf.config, lag_std)
        m3 = 3 * kf.m
        new.x_bar[:m3] = kf.x_bar
        new.P_bar[:m3, :m3] = kf.P_bar
        new.blend[:m3] = kf.blend
        new.b_hat = kf.b_hat.copy()
        new.P_b = kf.P_b.copy()
        new.model_error = kf.model_error
        return new

    def step(self, parity: np.ndarray, rate_hat: np.ndarray, extra_var: float = 0.0,
             robust: bool = False, rate_dot: np.ndarray | None = None) -> None:
        """As the two-stage step, the lag's regressor g = H ``rate_dot`` (rad/s^2; None: 0)."""
        if rate_dot is None:
            self._g[:] = 0.0
        else:
            np.matmul(self._axes, rate_dot, out=self._g)
        super().step(parity, rate_hat, extra_var, robust)

    def _set_h(self, rate_hat: np.ndarray) -> np.ndarray:
        """[U C_k, -U diag(g)]."""
        np.multiply(self._u[:, :, None], rate_hat, out=self._h3)
        np.multiply(self._u, -self._g, out=self._h[:, 3 * self.m:])
        return self._h

    @property
    def full_x(self) -> np.ndarray:
        """[vec X; tau] (4m)."""
        return self.x_bar + self.blend @ self.b_hat

    @property
    def x(self) -> np.ndarray:
        return self.full_x[: 3 * self.m]

    @property
    def lag(self) -> np.ndarray:
        """Estimate of tau (m,), s: least-norm (the class docstring's gauge)."""
        return self.full_x[3 * self.m:]

    @property
    def lag_cov(self) -> np.ndarray:
        """Covariance of tau (m x m), s^2."""
        s = slice(3 * self.m, None)
        vb = self.blend[s]
        return self.P_bar[s, s] + vb @ self.P_b @ vb.T

    @property
    def full_P(self) -> np.ndarray:
        """Covariance of [vec X; tau; b] (5m x 5m)."""
        return TwoStageKalmanFilter.P.fget(self)

    @property
    def P(self) -> np.ndarray:
        """Covariance of [vec X; b] (4m x 4m): the lag's rows and columns left out."""
        keep = np.r_[np.arange(3 * self.m), np.arange(4 * self.m, 5 * self.m)]
        return self.full_P[np.ix_(keep, keep)]

    def _set_augmented(self, z: np.ndarray, p: np.ndarray) -> None:
        """
        Set [vec X; tau; b] and its covariance (5m), or [vec X; b] alone (4m: stored calibration).

        Given [X; b] alone, the lag takes its prior: zero mean, lag_std^2 I, uncorrelated.
        """
        m = self.m
        if z.size == 4 * m:
            xb = np.r_[np.arange(3 * m), np.arange(4 * m, 5 * m)]
            full = np.zeros((5 * m, 5 * m))
            full[np.ix_(xb, xb)] = p
            full[3 * m:4 * m, 3 * m:4 * m] = self.lag_std**2 * np.eye(m)
            z, p = np.r_[z[:3 * m], np.zeros(m), z[3 * m:]], full
        super()._set_augmented(z, p)

    def transfer(self, keep: Sequence[int], new_geometry: Geometry) -> 'LagKalmanFilter':
        """
        Filter for the sensors at ``keep``: X, b as the two-stage one maps them, lags kept.

        X and b by V'S kron I_3 and V'S; tau is per sensor, not a parity vector: tau' = S tau,
        the covariance by the same map.
        """
        keep = self._kept(keep, new_geometry)
        new = type(self)(new_geometry, self.noise_std[keep], self.dt, self.config, self.lag_std)
        m, mn = self.m, new.m
        vp = new_geometry.projector
        tb = np.zeros((mn, m))  # V' S
        tb[:, keep] = vp
        sel = np.zeros((mn, m))  # S
        sel[np.arange(mn), keep] = 1.0
        t = np.zeros((5 * mn, 5 * m))
        t[: 3 * mn, : 3 * m] = np.kron(tb, np.eye(3))
        t[3 * mn: 4 * mn, 3 * m: 4 * m] = sel
        t[4 * mn:, 4 * m:] = tb
        z = t @ np.r_[self.full_x, self.b_hat]
        p = t @ self.full_P @ t.T
        null = np.eye(mn) - vp
        p[: 3 * mn, : 3 * mn] += self.config.x_std**2 * np.kron(null, np.eye(3))
        p[4 * mn:, 4 * mn:] += self.config.bias_std**2 * null
        new._set_augmented(z, 0.5 * (p + p.T))
        return new
