"""
Threshold design for the Modified SPRT / CUSUM on the folded parity, eqs. (4)-(7).

Normalised form: z = p_i / sigma_p,i ~ N(mu, 1), alpha = a1 / sigma_p,i. The LLR
increment (4) is (a1 / sigma_p^2)(|p_i| - a1/2) = alpha (|z| - alpha/2), and the
Modified SPRT (5)-(6) is the CUSUM S_k = max(0, S_{k-1} + alpha (|z_k| - alpha/2)) with
an alarm when S_k >= B. Run lengths are in samples.
"""
from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import brentq
from scipy.special import log_ndtr, ndtr

from .geometry import Geometry

#: 2 E|z| under H0 = 2 sqrt(2/pi): for alpha <= this the increment's mean is >= 0 with no fault.
MIN_ALPHA = 2.0 * math.sqrt(2.0 / math.pi)

#: Smallest threshold threshold_for_arl returns, and its tolerance on ln ARL.
B_MIN = 1e-9
LOG_TOL = 1e-5

#: Longest in-control ARL (samples) a design may ask for: the Brook & Evans chain meets
#: 1e13 within 2e-4 and fails beyond ~1e14 (ln ARL no longer resolved in double
#: precision: B came out at 35.4 for any target from 1e15 on, silently short of it).
MAX_TARGET_ARL = 1e13
#: threshold designs: the run length of the CUSUM actually run, or the paper's eq. (7)
THRESHOLD_METHODS = ('arl', 'eq7')

#: Siegmund's correction of the threshold for the overshoot of a Gaussian random walk.
SIEGMUND_RHO = 1.166


#: The context every root-find of threshold_for_arl runs its chains in. The chain's LAPACK solve
#: gives other last bits on 2 BLAS threads than on 1 (B moves by ~1e-7 relative), so the
#: package's faces set it to one BLAS thread (redundant_imu_fdi/blas.py: pin_designs) and a bag
#: gives the same B on any machine; here a no-op (the core imports nothing but numpy and scipy).
ROOT_CONTEXT: Callable[[], AbstractContextManager] = nullcontext


class ThresholdDesignError(ValueError):
    """A design that cannot control false alarms."""


def _check_alpha(alpha: float) -> float:
    alpha = float(alpha)
    if not math.isfinite(alpha) or alpha <= MIN_ALPHA:
        raise ThresholdDesignError(
            f'alpha: a1/sigma_p = {alpha:.4g} <= {MIN_ALPHA:.4f}: with the folded parity '
            f'E|p_i| = 0.798 sigma_p > a1/2 under no fault, so the LLR increment has a '
            f'positive mean and the CUSUM drifts upward with no fault (false alarms at a '
            f'rate no threshold controls); choose a larger design fault'
        )
    return alpha


def _ndtr_diff(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Phi(hi) - Phi(lo) without cancellation in the upper tail."""
    upper = lo > 0.0
    return np.where(upper, ndtr(-lo) - ndtr(-hi), ndtr(hi) - ndtr(lo))


def _folded_cdf_diff(lo: np.ndarray, hi: np.ndarray, mu: float) -> np.ndarray:
    """P(lo <= |z| < hi), z ~ N(mu, 1), for 0 <= lo <= hi (element-wise)."""
    return _ndtr_diff(lo - mu, hi - mu) + _ndtr_diff(-hi - mu, -lo - mu)


def _arl_chain(alpha: float, threshold: float, mu: float, n: int) -> float:
    """
    Brook & Evans (1972) Markov chain with n states on [0, B).

    State 0 is [0, w/2) (it holds the atom at 0), state j is [(j - 1/2) w, (j + 1/2) w),
    w = B / (n - 1/2), each represented by its centre j w; transitions from the exact
    folded-normal CDF. The chain is Toeplitz apart from the column of state 0.
    """
    w = threshold / (n - 0.5)
    k = alpha / 2.0
    # In |z| units the statistic S/alpha moves by |z| - k: from centre i to state j
    # needs |z| in [k + (j - i - 1/2) w, k + (j - i + 1/2) w).
    d = np.arange(-(n - 1), n)
    lo = np.maximum(k + (d - 0.5) * w / alpha, 0.0)
    hi = np.maximum(k + (d + 0.5) * w / alpha, 0.0)
    q = _folded_cdf_diff(lo, hi, mu)  # q[d + n - 1]
    idx = np.arange(n)
    qm = q[(idx[None, :] - idx[:, None]) + n - 1]
    # to state 0: |z| < k + (1/2 - i) w
    qm[:, 0] = _folded_cdf_diff(np.zeros(n), np.maximum(k + (0.5 - idx) * w / alpha, 0.0), mu)
    a = -qm
    a[idx, idx] += 1.0
    try:
        return float(np.linalg.solve(a, np.ones(n))[0])
    except np.linalg.LinAlgError:  # the chain never leaves [0, B) in double precision
        return math.inf


def arl(alpha: float, threshold: float, mu: float = 0.0, n_states: int = 200) -> float:
    """
    Average run length (samples, start at S = 0) of the folded-|z| CUSUM.

    Brook & Evans chain with n_states and 2 n_states, Richardson-extrapolated (the chain's
    error is O(1/n^2)); <= 1e-4 relative for alpha in [2, 8] and ARLs of 1e2..1e11 at
    the default (test_threshold checks it against a 4x finer chain and a simulation).
    Close to MIN_ALPHA (alpha < 2) with long ARLs (B/alpha > ~30) the chain converges
    erratically (+-50 % at alpha = 1.7, ARL 1e11: the jump of the folded density at
    |z| = 0 is not aligned with the grid); such designs are near-useless anyway.
    Returns inf beyond 1e15, which the chain does not resolve in double precision.
    ``mu`` is the parity mean in sigma_p units (0 = no fault). No MIN_ALPHA check here:
    the ARL is defined for any alpha > 0 (use it to show what a bad design does).
    """
    alpha, threshold = float(alpha), float(threshold)
    if not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(f'alpha: must be finite and > 0, got {alpha!r}')
    if not (math.isfinite(threshold) and threshold >= 0):
        raise ValueError(f'threshold: must be finite and >= 0, got {threshold!r}')
    if threshold == 0.0:
        return 1.0  # S_1 >= 0 always
    l1 = _arl_chain(alpha, threshold, mu, n_states)
    l2 = _arl_chain(alpha, threshold, mu, 2 * n_states)
    if not (0.0 < l1 < 1e15 and 0.0 < l2 < 1e15):
        return math.inf  # beyond what the chain resolves in double precision
    return (4.0 * l2 - l1) / 3.0


def folded_moments(mu: float = 0.0) -> tuple[float, float]:
    """Mean and variance of |z|, z ~ N(mu, 1)."""
    mean = math.sqrt(2.0 / math.pi) * math.exp(-0.5 * mu * mu) + mu * (
        1.0 - 2.0 * float(ndtr(-mu))
    )
    return mean, 1.0 + mu * mu - mean * mean


def _log_mgf(theta: float, alpha: float, mu: float) -> float:
    """Ln E exp(theta alpha (|z| - alpha/2)), z ~ N(mu, 1)."""
    s = theta * alpha
    return (-theta * alpha * alpha / 2.0 + s * s / 2.0
            + float(np.logaddexp(s * mu + log_ndtr(mu + s), -s * mu + log_ndtr(s - mu))))


def _tilt(alpha: float, mu: float, mean: float) -> float:
    """Return the root theta != 0 of E exp(theta X) = 1 (sign opposite to E X)."""
    sign = 1.0 if mean < 0.0 else -1.0
    edge = sign
    while _log_mgf(edge, alpha, mu) < 0.0:
        edge *= 2.0
    lo, hi = sorted((1e-9 * edge, edge))
    return float(brentq(_log_mgf, lo, hi, args=(alpha, mu), xtol=1e-12))


def siegmund_arl(alpha: float, threshold: float, mu: float = 0.0, method: str = 'tilt') -> float:
    """
    Siegmund's (1985) ARL approximation, a cross-check of :func:`arl`.

    ARL = (exp(theta b) - theta b - 1) / (theta |E X|), b = B + 1.166 std(X), X the
    increment alpha(|z| - alpha/2) and theta != 0 the root of E exp(theta X) = 1. For
    Gaussian X, theta = -2 E X / var X and this is the standardised formula
    (exp(-2 D b) + 2 D b - 1) / (2 D^2) of the note.

    method="moments": X replaced by a Gaussian of the same mean and variance (the
    textbook form). The folded increment is bounded below and its upper tail is not
    that Gaussian's, so theta is wrong (1.72 instead of 0.92 at alpha = 4.24) and the
    ARL is overestimated by orders of magnitude for the design range alpha ~ 4; it is
    only usable close to MIN_ALPHA. method="tilt" (default): the exact theta of the
    folded increment, so only the 1.166 std overshoot correction is Gaussian; within
    a factor ~5 of the Markov chain for alpha <= 4.3 and ARL >= 1e3, and for alpha <= 6
    and ARL >= 1e6 (test_threshold); worse for larger alpha at short ARLs, where the
    Gaussian overshoot correction is wrong.
    Under a fault (positive drift) theta < 0 and the same formula gives the delay.
    """
    if method not in ('tilt', 'moments'):
        raise ValueError(f'method: {method!r} is not one of tilt, moments')
    mean_z, var_z = folded_moments(mu)
    mean = alpha * (mean_z - alpha / 2.0)
    std = alpha * math.sqrt(var_z)
    b = threshold + SIEGMUND_RHO * std
    if abs(mean) < 1e-12 * std:
        return (b / std) ** 2
    theta = -2.0 * mean / (std * std) if method == 'moments' else _tilt(alpha, mu, mean)
    tb = theta * b
    return (math.expm1(tb) - tb) / abs(theta * mean)


def threshold_for_arl(
    alpha: float, target_arl_samples: float, guess: float | None = None
) -> float:
    """
    B such that arl(alpha, B) = target (in-control ARL, samples); refuses alpha <= MIN_ALPHA.

    ``guess``: a starting B (e.g. the root for a nearby alpha), saves chain evaluations.
    """
    alpha = _check_alpha(alpha)
    target = float(target_arl_samples)
    if not (math.isfinite(target) and target > 1.0):
        raise ValueError(f'target_arl_samples: must be finite and > 1, got {target!r}')
    if target > MAX_TARGET_ARL:
        raise ThresholdDesignError(
            f'target_arl_samples: {target:.3g} samples is beyond {MAX_TARGET_ARL:.0e}, '
            'the longest run length the ARL chain resolves'
        )
    with ROOT_CONTEXT():
        return _root(alpha, target, guess)


def _root(alpha: float, target: float, guess: float | None) -> float:
    """threshold_for_arl's root-find, its arguments checked."""
    log_target = math.log(target)

    def f(b: float) -> float:
        return math.log(arl(alpha, b)) - log_target

    # For large alpha even B -> 0+ needs one sample with |z| > alpha/2: the ARL cannot
    # be brought below 1 / P(|z| > alpha/2). Then the smallest B is returned (the
    # design is safer than asked; ThresholdDesign reports the ARL it really gives).
    # B -> 0+: the first positive increment alarms, ARL = 1 / P(|z| > alpha/2).
    # P(|z| > alpha/2) = 2 Phi(-alpha/2), in logs: it underflows to 0 from alpha ~ 77
    if -(math.log(2.0) + float(log_ndtr(-alpha / 2.0))) >= log_target:
        return B_MIN
    # ln ARL is close to linear in B (slope theta): secant from ln(target)/theta, a
    # handful of chain evaluations; bracketed Brent as the fallback.
    if guess is not None and guess > 10.0 * B_MIN:
        b0, b1 = float(guess), float(guess) * 1.001
    else:
        b0 = max(log_target / _tilt(alpha, 0.0, -1.0), 10.0 * B_MIN)
        b1 = b0 * 1.05
    f0, f1 = f(b0), f(b1)
    for _ in range(10):
        if abs(f1) < LOG_TOL or f1 == f0:
            break
        b0, b1, f0 = b1, max(b1 - f1 * (b1 - b0) / (f1 - f0), 0.5 * b1), f1
        f1 = f(b1)
    if abs(f1) < LOG_TOL:
        return float(b1)
    hi = 1.0
    while f(hi) < 0.0:
        hi *= 2.0
        if hi > 1e4:
            raise ThresholdDesignError(f'target_arl_samples: {target:.3g} not reached by B <= 1e4')
    return float(brentq(f, B_MIN, hi, xtol=1e-9, rtol=1e-7))


def threshold_eq7(a1: float, sigma: float, mtbf_s: float, sample_rate: float) -> float:
    """
    Eq. (7) as the paper writes it: B = ln( a1^2 / (2 sigma^2) * T ).

    Reading: the extracted text of (7) holds ln, a1 squared over 2 sigma^2, a product
    with T, "the guaranteed time that no false alarm occurs". The LLR (4) counts samples,
    so T is taken in samples: T = mtbf_s * sample_rate. ``sigma`` is the parity
    component's std sigma_p (the variance that belongs in (4)).

    The paper's B = 5.0813 (T = 3 years, 50 Hz, "1 % false-alarm probability") is not
    reproduced: with its 10-sigma design fault on the dodecahedron (a1 = 5 sigma,
    sigma_p = 0.707 sigma, so a1^2 / (2 sigma_p^2) = 25) this gives
    ln(25 * 4.73e9) = 25.5; no choice of T's unit makes 5.0813 with a1 of a few sigma.
    """
    for name, v in (
        ('a1', a1),
        ('sigma', sigma),
        ('mtbf_s', mtbf_s),
        ('sample_rate', sample_rate),
    ):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f'{name}: must be finite and > 0, got {v!r}')
    return math.log(a1 * a1 / (2.0 * sigma * sigma) * mtbf_s * sample_rate)


def detection_delay_arl(alpha: float, threshold: float, mu: float) -> float:
    """
    ARL (samples) under a fault whose parity mean is mu sigma_p, CUSUM started at 0.

    Starting at 0 is the worst case of the CUSUM (Lorden's delay), so this is the
    conservative detection delay, counted from the first faulty sample.
    """
    return arl(alpha, threshold, mu)


def kl_information(fault: float, noise_std: float, v_kk: float) -> float:
    """Kullback-Leibler information per sample of a bias F on sensor k: F^2 V_kk / (2 sigma^2)."""
    return fault * fault * v_kk / (2.0 * noise_std * noise_std)


def lorden_bound(gamma_samples: float, info_per_sample: float) -> float:
    """Lorden's (1971) lower bound on the worst mean detection delay: ln(gamma) / I samples."""
    return math.log(gamma_samples) / info_per_sample


#: design_threshold groups alphas equal to this many decimals.
ALPHA_DECIMALS = 4


#: threshold_for_arl's roots by (alpha, target): a caller may load roots it kept from an
#: earlier process (redundant_imu_fdi/threshold_cache.py), the same function's results
KNOWN_ROOTS: dict[tuple[float, float], float] = {}


def known_root(alpha: float, target: float) -> float:
    """threshold_for_arl(alpha, target) from KNOWN_ROOTS if there, else found and kept in it."""
    b = KNOWN_ROOTS.get((alpha, target))
    if b is None:
        b = KNOWN_ROOTS[(alpha, target)] = threshold_for_arl(alpha, target)
    return b


@lru_cache(maxsize=256)
def _cached_threshold(alpha: float, target: float) -> float:
    return known_root(alpha, target)


@dataclass(frozen=True)
class ThresholdDesign:
    """Result of :func:`design_threshold`; run lengths in samples, times in s."""

    alpha: tuple[float, ...]  # a1_i / sigma_p,i per sensor
    threshold: float  # B in force (by ``method``)
    threshold_arl: float
    threshold_eq7: float
    method: str  # "arl" | "eq7"
    mtbf_system_s: float
    mtbf_sensor_s: float  # per-sensor target = m * system target (union bound)
    arl_sensor_samples: float  # shortest per-sensor in-control ARL at the B in force
    false_alarms_per_hour_system: float  # sum over sensors of 1/ARL at the B in force


def design_threshold(
    design_fault_ratio: float,
    geometry: Geometry,
    noise_std: Sequence[float] | np.ndarray,
    sample_rate: float,
    mtbf_system_s: float,
    method: str = 'arl',
) -> ThresholdDesign:
    """
    One B for all sensors from a design fault F_i = ratio * noise_std_i.

    a1_i = F_i V_ii (the parity mean of that fault), sigma_p,i from the geometry,
    alpha_i = a1_i / sigma_p,i. A system false alarm is the first of the m sensors'
    alarms, so each sensor gets m times the system's mean time between false alarms
    (union bound). This is conservative: the correlation of the parity components and
    the controlled parity (22)-(24), which holds all but the largest component at zero
    increment, only lengthen the system's run length. B = max_i threshold_for_arl.
    """
    b, b_arl, b_eq7, alpha, keys, mtbf_sensor = _design_b(
        design_fault_ratio, geometry, noise_std, sample_rate, mtbf_system_s, method
    )
    arl_at_b = {key: arl(key, b) for key in keys}
    arls = np.array([arl_at_b[round(float(al), ALPHA_DECIMALS)] for al in alpha])
    return ThresholdDesign(
        alpha=tuple(float(a) for a in alpha),
        threshold=float(b),
        threshold_arl=float(b_arl),
        threshold_eq7=float(b_eq7),
        method=method,
        mtbf_system_s=float(mtbf_system_s),
        mtbf_sensor_s=float(mtbf_sensor),
        arl_sensor_samples=float(arls.min()),
        false_alarms_per_hour_system=float(3600.0 * sample_rate * np.sum(1.0 / arls)),
    )


def design_b(
    design_fault_ratio: float,
    geometry: Geometry,
    noise_std: Sequence[float] | np.ndarray,
    sample_rate: float,
    mtbf_system_s: float,
    method: str = 'arl',
) -> float:
    """
    design_threshold(...).threshold without the ARLs at B it reports (the detector needs B only.

    The same B). "eq7" runs no chain: it needs none (a reconfiguration on eq. 7 never waits).
    """
    return float(_design_b(design_fault_ratio, geometry, noise_std, sample_rate, mtbf_system_s,
                           method, need_arl=method == 'arl')[0])


def threshold_bound(alpha: float, target_arl_samples: float) -> float:
    """
    Return a B never below threshold_for_arl(alpha, target): ln(target) / theta, in microseconds.

    theta > 0 is the root of E exp(theta X) = 1 of the in-control increment X = alpha (|z| -
    alpha/2). Proof: exp(theta W_n) of the random walk W started at 0 is a martingale of mean 1,
    so one excursion of the CUSUM from 0 reaches B with probability <= exp(-theta B) (Ville's
    inequality); every excursion lasts >= 1 sample, so ARL(B) >= exp(theta B) (Lorden 1971). At
    B' = ln(target) / theta, ARL(B') >= target = ARL(B_exact), and the ARL grows with B: B' >=
    B_exact. The margin is the overshoot and the excursions' length the exact design accounts
    for (test_threshold: 2-6 over the project's geometries), so the bound is conservative, never
    unsafe: a fault takes longer to reach it, no false alarm comes sooner.
    """
    alpha = _check_alpha(alpha)
    target = float(target_arl_samples)
    if not (math.isfinite(target) and target > 1.0):
        raise ValueError(f'target_arl_samples: must be finite and > 1, got {target!r}')
    return math.log(target) / _tilt(alpha, 0.0, -1.0)


def design_keys(
    design_fault_ratio: float,
    geometry: Geometry,
    noise_std: Sequence[float] | np.ndarray,
    sample_rate: float,
    mtbf_system_s: float,
) -> tuple[tuple[float, ...], float]:
    """Return the (alpha keys, target) whose threshold_for_arl roots an "arl" design takes."""
    _, _, _, _, keys, mtbf_sensor = _design_b(
        design_fault_ratio, geometry, noise_std, sample_rate, mtbf_system_s, 'keys'
    )
    return tuple(keys), mtbf_sensor * sample_rate


def known_design_b(
    design_fault_ratio: float,
    geometry: Geometry,
    noise_std: Sequence[float] | np.ndarray,
    sample_rate: float,
    mtbf_system_s: float,
) -> float | None:
    """design_b(..., "arl") if every root it needs is known (KNOWN_ROOTS), else None; no chain."""
    return known_b(*design_keys(design_fault_ratio, geometry, noise_std, sample_rate,
                                mtbf_system_s))


def known_b(keys: Sequence[float], target: float) -> float | None:
    """Return the design of design_keys' ``keys`` and ``target`` from KNOWN_ROOTS, else None."""
    roots = [KNOWN_ROOTS.get((key, target)) for key in keys]
    return None if any(b is None for b in roots) else float(max(roots))


def bound_design_b(
    design_fault_ratio: float,
    geometry: Geometry,
    noise_std: Sequence[float] | np.ndarray,
    sample_rate: float,
    mtbf_system_s: float,
) -> float:
    """Return the "arl" design with threshold_bound for each root: never below design_b's."""
    return bound_b(*design_keys(design_fault_ratio, geometry, noise_std, sample_rate,
                                mtbf_system_s))


def bound_b(keys: Sequence[float], target: float) -> float:
    """Return the bound design of design_keys' ``keys`` and ``target`` (threshold_bound each)."""
    return float(max(threshold_bound(key, target) for key in keys))


def _design_b(design_fault_ratio, geometry, noise_std, sample_rate, mtbf_system_s, method,
              need_arl: bool = True):
    """B in force, B arl, B eq7, alphas, their keys, per-sensor MTBF; method "keys": no roots."""
    if method not in (*THRESHOLD_METHODS, 'keys'):
        raise ValueError(f'threshold_method: {method!r} is not one of arl, eq7')
    for name, v in (('design_fault_ratio', design_fault_ratio), ('sample_rate', sample_rate),
                    ('false_alarm_mtbf', mtbf_system_s)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f'{name}: must be finite and > 0, got {v!r}')
    m = geometry.m
    noise = np.broadcast_to(np.asarray(noise_std, dtype=float), (m,))
    v_ii = np.diag(geometry.projector)
    a1 = design_fault_ratio * noise * v_ii
    sigma_p = geometry.parity_std(noise)
    alpha = a1 / sigma_p
    bad = np.flatnonzero(alpha <= MIN_ALPHA)
    if bad.size:
        i = int(bad[0])
        try:
            _check_alpha(alpha[i])
        except ThresholdDesignError as e:
            raise ThresholdDesignError(f'design_fault_ratio: sensor {i}: {e}') from None
    mtbf_sensor = m * mtbf_system_s
    target = mtbf_sensor * sample_rate
    if target > MAX_TARGET_ARL:
        raise ThresholdDesignError(
            f'false_alarm_mtbf: {mtbf_system_s:.4g} s asks each of the {m} sensors for a run '
            f'length of {target:.3g} samples at {sample_rate:g} Hz, beyond the '
            f'{MAX_TARGET_ARL:.0e} the ARL design resolves (at most '
            f'{MAX_TARGET_ARL / (m * sample_rate):.4g} s here)'
        )
    # alphas equal to 1e-4 (the 4-decimal axes of Fig. 3 make the dodecahedron's differ
    # by ~3e-5) share one root: B moves by ~1e-4 per 1e-4 of alpha, and a reconfiguration
    # then costs one or two chain root-finds instead of m.
    keys = sorted({round(float(al), ALPHA_DECIMALS) for al in alpha})
    if method == 'keys':
        return math.nan, math.nan, math.nan, alpha, keys, mtbf_sensor
    b_arl = max(_cached_threshold(key, target) for key in keys) if need_arl else math.nan
    b_eq7 = max(threshold_eq7(a, s, mtbf_system_s, sample_rate) for a, s in zip(a1, sigma_p))
    b = b_arl if method == 'arl' else b_eq7
    return b, b_arl, b_eq7, alpha, keys, mtbf_sensor
