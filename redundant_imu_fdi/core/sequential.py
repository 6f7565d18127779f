"""
Modified SPRT (4)-(6) and the Advanced SPRT on the controlled parity (22)-(24).

Batched: every array has any leading batch shape and the sensors on the last axis, so
the Monitor (batch shape ``()``) and the vectorized Monte Carlo (batch shape
``(runs,)``) run the same code. Parity is in rad/s, ``p = V m``, one component per
sensor of the geometry.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .geometry import Capability, Geometry
from .monitor_state import MonitorState


@dataclass
class SPRTState:
    """
    Per-sensor CUSUM ``llr`` (..., m) and the epoch ``last_reset`` (..., m) it was last 0.

    ``last_gross`` (..., m): the epoch of the sensor's last gross sample (NEVER: none yet)
    and ``gross_left`` (..., m) the gross credit (a fraction of B) left right after it, for
    the bounded increment's rate-limited gross credit.
    """

    llr: np.ndarray
    last_reset: np.ndarray
    k: np.ndarray  # (...) last epoch counter seen, for clear()
    last_gross: np.ndarray
    gross_left: np.ndarray


def isolation_alarm(
    stat: np.ndarray, threshold: float, isolating: bool
) -> tuple[np.ndarray, np.ndarray]:
    """
    Alarm when any statistic is at/over ``threshold``; index of the largest, else -1.

    With a non-isolating geometry the alarm is raised with index -1 ("detected, not
    isolable"). The largest statistic is the one isolated: a single fault at a time.
    """
    if stat.ndim == 1 and max(stat.tolist()) < threshold:
        # one epoch (the Monitor), no alarm: Python's max of the few values is cheaper
        # than the reduction; a NaN first returns NaN and takes the general path.
        return np.asarray(False), np.asarray(-1, dtype=np.intp)
    alarm = np.asarray(np.max(stat, axis=-1) >= threshold)
    if not isolating:
        return alarm, np.full(alarm.shape, -1, dtype=np.intp)
    return alarm, np.asarray(np.where(alarm, np.argmax(stat, axis=-1), -1))


def per_sensor(value: float | np.ndarray, m: int, name: str) -> np.ndarray:
    """One value or one per sensor -> (m,) positive finite floats (edge validation)."""
    v = (
        np.broadcast_to(np.asarray(value, dtype=float), (m,))
        if np.ndim(value) == 0
        else np.asarray(value, float)
    )
    if v.shape != (m,):
        raise ValueError(f'{name}: expected 1 or {m} values, got shape {v.shape}')
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError(f'{name}: must be finite and > 0, got {v}')
    return v.copy()


def check_geometry(geometry: Geometry) -> None:
    if not geometry.can_detect:
        raise ValueError(f'geometry: {geometry.m} sensors have no redundancy, nothing to detect')


#: scaled parity (in sigma_p) from which a sample is gross (limit_increment)
GROSS_Z = 20.0
#: a gross sample adds at most B / GROSS_SHARE beyond the ordinary cap B / n, out of a credit
#: per sensor that refills at B / n per epoch (limit_increment): gross samples add at most twice
#: what ordinary ones can over time, one glitch at most a third of B more
GROSS_SHARE = 3.0
#: SPRTState.last_gross before any gross sample (the credit is then full)
NEVER = -(2 ** 62)
#: n_d / n of the Monitor's evidence bound: one ordinary sample takes back at most a quarter
#: of what one sample can add (a sustained fault with samples under the reference keeps its
#: evidence; the flights study: 0 healthy isolations with it, as without)
EVIDENCE_FLOOR_RATIO = 4.0


def bound_steps(steps: float, down_steps: float = 0.0) -> tuple[float, float]:
    """
    (n_c, n_f) of limit_increment(n, n_d): the cap is B / n_c, the floor -B / n_f.

    n_c = (ceil(4 n) - 1/2) / 4 (n - 1/8 when 4 n is whole: 0.5 s at 50, 62.5, 100 or
    120 Hz) and n_f = n_d n_c / n (a quarter of the cap at n_d = 4 n). Once clipped, S takes
    the values (4 k - j) B / (4 n_c), and B = (ceil(4 n) - 1/2) such quarter steps lies half of
    one from every value: a run of capped and floored steps decides alike for any B. With a cap
    of B / n, B was one of them and the last bit of a float sum decided (n capped steps from 0
    reached B for about half the values of B). The fewest capped steps that reach B stay
    ceil(n). ``steps`` 0: (0, 0), unbounded.
    """
    if steps <= 0:
        return 0.0, 0.0
    quarters = EVIDENCE_FLOOR_RATIO
    # the 1e-9 keeps a 4 n that rounding put a bit over a whole number (0.3 * 100) on it
    cap = (max(math.ceil(quarters * steps - 1e-9), 1) - 0.5) / quarters
    return cap, down_steps * cap / steps


class ParitySPRT:
    """
    Modified SPRT (4)-(6) per parity component; ``controlled=True`` is the Advanced SPRT.

    llr_i <- max(0, llr_i + (a1_i / sigma_p,i^2) (|p*_i| - a1_i / 2))

    Decisions where the paper is silent:

    - sigma_p,i^2 = (V R V)_ii, the variance of parity component i, not the sensor's
      sigma^2 that the paper writes (the LLR of |p_i| is the one of p_i's own law).
    - a1_i = design_fault_ratio * noise_std_i * V_ii: the parity mean that a design bias
      fault on sensor i puts on component i.
    - Controlled parity (22)-(24): j = argmax_i |p_i| / sigma_p,i (normalised, so it
      holds for unequal noise and any geometry; for the dodecahedron with equal noise it
      is the paper's raw argmax). For i != j with |p_i| > a1_i/2, p*_i = sign(p_i) a1_i/2:
      a zero increment. The most likely faulty sensor's LLR can rise, the others cannot,
      none is lowered.
    - Non-isolating geometry (4 sensors: V has rank 1, p = v (v^T m), so every normalised
      component |p_i|/sigma_p,i is the same number |v^T m|/sigma): each sensor's LLR is
      the CUSUM of that one parity scalar tuned to a design fault on that sensor. Its
      crossing says "a fault", not which sensor. The argmax of (22) would be decided by
      rounding, so the control is not applied (p* = p) and :meth:`alarm` reports index -1.
    - The onset estimate is the last epoch k at which the sensor's CUSUM was 0 (Page's
      change-time estimate); -1 if it has been positive since the first step.
    - :meth:`limit_increment` (the Monitor's ``evidence_time``, on by default in the node): a
      bounded-influence CUSUM. Each step's increment is capped at +B/n_c (|p*_i| at most
      a1_i/2 + B / (gain_i n_c)), n_c = n - 1/8 (:func:`bound_steps`: B then lies half a floor
      step off every value a run of capped and floored steps reaches), so no run of fewer than
      n steps carries a statistic from 0 to B: heavy-tailed deviations (a burst of a few
      samples, however large within the range the data show) are not a fault. Below, the
      increment is floored at -B/n_f, n_f = n_d n_c / n (``down_steps`` n_d >= n; 0 = no
      floor): one ordinary sample takes back at most B/n_f of a fault's evidence. A gross
      sample (|p*_i| / sigma_p,i >= GROSS_Z) may add more than B/n_c, out of a credit per
      sensor of at most B / GROSS_SHARE that refills at B/n per epoch: one glitch adds at most
      B/n_c + B/3, and gross samples add on average no more than about 2 B/n per epoch. So no
      run of fewer than n (1 - 1/K) / 2 + 1/2 samples (K = GROSS_SHARE: n/3 + 1/2; the cap's
      B/n_c over B/n lowers it by about 1/48 of a sample, across no whole number for a whole
      n) carries a statistic from 0 to B, gross or not: a glitch, or a burst of them, is not a
      fault (on the Student-t(3) synthetic flights of sim/flight.py one sample of 23-128
      sigma_p counted in full isolated a healthy IMU in 8 of 9 60 s flights;
      scripts/gross_samples.py). Gross spikes that recur accumulate: their credit's B/n per
      epoch is about four times the floor's
      (the fault matrix's +-40 sigma spikes on 5 % of a dodecahedron gyro's samples are
      28 sigma_p). Every statistic is at most the unclipped CUSUM's where the floor is off, so
      the false-alarm design stays a bound. Cost: a fault takes at least ceil(n) steps, a
      gross one at least n/3 + 1/2.

    Whether the parity is raw, modified (21) or compensated (20) is the caller's choice.
    """

    name = 'sprt'

    def __init__(
        self,
        geometry: Geometry,
        noise_std: float | np.ndarray,
        design_fault_ratio: float,
        threshold: float,
        controlled: bool = True,
    ) -> None:
        check_geometry(geometry)
        m = geometry.m
        noise = per_sensor(noise_std, m, 'noise_std')
        if not (np.isfinite(design_fault_ratio) and design_fault_ratio > 0):
            raise ValueError(
                f'design_fault_ratio: must be finite and > 0, got {design_fault_ratio}'
            )
        if not (np.isfinite(threshold) and threshold > 0):
            raise ValueError(f'threshold: must be finite and > 0, got {threshold}')
        self.name = 'advanced' if controlled else 'modified'
        self.m = m
        self.threshold = float(threshold)
        self.isolating = geometry.capability is Capability.ISOLATION
        self.controlled = bool(controlled)
        self.sigma_p = geometry.parity_std(noise)
        self.a1 = design_fault_ratio * noise * np.diag(geometry.projector)
        self._gain = self.a1 / self.sigma_p**2
        self._half = 0.5 * self.a1
        self._inv_sigma = 1.0 / self.sigma_p
        self._control = self.controlled and self.isolating
        self._arange = np.arange(m)
        self._lo: np.ndarray | None = None
        self._hi: np.ndarray | None = None
        self._refill = 0.0

    def limit_increment(self, steps: float, down_steps: float = 0.0) -> None:
        """
        Cap each increment at +B / n_c, floor it at -B / n_f (bound_steps, class docstring).

        n_c is ``steps`` n less 1/8 (off the clipped statistic's lattice), n_f = ``down_steps``
        n_c / n. ``steps`` 0 removes both; ``down_steps`` 0 keeps the floor off. A sample at or
        beyond GROSS_Z sigma_p may add more, out of its sensor's gross credit, which refills at
        B / n per epoch (class docstring).
        """
        for name, v in (('steps', steps), ('down_steps', down_steps)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f'{name}: must be finite and >= 0, got {v}')
        if steps == 0:
            self._lo = self._hi = None
            return
        cap, floor = bound_steps(steps, down_steps)
        self._refill = 1.0 / steps  # credit per epoch, a fraction of B
        self._hi = self._half + self.threshold / (self._gain * cap)  # in |p| units
        self._lo = (self._half - self.threshold / (self._gain * floor)
                    if down_steps > 0 else None)

    def init_state(self, batch_shape: tuple[int, ...] = ()) -> SPRTState:
        shape = (*batch_shape, self.m)
        return SPRTState(
            llr=np.zeros(shape),
            last_reset=np.full(shape, -1, dtype=np.int64),
            k=np.full(batch_shape, -1, dtype=np.int64),
            last_gross=np.full(shape, NEVER, dtype=np.int64),
            gross_left=np.zeros(shape),
        )

    def control(self, parity: np.ndarray) -> np.ndarray:
        """Control parity p* (22)-(24) of parity (..., m)."""
        a = np.abs(parity)
        if a.ndim == 1:  # one epoch: the same test without the broadcast
            clamp = a > self._half
            clamp[(a * self._inv_sigma).argmax()] = False
            return np.where(clamp, np.copysign(self._half, parity), parity)
        j = np.argmax(a * self._inv_sigma, axis=-1)
        clamp = (a > self._half) & (self._arange != j[..., None])
        return np.where(clamp, np.copysign(self._half, parity), parity)

    def step(self, state: SPRTState, parity: np.ndarray, k: int) -> np.ndarray:
        """One epoch of (6) on p* (controlled) or p; returns the parity that drove it."""
        p = self.control(parity) if self._control else parity
        llr = state.llr
        a = np.abs(p)
        if self._hi is not None:
            a = self._bounded(state, a, k)
        llr += self._gain * (a - self._half)
        np.maximum(llr, 0.0, out=llr)
        state.last_reset[llr == 0.0] = k
        state.k[...] = k
        return p

    def _bounded(self, state: SPRTState, a: np.ndarray, k: int) -> np.ndarray:
        """|p*| with limit_increment's cap (plus a gross sample's credit) and floor applied."""
        gross = a * self._inv_sigma >= GROSS_Z
        capped = np.minimum(a, self._hi)
        if gross.any():
            credit = np.minimum(1.0 / GROSS_SHARE,
                                state.gross_left + (k - state.last_gross) * self._refill)
            used = np.minimum((a - capped) * self._gain / self.threshold, credit)
            capped = np.where(gross, capped + used * self.threshold / self._gain, capped)
            state.gross_left[...] = np.where(gross, credit - used, state.gross_left)
            state.last_gross[gross] = k
        if self._lo is not None:
            np.maximum(capped, self._lo, out=capped)
        return capped

    def statistic(self, state: SPRTState) -> np.ndarray:
        return state.llr

    def alarm(self, state: SPRTState) -> tuple[np.ndarray, np.ndarray]:
        return isolation_alarm(state.llr, self.threshold, self.isolating)

    def onset(self, state: SPRTState) -> np.ndarray:
        return state.last_reset

    def clear(self, state: SPRTState, mask: np.ndarray) -> None:
        """Restart the LLRs of the masked batch entries (after a detection-only alarm)."""
        state.llr[mask] = 0.0
        state.last_reset[mask] = state.k[mask][..., None]

    # ------------------------------------------- the compiled Monitor's state (monitor_state)
    def export_constants(self, st: MonitorState) -> None:
        """Write the step's constants (6), (22)-(24) into ``st``."""
        st.put('sprt.control', self._control)
        st.put('sprt.gain', self._gain)
        st.put('sprt.half', self._half)
        st.put('sprt.inv_sigma', self._inv_sigma)

    @staticmethod
    def export_state(st: MonitorState, state: SPRTState) -> None:
        """Share the statistics of ``state`` (unbatched): they become views of ``st``."""
        state.llr = st.share('sprt.llr', state.llr)
        state.last_reset = st.share('sprt.last_reset', state.last_reset)
        state.k = st.share('sprt.k', state.k)
        state.last_gross = st.share('sprt.last_gross', state.last_gross)
        state.gross_left = st.share('sprt.gross_left', state.gross_left)

    @staticmethod
    def import_state(st: MonitorState, state: SPRTState) -> None:
        state.llr = st.take('sprt.llr', state.llr)
        state.last_reset = st.take('sprt.last_reset', state.last_reset)
        state.k = st.take('sprt.k', state.k)
        state.last_gross = st.take('sprt.last_gross', state.last_gross)
        state.gross_left = st.take('sprt.gross_left', state.gross_left)
