"""The machine a benchmark ran on."""
from __future__ import annotations

import os
import platform
import sys


def machine() -> dict:
    cpu = platform.processor() or ''
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            for line in f:
                if line.startswith('model name'):
                    cpu = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    import numpy

    try:
        import psutil

        mem = round(psutil.virtual_memory().total / 2**30, 1)
    except ImportError:
        mem = None
    return {'cpu': cpu, 'cores': os.cpu_count(), 'memory_gb': mem, 'os': platform.platform(),
            'python': sys.version.split()[0], 'numpy': numpy.__version__,
            'rmw': os.environ.get('RMW_IMPLEMENTATION', '')}
