"""
The compiled path's tests need numba: skip without it, except in CI, where they fail.

CI (the environment variable CI set to true, as CI services do) installs numba from
requirements.lock; a missing or broken numba there must not turn the equivalence tests
into silent skips.
"""
from __future__ import annotations

import os

import pytest
from redundant_imu_fdi import fast


def in_ci() -> bool:
    """Return CI is set to a true value (true, 1, yes)."""
    return os.environ.get('CI', '').strip().lower() in ('true', '1', 'yes')


def require_numba() -> None:
    """Skip the calling module (or test) without numba; fail instead in CI."""
    if fast.available():
        return
    if in_ci():
        pytest.fail(f'CI is set and the compiled path is off: {fast.reason()}', pytrace=False)
    pytest.skip(f'numba: {fast.reason()}', allow_module_level=True)
