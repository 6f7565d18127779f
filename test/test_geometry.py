"""Geometry: parity projector, basis, validation and capability (eqs. 1-2)."""
import numpy as np
import pytest
from redundant_imu_fdi.core.geometry import Capability, DODECAHEDRON_AXES, Geometry, GeometryError


def test_dodecahedron_is_fig3_exactly():
    g = Geometry.dodecahedron()
    assert np.allclose(g.axes, DODECAHEDRON_AXES, atol=1e-4)  # only the 4-decimal rounding
    assert DODECAHEDRON_AXES[0].tolist() == [0.6071, 0.0, 0.7947]
    assert DODECAHEDRON_AXES[4].tolist() == [0.4911, -0.8507, 0.1876]


def test_projector_and_basis_properties():
    g = Geometry.dodecahedron()
    v, u = g.projector, g.basis
    assert np.allclose(v @ g.axes, 0, atol=1e-12)
    assert np.allclose(v @ v, v, atol=1e-12) and np.allclose(v, v.T)
    assert np.linalg.matrix_rank(v) == 3
    assert np.allclose(u @ u.T, np.eye(3), atol=1e-12)
    assert np.allclose(u.T @ u, v, atol=1e-12)
    assert np.allclose(np.diag(v), 0.5, atol=1e-4)
    rho = v / np.sqrt(np.outer(np.diag(v), np.diag(v)))
    assert np.allclose(np.abs(rho[~np.eye(6, dtype=bool)]), 0.447, atol=1e-3)


def test_fused_rate_and_covariance():
    g = Geometry.dodecahedron()
    w = np.array([0.1, -0.2, 0.3])
    assert np.allclose(g.fused(g.axes @ w), w)
    sigma = np.full(6, 2e-3)
    cov = g.fused_covariance(sigma)
    assert np.allclose(cov, sigma[0] ** 2 * np.linalg.inv(g.axes.T @ g.axes))
    assert np.allclose(g.parity_std(sigma), sigma[0] * np.sqrt(0.5), rtol=1e-3)


@pytest.mark.parametrize(
    'axes, message',
    [
        (np.ones((6, 2)), 'shape'),
        (DODECAHEDRON_AXES[:3], 'at least 4'),
        (DODECAHEDRON_AXES * 1.1, 'not a unit vector'),
        (np.tile([[1.0, 0, 0], [0, 1.0, 0]], (3, 1)), 'rank < 3'),
    ],
)
def test_invalid_axes_are_rejected_with_reason(axes, message):
    with pytest.raises(GeometryError, match=message):
        Geometry.from_axes(axes)


def test_capability_and_reconfiguration():
    g = Geometry.dodecahedron()
    assert g.capability is Capability.ISOLATION
    five = g.subset([0, 1, 3, 4, 5])
    assert five.capability is Capability.ISOLATION and five.indices == (0, 1, 3, 4, 5)
    assert np.allclose(five.projector @ five.axes, 0, atol=1e-12)
    assert g.subset([0, 1, 2, 3]).capability is Capability.DETECTION_ONLY
    assert g.subset([0, 1, 2]).capability is Capability.NONE
    # two sensors on the same axis have parallel parity directions: not isolable
    twins = Geometry.from_axes(np.vstack([DODECAHEDRON_AXES[:4], DODECAHEDRON_AXES[0]]))
    assert twins.capability is Capability.DETECTION_ONLY
