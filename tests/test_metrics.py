"""The tip-pose error metric shared by Table 2 and the model comparison."""

from __future__ import annotations

import doctest

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ccrobot.metrics
import ccrobot.units
from ccrobot.metrics import tip_errors
from ccrobot.units import deg_from_rad, mm_from_m


def test_tip_errors_known():
    a = np.tile(np.eye(4), (2, 1, 1))
    b = a.copy()
    b[0, :3, 3] = [3e-3, 4e-3, 0]
    b[1, :3, :3] = Rotation.from_rotvec([0, np.radians(7.0), 0]).as_matrix()
    ang, pos = tip_errors(a, b)
    np.testing.assert_allclose(mm_from_m(pos), [5.0, 0.0], atol=1e-12)  # mm
    np.testing.assert_allclose(deg_from_rad(ang), [0.0, 7.0], atol=1e-9)  # deg


def test_tip_errors_batch_equals_single_and_broadcasts():
    rng = np.random.default_rng(0)
    T = np.tile(np.eye(4), (3, 4, 1, 1))
    T[..., :3, :3] = Rotation.from_rotvec(rng.normal(0, 0.5, (12, 3))).as_matrix().reshape(3, 4, 3, 3)
    T[..., :3, 3] = rng.normal(0, 0.01, (3, 4, 3))
    ang, pos = tip_errors(T, np.eye(4))
    assert ang.shape == pos.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            a1, p1 = tip_errors(T[i, j], np.eye(4))
            assert a1.shape == ()
            assert a1 == ang[i, j] and p1 == pos[i, j]


def test_tip_errors_never_nan_and_bad_shape():
    T = np.eye(4)
    T[:3, :3] *= 1 + 1e-15  # cosine slightly above 1
    ang, _ = tip_errors(T, T)
    assert ang == 0.0
    with pytest.raises(ValueError, match=r"\(\.\.\., 4, 4\)"):
        tip_errors(np.eye(3), np.eye(4))


@pytest.mark.parametrize("module", [ccrobot.metrics, ccrobot.units])
def test_doctests(module):
    result = doctest.testmod(module)
    assert result.failed == 0 and result.attempted > 0


def test_the_tip_axis_is_the_rotations_third_column():
    """The tip axis is R e_z (the third column), not the third row: for Rz(g) Rx(a) against
    Rx(a) the axes make the angle arccos(cos g sin^2 a + cos^2 a) (spherical law of cosines:
    both axes tilt by a, their azimuths differ by g), while the third rows coincide."""
    a, g = np.radians(40.0), np.radians(90.0)
    Ta, Tb = np.eye(4), np.eye(4)
    Ta[:3, :3] = Rotation.from_euler("ZX", [g, a]).as_matrix()  # Rz(g) Rx(a)
    Tb[:3, :3] = Rotation.from_euler("X", a).as_matrix()
    ang, _ = tip_errors(Ta, Tb)
    expected = np.arccos(np.cos(g) * np.sin(a) ** 2 + np.cos(a) ** 2)
    assert ang == pytest.approx(expected, abs=1e-12)  # rad
    assert deg_from_rad(ang) == pytest.approx(54.068, abs=1e-3)  # deg
