"""core/chi_square: scipy.stats.chi2's quantiles, bit for bit, without importing scipy.stats."""
from __future__ import annotations

import itertools

from redundant_imu_fdi.core import chi_square

#: degrees of freedom of parity sets (m - 3 up to 24 channels, device blocks) and the
#: probabilities the core asks for (false-alarm rates per sample, the variance quantile)
DOFS = range(1, 46)
PROBS = (1e-12, 1e-9, 1.0 / 3.6e6, 1e-6, 1e-4, 1e-3, 0.01, 0.05, 0.5, 0.9, 0.99, 0.999, 0.9999)


def test_isf_and_ppf_are_scipy_stats_values():
    # imported here, not at the module's top: every test process collects this module, and
    # scipy.stats costs ~1.5 s of CPU to import (core/chi_square.py)
    from scipy.stats import chi2

    for dof, p in itertools.product(DOFS, PROBS):
        assert chi_square.isf(p, dof) == float(chi2.isf(p, dof)), (dof, p)
        assert chi_square.ppf(p, dof) == float(chi2.ppf(p, dof)), (dof, p)


def test_core_does_not_import_scipy_stats():
    import subprocess
    import sys

    code = ('import sys; import redundant_imu_fdi.core.pipeline, redundant_imu_fdi.config; '
            "print('scipy.stats' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == 'False'
