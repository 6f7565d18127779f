"""
The detectors behind one interface, selectable by name: ``make_detector(params, ...)``.

Every detector has ``name``, ``threshold``, ``isolating``, ``init_state(batch_shape)``,
``step(state, parity, k)``, ``statistic(state)``, ``alarm(state)``, ``onset(state)`` and
``clear(state, mask)``, batched over leading axes (last axis = sensors), parity in rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Protocol

import numpy as np

from . import chi_square
from .geometry import Capability, Geometry
from .sequential import check_geometry, isolation_alarm, ParitySPRT, per_sensor

METHODS = ('advanced', 'modified', 'glt', 'px4', 'nikiforov')


@dataclass(frozen=True)
class DetectorParams:
    """What selects and tunes a detector (the node's parameters of the same names)."""

    method: str = 'advanced'
    design_fault_ratio: float = 6.0  # F/N of the design bias fault
    threshold: float | None = None  # None: designed from false_alarm_mtbf
    threshold_method: str = 'arl'  # "arl" or "eq7" (core/threshold.py)
    false_alarm_mtbf: float = 9.4608e7  # s, per system (3 years)
    sample_rate: float = 50.0  # Hz
    px4_rate_threshold: float = math.radians(7.0)  # rad/s, EKF2_SEL_IMU_RAT
    px4_angle_threshold: float = math.radians(15.0)  # rad, EKF2_SEL_IMU_ANG
    glt_persistence: int = 3

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(
                f"method: unknown {self.method!r}, expected one of {', '.join(METHODS)}"
            )
        for name in ('design_fault_ratio', 'false_alarm_mtbf', 'sample_rate',
                     'px4_rate_threshold', 'px4_angle_threshold'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{name}: must be finite and > 0, got {v}')
        if self.threshold is not None and not (
            math.isfinite(self.threshold) and self.threshold > 0
        ):
            raise ValueError(
                f'threshold: must be finite and > 0 (or None = designed), got {self.threshold}'
            )
        if int(self.glt_persistence) != self.glt_persistence or self.glt_persistence < 1:
            raise ValueError(
                f'glt_persistence: must be an integer >= 1, got {self.glt_persistence}'
            )

    @property
    def mtbf_samples(self) -> float:
        """gamma: the per-system false-alarm target in epochs."""
        return self.false_alarm_mtbf * self.sample_rate


class Detector(Protocol):
    name: str
    threshold: float
    isolating: bool

    def init_state(self, batch_shape: tuple[int, ...] = ()): ...
    def step(self, state, parity: np.ndarray, k: int) -> np.ndarray: ...
    def statistic(self, state) -> np.ndarray: ...
    def alarm(self, state) -> tuple[np.ndarray, np.ndarray]: ...
    def onset(self, state) -> np.ndarray: ...
    def clear(self, state, mask: np.ndarray) -> None: ...


@dataclass
class StatState:
    """A per-sensor statistic ``stat`` (..., m), the epoch it was last 0, extra memory."""

    stat: np.ndarray
    last_zero: np.ndarray
    k: np.ndarray
    aux: np.ndarray  # detector-specific (GLT: unused; PX4: low-passed inconsistency)


def _stat_state(batch_shape: tuple[int, ...], m: int, aux_shape: tuple[int, ...]) -> StatState:
    return StatState(
        stat=np.zeros((*batch_shape, m)),
        last_zero=np.full((*batch_shape, m), -1, dtype=np.int64),
        k=np.full(batch_shape, -1, dtype=np.int64),
        aux=np.zeros((*batch_shape, *aux_shape)),
    )


class _PerSensor:
    """alarm / onset / clear on a StatState."""

    threshold: float
    isolating: bool

    def statistic(self, state: StatState) -> np.ndarray:
        return state.stat

    def alarm(self, state: StatState) -> tuple[np.ndarray, np.ndarray]:
        return isolation_alarm(state.stat, self.threshold, self.isolating)

    def onset(self, state: StatState) -> np.ndarray:
        return state.last_zero

    def clear(self, state: StatState, mask: np.ndarray) -> None:
        state.stat[mask] = 0.0
        state.last_zero[mask] = state.k[mask][..., None]


class GLT(_PerSensor):
    """
    Generalized Likelihood Test (Daly, Gai & Harrison 1979) with a persistence count.

    Detection: D = q^T (U R U^T)^-1 q, q = U p, chi2(m-3) under H0, over the level whose
    per-epoch exceedance probability is 1 / (false_alarm_mtbf * sample_rate). Isolation:
    the largest GLR of a bias on sensor i, (g_i^T q)^2 / (g_i^T u_i) with g_i =
    (U R U^T)^-1 u_i, u_i = U e_i; with equal noise this is p_i^2 / sigma_p,i^2, the
    largest normalised parity projection.

    Decision: the published statistic is the persistence count (consecutive detecting epochs with
    the same isolated sensor, 0 for the others) and ``threshold`` is ``glt_persistence``, so "llr
    >= threshold" means the same for every method. The chi2 level is ``detection_threshold``.
    Persistence makes the false-alarm rate far lower than the per-epoch target (no false alarm in
    2000 x 60 s at a 60 s target, white noise, dodecahedron): the GLT is conservative, and so
    slower, by construction. With a non-isolating geometry every sensor's count follows the
    detections and the alarm has index -1.
    """

    name = 'glt'

    def __init__(self, geometry: Geometry, noise_std: np.ndarray, params: DetectorParams) -> None:
        check_geometry(geometry)
        self.m = geometry.m
        r = per_sensor(noise_std, self.m, 'noise_std') ** 2
        u = geometry.basis  # (m-3, m)
        s_inv = np.linalg.inv((u * r) @ u.T)
        self._d = s_inv  # D = q S^-1 q
        g = s_inv @ u  # (m-3, m): columns g_i
        self._glr_num = g / np.sqrt(np.einsum('ki,ki->i', g, u))  # GLR_i = (q . col_i)^2
        self._u = u
        self.isolating = geometry.capability is Capability.ISOLATION
        self.threshold = float(params.glt_persistence)
        self.detection_threshold = chi_square.isf(1.0 / params.mtbf_samples, self.m - 3)

    def init_state(self, batch_shape: tuple[int, ...] = ()) -> StatState:
        return _stat_state(batch_shape, self.m, ())

    def step(self, state: StatState, parity: np.ndarray, k: int) -> np.ndarray:
        q = parity @ self._u.T
        detected = np.einsum('...i,ij,...j->...', q, self._d, q) > self.detection_threshold
        if self.isolating:
            hit = np.argmax(np.abs(q @ self._glr_num), axis=-1)[..., None] == np.arange(self.m)
            hit &= detected[..., None]
        else:
            hit = np.broadcast_to(detected[..., None], state.stat.shape)
        state.stat[...] = np.where(hit, state.stat + 1.0, 0.0)
        state.last_zero[~hit] = k
        state.k[...] = k
        return parity


class PX4Selector(_PerSensor):
    """
    PX4 EKF2 IMU selector as a peer baseline (EKF2_SEL_IMU_RAT / _ANG).

    For single-axis skewed gyros the analogue of |gyro_i - mean| is the LS residual
    |m_i - h_i^T w_LS| = |p_i|. Per epoch: e_i <- 0.95 e_i + 0.05 |p_i|, acc_i <- max(0,
    acc_i + (e_i - rate_threshold) dt), dt = min(1/sample_rate, 0.02); fault when acc_i
    reaches angle_threshold, the largest accumulator isolated. The statistic is acc (rad).

    A bias F on sensor k shows as V_kk F on its residual (F/2 on the dodecahedron), so
    the 7 deg/s default reacts to biases over 14 deg/s. PX4's defaults (7 deg/s, 15 deg)
    are sized for MEMS gyros on a drone: on navigation-grade gyros (noise ~1 deg/h) they
    detect only gross faults, which is the honest result of the comparison.
    """

    name = 'px4'

    def __init__(self, geometry: Geometry, noise_std: np.ndarray, params: DetectorParams) -> None:
        check_geometry(geometry)
        self.m = geometry.m
        self.isolating = geometry.capability is Capability.ISOLATION
        self.threshold = float(params.px4_angle_threshold)
        self.rate_threshold = float(params.px4_rate_threshold)
        self.dt = min(1.0 / params.sample_rate, 0.02)

    def init_state(self, batch_shape: tuple[int, ...] = ()) -> StatState:
        return _stat_state(batch_shape, self.m, (self.m,))

    def step(self, state: StatState, parity: np.ndarray, k: int) -> np.ndarray:
        e = state.aux
        e *= 0.95
        e += 0.05 * np.abs(parity)
        acc = state.stat
        acc += (e - self.rate_threshold) * self.dt
        np.maximum(acc, 0.0, out=acc)
        state.last_zero[acc == 0.0] = k
        state.k[...] = k
        return parity


@dataclass
class NikiforovState:
    """g (..., H, H): recursive LLR statistics g_{l,j}, H = 2m + 1 (0 = no fault)."""

    g: np.ndarray
    last_zero: np.ndarray  # (..., H): epoch g_{l,0} was last 0 (change-time estimate)
    k: np.ndarray


class Nikiforov:
    """
    Recursive multi-hypothesis change detection-isolation (Nikiforov, IEEE Trans. IT 41(1), 1995).

    On the whitened parity y = L^-1 U p (L L^T = U R U^T, y ~ N(0, I) under H0):
    H_0 no fault, H_l (l = 1..2m) a bias of +F_i or -F_i on sensor i (F_i =
    design_fault_ratio * noise_std_i), mean mu_l = +-F_i L^-1 U e_i. With a_l(y) =
    mu_l^T y - |mu_l|^2/2 (a_0 = 0), s_{l,j} = ln f_l/f_j = a_l - a_j and
    g_{l,j} <- max(0, g_{l,j} + s_{l,j}); stop at the first l with min_{j != l} g_{l,j}
    >= h and isolate the sensor of l.

    Threshold: h = ln(gamma), gamma = false_alarm_mtbf * sample_rate (epochs), Nikiforov's
    asymptotic choice (mean time to false alarm >= gamma as gamma -> inf; Lorden's
    martingale bound E_0[N] >= e^h for each g_{l,0} makes it conservative for one
    hypothesis, the union over 2m hypotheses takes at most ln(2m) of that margin;
    measured: 48 s between false alarms at a 60 s target, white noise, dodecahedron,
    2000 runs, i.e. within the factor 2 asked of the SPRT design). Per
    sensor statistic: max over the two signs of min_j g_{l,j}; onset: the last epoch the
    g_{l,0} of that sign was 0.

    Non-isolating geometry (4 sensors): all fault means lie on one line (y is a scalar)
    and two sensors with equal |V_ii| have identical hypotheses, whose g_{l,j} would
    stay 0 and block the stop. There the rule detects only: the hypothesis statistic is
    g_{l,0} (the 2m CUSUMs against no fault) and the alarm has index -1.
    """

    name = 'nikiforov'

    def __init__(self, geometry: Geometry, noise_std: np.ndarray, params: DetectorParams) -> None:
        check_geometry(geometry)
        m = self.m = geometry.m
        noise = per_sensor(noise_std, m, 'noise_std')
        u = geometry.basis
        chol = np.linalg.cholesky((u * noise**2) @ u.T)
        self._w = np.linalg.solve(chol, u)  # y = p @ W.T
        f = params.design_fault_ratio * noise
        signature = self._w * f  # (m-3, m): +F_i direction of sensor i in y
        mu = np.concatenate([np.zeros((1, m - 3)), signature.T, -signature.T])  # (H, m-3)
        self._mu_t = mu.T.copy()
        self._c = 0.5 * np.einsum('hk,hk->h', mu, mu)
        self._h = 2 * m + 1
        offdiag = ~np.eye(self._h, dtype=bool)
        self._offdiag = offdiag
        self.isolating = geometry.capability is Capability.ISOLATION
        self.threshold = float(math.log(params.mtbf_samples))

    def init_state(self, batch_shape: tuple[int, ...] = ()) -> NikiforovState:
        return NikiforovState(
            g=np.zeros((*batch_shape, self._h, self._h)),
            last_zero=np.full((*batch_shape, self._h), -1, dtype=np.int64),
            k=np.full(batch_shape, -1, dtype=np.int64),
        )

    def step(self, state: NikiforovState, parity: np.ndarray, k: int) -> np.ndarray:
        a = (parity @ self._w.T) @ self._mu_t - self._c  # (..., H)
        g = state.g
        g += a[..., :, None] - a[..., None, :]
        np.maximum(g, 0.0, out=g)
        state.last_zero[g[..., :, 0] == 0.0] = k
        state.k[...] = k
        return parity

    def _hyp_stat(self, state: NikiforovState) -> np.ndarray:
        """min_{j != l} g_{l,j} for l = 1..2m, (..., 2m)."""
        if not self.isolating:
            return state.g[..., 1:, 0]
        g = np.where(self._offdiag, state.g, np.inf)
        return g[..., 1:, :].min(axis=-1)

    def statistic(self, state: NikiforovState) -> np.ndarray:
        s = self._hyp_stat(state)
        return np.maximum(s[..., : self.m], s[..., self.m:])

    def alarm(self, state: NikiforovState) -> tuple[np.ndarray, np.ndarray]:
        return isolation_alarm(self.statistic(state), self.threshold, self.isolating)

    def onset(self, state: NikiforovState) -> np.ndarray:
        s = self._hyp_stat(state)
        lz = state.last_zero[..., 1:]
        return np.where(s[..., : self.m] >= s[..., self.m:], lz[..., : self.m], lz[..., self.m:])

    def clear(self, state: NikiforovState, mask: np.ndarray) -> None:
        state.g[mask] = 0.0
        state.last_zero[mask] = state.k[mask][..., None]


def _designed_threshold(
    params: DetectorParams, geometry: Geometry, noise_std: np.ndarray
) -> float:
    """
    B from core/threshold.py, memoised.

    A design costs ~1 s, and reconfiguration or a Monte Carlo asks for the same few (geometry,
    noise, target) designs again.
    """
    return _design_cached(
        params.design_fault_ratio,
        geometry.axes.tobytes(),
        geometry.m,
        tuple(map(float, noise_std)),
        params.sample_rate,
        params.false_alarm_mtbf,
        params.threshold_method,
    )


@functools.lru_cache(maxsize=64)
def _design_cached(ratio, axes, m, noise, rate, mtbf, method) -> float:
    from .threshold import design_b  # only the SPRT methods need it

    geometry = Geometry(axes=np.frombuffer(axes).reshape(m, 3))
    return design_b(ratio, geometry, np.array(noise), rate, mtbf, method=method)


def make_detector(
    params: DetectorParams | str, geometry: Geometry, noise_std: float | np.ndarray
) -> Detector:
    """
    Return the detector ``params.method`` for ``geometry`` (a method name uses the defaults).

    ``params.threshold`` overrides the designed SPRT threshold B (advanced, modified);
    the other methods derive theirs from false_alarm_mtbf as their docstrings say.
    """
    if isinstance(params, str):
        params = DetectorParams(method=params)
    elif params.method not in METHODS:  # a params object built around __post_init__
        raise ValueError(
            f"method: unknown {params.method!r}, expected one of {', '.join(METHODS)}"
        )
    noise = per_sensor(noise_std, geometry.m, 'noise_std')
    if params.method in ('advanced', 'modified'):
        b = (
            params.threshold
            if params.threshold is not None
            else _designed_threshold(params, geometry, noise)
        )
        return ParitySPRT(
            geometry, noise, params.design_fault_ratio, b, controlled=params.method == 'advanced'
        )
    cls = {'glt': GLT, 'px4': PX4Selector, 'nikiforov': Nikiforov}[params.method]
    return cls(geometry, noise, params)
