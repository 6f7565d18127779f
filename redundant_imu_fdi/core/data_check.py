"""
The data checked against the parameters: each sensor's rate from its stamps, its axis from data.

Rate. Each channel's period is the median of its positive stamp steps over its first RATE_SAMPLES
samples (a median: a dropped sample, a duplicate or jitter does not move it). A rate off the
configured ``sample_rate`` by more than RATE_WARN (10 %) is a WARN naming the parameter, the
configured and the measured value, off by RATE_REFUSE (2x) or more an ERROR. When the channels'
median rate is that far off, sample_rate itself is wrong and the pipeline refuses to monitor: the
assembler would reject most samples (``late``, ``rate``) or leave most epochs incomplete, and
every decision would rest on a fraction of the data. A single channel that far off while the
others fit is an ERROR naming it, not a refusal: the assembler decimates an over-rate channel
(its extra samples rejected, counted ``rate``), and the others keep the epochs going.

Mounting. Over calibration the measurement of channel i is m_i = h_i . w + p_i exactly (w = H^+ m,
p = V m: H H^+ + V = I), so a least-squares fit of m_i against the fused rate w with an intercept
gives the axis the data show: h_i + g_i, g_i the slope of p_i on w (the KF's row X_i of V H*_m).
Only directions of w the calibration excited are fitted: an eigen-direction of cov(w) counts if
its rms rate is at least EXCITATION (3) times the largest residual noise and its slope's standard
error is below SLOPE_SE (0.5 deg: ten of them fit inside the 5 deg threshold). The fit is of p on
w, whose noises are independent (orthogonal projections of equal noise), so the noise of w only
shrinks the small slope g_i itself (by 1 / (1 + 1/9) at most: 10 % of a 5 deg error); the
axes' other components are taken as configured, so what is reported is never larger than what the
data show, and nothing is reported from a calibration at rest. A rotation of the whole array, or a
scale common to all channels, lies in range(H) and is invisible: it does not change the parity.

Which channel. The fit's deviations G (m x 3, rows g_i) lie in the parity space: an axis error
D (rows d_i) of the true axes shows as G = V D, in the frame of the configured fused rate (the
fused rate itself is pulled by the wrong axis). One wrong channel j (D = e_j d^T) gives
G = V e_j d^T / (1 + d . c_j), c_j = column j of H^+ (Sherman-Morrison on the fused rate's
A = H^+ H_true = I + c_j d^T): column j of V times d; every channel moves, channel j by V_jj d
(half of it on the dodecahedron). So the fit first asks whether one channel explains G:
d'_j = G^T V e_j / V_jj for each j, and if the best one leaves less than SINGLE_RESIDUAL (25 %) of
|G| (rms) unexplained, that channel alone is off, by d = d' / (1 - d' . c_j) (its full error,
exact for any size: a sign flip reads as 180 deg), and the others are as configured. Otherwise
(several channels off, a whole wrong sensor_axes) each channel is reported with g_i, the
error the parity sees.

Thresholds: an axis more than AXIS_WARN_DEG (5 deg) off is a WARN, more than AXIS_ERROR_DEG (15
deg) an ERROR; a scale (|measured axis| / |configured|) off by more than SCALE_WARN (10 %) a WARN,
by more than SCALE_ERROR (25 %) an ERROR. Why 5 deg: healthy arrays sit well inside it (MEMS
boards and co-aligned Xsens DOTs: 1-2 deg), and the modified parity learns such misalignments in
calibration; beyond it the parity carries sin(angle) |w| of the motion, 0.09 |w| at 5 deg, 0.26
|w| at 15 deg (the noise estimates and the threshold then follow the motion, not the sensors: a
wrong sensor_axes hides faults).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

#: samples per channel the rate is measured over (enough for a median of the steps, few enough
#: that the verdict comes within the first second at 50 Hz or more)
RATE_SAMPLES = 32
#: relative rate difference reported (WARN); the ratio at or beyond which monitoring is refused
RATE_WARN = 0.10
RATE_REFUSE = 2.0
#: the mounting fit's excitation: rms rate per fitted direction / residual noise
EXCITATION = 3.0
#: largest standard error (rad) of a fitted slope component kept
SLOPE_SE = math.radians(0.5)
AXIS_WARN_DEG = 5.0
AXIS_ERROR_DEG = 15.0
SCALE_WARN = 0.10
SCALE_ERROR = 0.25
#: one channel explains the fit when what it leaves is below this fraction of |G|
SINGLE_RESIDUAL = 0.25
#: fewest epochs a mounting fit is made from
MIN_FIT_EPOCHS = 50
#: the parameter that holds the axes of each kind of sensor
AXES_PARAMETER = {'gyro': 'sensor_axes', 'accel': 'accel_axes'}


@dataclass(frozen=True)
class Finding:
    """One disagreement between the parameters and the data."""

    level: str  # 'warn' | 'error'
    parameter: str
    sensors: tuple[str, ...]
    configured: object
    measured: object
    message: str

    def as_dict(self) -> dict:
        return {'level': self.level, 'parameter': self.parameter, 'sensors': list(self.sensors),
                'configured': self.configured, 'measured': self.measured,
                'message': self.message}


class RateMeter:
    """Each channel's sample rate from its first RATE_SAMPLES stamps (module docstring)."""

    def __init__(self, n: int, samples: int = RATE_SAMPLES) -> None:
        self.n = int(n)
        self.samples = int(samples)
        self._stamps = [np.empty(self.samples) for _ in range(self.n)]
        self._count = np.zeros(self.n, dtype=np.intp)
        self.full = self.n == 0

    def add(self, channel: int, stamp: float) -> None:
        """One sample's stamp (the channel's index in config order)."""
        k = self._count[channel]
        if k < self.samples:
            self._stamps[channel][k] = stamp
            self._count[channel] = k + 1
            if k + 1 == self.samples:
                self.full = bool(np.all(self._count >= self.samples))

    def add_block(self, channels: np.ndarray, stamps: np.ndarray) -> None:
        """Many samples at once, in arrival order."""
        channels = np.asarray(channels, dtype=np.intp)
        stamps = np.asarray(stamps, dtype=float)
        for c in np.unique(channels):
            k = int(self._count[c])
            if k >= self.samples:
                continue
            take = stamps[channels == c][: self.samples - k]
            self._stamps[c][k:k + take.size] = take
            self._count[c] = k + take.size
        self.full = bool(np.all(self._count >= self.samples))

    def rates(self) -> np.ndarray:
        """Hz per channel; NaN where fewer than 4 positive steps came."""
        out = np.full(self.n, np.nan)
        for c in range(self.n):
            s = self._stamps[c][: self._count[c]]
            d = np.diff(s[np.isfinite(s) & (s > 0)])
            d = d[d > 0]
            if d.size >= 4:
                out[c] = 1.0 / float(np.median(d))
        return out


def rate_findings(names: tuple[str, ...], configured: float,
                  measured: np.ndarray) -> tuple[list[Finding], str]:
    """
    Judge the measured rates: the findings, and the reason to refuse to monitor ('' if none).

    Channels at one rate are named together: one finding per distinct measured rate (to 1 %).
    """
    measured = np.asarray(measured, float)
    groups: dict[float, list[str]] = {}
    for name, r in zip(names, measured):
        if math.isfinite(r) and abs(r / configured - 1.0) > RATE_WARN:
            key = next((k for k in groups if abs(r / k - 1.0) < 0.01), float(r))
            groups.setdefault(key, []).append(name)
    finite = measured[np.isfinite(measured)]
    median = float(np.median(finite)) / configured if finite.size else 1.0
    wrong = max(median, 1.0 / median) >= RATE_REFUSE  # sample_rate itself does not fit
    findings, refuse = [], []
    for rate, who in groups.items():
        ratio = rate / configured
        off = ratio if ratio >= 1 else 1.0 / ratio
        level = 'error' if off >= RATE_REFUSE else 'warn'
        text = (f'sample_rate: {configured:g} Hz configured, the data of {_names(who)} arrive at '
                f'{rate:.4g} Hz (measured from their stamps; {ratio:.3g}x)')
        if level == 'error' and wrong:
            text += f'; set sample_rate: {rate:.4g}'
            refuse.append(text)
        elif level == 'error':
            text += (': the others fit; its extra samples are rejected (rate)' if ratio > 1
                     else ': the others fit; the epochs without it are incomplete')
        findings.append(Finding(level, 'sample_rate', tuple(who), float(configured),
                                round(float(rate), 3), text))
    reason = ''
    if refuse:
        reason = ('not monitoring: the rate is off by 2x or more, most samples would be rejected; '
                  + '; '.join(refuse))
    return findings, reason


@dataclass(frozen=True)
class MountingFit:
    """The axes the calibration data show (module docstring)."""

    measured: np.ndarray  # (m, 3) sensor units per unit of fused value (norm = the scale)
    angle_deg: np.ndarray  # (m,) between measured and configured
    scale: np.ndarray  # (m,) |measured| / |configured|
    directions: int  # excited directions fitted (0: the check measured nothing)


def mounting_fit(parity: np.ndarray, fused: np.ndarray, axes: np.ndarray) -> MountingFit | None:
    """
    Fit each channel against the fused value over calibration (module docstring).

    ``parity`` (n, m) and ``fused`` (n, 3) of the same complete epochs, ``axes`` (m, 3) the
    configured ones of those channels. None with fewer than MIN_FIT_EPOCHS epochs.
    """
    p = np.asarray(parity, float)
    w = np.asarray(fused, float)
    axes = np.asarray(axes, float)
    ok = np.isfinite(p).all(axis=1) & np.isfinite(w).all(axis=1)
    p, w = p[ok], w[ok]
    n = p.shape[0]
    if n < MIN_FIT_EPOCHS:
        return None
    wc = w - w.mean(axis=0)
    pc = p - p.mean(axis=0)
    cov = wc.T @ wc / n
    lam, q = np.linalg.eigh(cov)
    z = wc @ q  # rates along the eigen-directions
    with np.errstate(divide='ignore', invalid='ignore'):
        g_z = np.where(lam[:, None] > 0, (z.T @ pc) / (n * lam[:, None]), 0.0)  # (3, m)
    resid = pc - z @ g_z
    noise = float(np.sqrt(np.max(np.mean(resid**2, axis=0))))
    keep = (lam > (EXCITATION * noise) ** 2) & (noise / np.sqrt(n * np.maximum(lam, 1e-300))
                                                < SLOPE_SE)
    g = (q[:, keep] @ g_z[keep]).T  # (m, 3): the slopes in the body frame, excited only
    measured = axes + _attributed(g, axes)
    na, nm = np.linalg.norm(axes, axis=1), np.linalg.norm(measured, axis=1)
    cos = np.einsum('ij,ij->i', axes, measured) / np.maximum(na * nm, 1e-300)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return MountingFit(measured, angle, nm / np.maximum(na, 1e-300), int(keep.sum()))


def _attributed(g: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Return the axis errors D behind the fit's deviations G = V D (module doc: Which channel)."""
    total = float(np.linalg.norm(g))
    m = axes.shape[0]
    if total == 0.0 or m < 4:
        return g
    pinv = np.linalg.solve(axes.T @ axes, axes.T)
    v = np.eye(m) - axes @ pinv
    best, best_r = None, math.inf
    for j in range(m):
        if v[j, j] < 1e-9:  # a channel the parity cannot see (no redundancy for it)
            continue
        d = v[:, j] @ g / v[j, j]
        r = float(np.linalg.norm(g - np.outer(v[:, j], d)))
        if r < best_r:
            best, best_r = (j, d), r
    if best is None or best_r > SINGLE_RESIDUAL * total:
        return g
    j, d = best
    denom = 1.0 - float(d @ pinv[:, j])
    out = np.zeros_like(g)
    out[j] = d / denom if denom > 1e-3 else d
    return out


def mounting_findings(names: tuple[str, ...], kind: str, axes: np.ndarray,
                      fit: MountingFit | None) -> list[Finding]:
    """One finding per channel whose axis or scale is off by more than the thresholds."""
    if fit is None or fit.directions == 0:
        return []
    param = AXES_PARAMETER.get(kind, 'sensor_axes')
    out = []
    for name, a, h, ang, sc in zip(names, axes, fit.measured, fit.angle_deg, fit.scale):
        sc_off = abs(sc - 1.0)
        if ang <= AXIS_WARN_DEG and sc_off <= SCALE_WARN:
            continue
        level = 'error' if (ang > AXIS_ERROR_DEG or sc_off > SCALE_ERROR) else 'warn'
        conf = [round(float(v), 4) for v in a]
        meas = [round(float(v), 4) for v in h / max(float(np.linalg.norm(h)), 1e-300)]
        text = (f'{param}: {name} configured {_vec(conf)}, the calibration data show '
                f'{_vec(meas)}: {ang:.1f} deg off, scale {sc:.3f}')
        if fit.directions < 3:
            text += f' (motion in {fit.directions} of 3 directions: a lower bound)'
        out.append(Finding(level, param, (name,), conf, meas, text))
    return out


def _vec(v: list[float]) -> str:
    return '[' + ', '.join(f'{x:.3f}' for x in v) + ']'


def _names(who: list[str]) -> str:
    return ', '.join(who) if len(who) <= 4 else f'{who[0]} .. {who[-1]} ({len(who)} channels)'
