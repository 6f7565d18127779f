"""
Chi-square quantiles, as scipy.stats.chi2 computes them, without importing scipy.stats.

scipy.stats takes about 0.9 s to import, at every start of a node, a CLI command or a fleet
worker; these are the scipy.special functions its chi2 calls (``_isf``, ``_ppf``), so the
values are its bits (test_chi_square).
"""
from __future__ import annotations

from scipy.special import chdtri, gammaincinv


def isf(p: float, dof: float) -> float:
    """Return x with P(chi2_dof > x) = p (scipy.stats.chi2.isf)."""
    return float(chdtri(dof, p))


def ppf(q: float, dof: float) -> float:
    """Return x with P(chi2_dof <= x) = q (scipy.stats.chi2.ppf)."""
    return float(2.0 * gammaincinv(dof / 2.0, q))
