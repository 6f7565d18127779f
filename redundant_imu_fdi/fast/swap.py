"""
The compiled Monitor swapped into a pipeline: what the node, replay and fleet share.

Its own module, free of the bag and CLI modules, so that the ROS-free session
(redundant_imu_fdi/session.py) and the node can take it without importing the replay's readers.
"""
from __future__ import annotations

from redundant_imu_fdi import fast

_WARM: list[bool] = []


def prepare_kernels() -> bool:
    """
    Once per process: the Monitor and assembler kernels loaded and the kept threshold roots read.

    So that no run pays them at its first epochs (the MCAP block reader is the replay's:
    fast/replay.prepare). False when numba is not available.
    """
    if not fast.available():
        return False
    if not _WARM:
        from redundant_imu_fdi import threshold_cache

        from . import assembly_kernel, monitor_kernel

        threshold_cache.load()
        for module in (assembly_kernel, monitor_kernel):
            module.warm()
        _WARM.append(True)
    return True


def use_fast(pipeline, what: str = 'replay --summary-only') -> bool:
    """
    Swap FastMonitors into ``pipeline`` (before any sample or stored calibration).

    The gyros' Monitor and, with accelerometers, theirs (the same algorithm; its per-epoch
    extra variance is a kernel input). False (with one line on stderr naming ``what``) when
    numba is not available.
    """
    if not prepare_kernels():
        fast.warn_once(what)
        return False
    from .monitor import FastMonitor

    mon = pipeline.monitor
    pipeline.monitor = FastMonitor(mon.geometry0, mon.config, mon.designer)
    acc = pipeline.accel_monitor
    if acc is not None:
        pipeline.accel_monitor = FastMonitor(acc.geometry0, acc.config, acc.designer)
    return True
