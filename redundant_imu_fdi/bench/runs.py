"""
Drive a Monitor over a simulated run and summarise it.

Shared by the soak test, the fault matrix and the benchmark report, so they all measure
the same thing.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from redundant_imu_fdi.config import FdiConfig


@dataclass
class MonitorRun:
    """What a run through the Monitor produced."""

    epochs: int = 0
    events: list = field(default_factory=list)  # IsolationEvent, in order
    max_llr_fraction: float = 0.0  # max over MONITORING epochs and sensors of llr / B
    modes: list = field(default_factory=list)  # Mode at each mode change: (stamp, mode)
    fused_error: np.ndarray | None = None  # (n, 3) fused - true, if truth given
    monitoring_epochs: int = 0

    def isolated(self, reason: str | None = None) -> list[int]:
        return [e.sensor_index for e in self.events if reason is None or e.reason == reason]


def make_monitor(config: FdiConfig | None = None, **monitor_overrides):
    """Monitor for an FdiConfig (defaults if None), as the node builds it."""
    from redundant_imu_fdi.core.monitor import Monitor

    cfg = FdiConfig.defaults() if config is None else config
    return Monitor(cfg.geometry(), cfg.monitor_config(**monitor_overrides))


def run_monitor(monitor, t: np.ndarray, rates: np.ndarray, true_rate: np.ndarray | None = None,
                chunk_stop: float | None = None) -> MonitorRun:
    """
    Feed sample-sets (n,) stamps and (n, m) rates (NaN = missing) one by one.

    ``chunk_stop``: stop early once llr/B reaches this fraction (None: never).
    """
    out = MonitorRun()
    err = None if true_rate is None else np.full((len(t), 3), np.nan)
    last_mode = None
    best = 0.0
    for k in range(len(t)):
        r = monitor.update(float(t[k]), rates[k])
        if r.mode != last_mode:
            out.modes.append((float(t[k]), r.mode))
            last_mode = r.mode
        if r.events:
            out.events.extend(r.events)
        if r.mode.value == 'monitoring' and r.threshold > 0:
            out.monitoring_epochs += 1
            f = float(np.max(r.llr)) / r.threshold
            if f > best:
                best = f
                if chunk_stop is not None and best >= chunk_stop:
                    out.epochs = k + 1
                    break
        if err is not None:
            err[k] = r.fused_rate - true_rate[k]
    else:
        out.epochs = len(t)
    out.max_llr_fraction = best
    out.fused_error = err
    return out
