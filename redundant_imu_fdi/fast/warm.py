"""`python -m redundant_imu_fdi.fast.warm`: compile the kernels into numba's on-disk cache
(make setup runs it), so the first replay does not spend ~30-60 s compiling them."""
from __future__ import annotations

import sys
import time


def main() -> int:
    from redundant_imu_fdi import fast

    if not fast.available():
        print(f"== compiled paths off: {fast.reason()} (the pure-Python core runs)")
        return 0
    from . import assembly_kernel, mcap, monitor_kernel

    t0 = time.perf_counter()
    for module in (mcap, assembly_kernel, monitor_kernel):
        module.warm()
    print(f"== numba kernels ready ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
