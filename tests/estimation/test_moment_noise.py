"""The re-tared moments' noise by its two sources (``ccrobot.estimation.moment_noise``): the
F/T's part and the cables' part each measured on the frames without a contact, against a
Monte Carlo of the two parts at known scales and a Monte Carlo of the estimator's location
interval near the base."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.estimation import EstimateStatus
from ccrobot.estimation.moment_noise import MomentNoiseLevel
from ccrobot.estimation.noise import NoiseModel
from ccrobot.estimation.retare import MomentRetare
from normal_contact import LOAD, tared_press
from normal_contact import frame as _frame

C_F = np.diag([1.0, 1.2, 0.9]) * 1e-10  # N^2 m^2: the F/T's part, about every axis
_A = np.array([[3.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
C_T = _A @ _A.T * 1e-10  # the cables' part: across the robot, no twist


def _level_of(kF: float, kT: float, frames: int, rng) -> MomentNoiseLevel:
    """A level fed ``frames`` no-contact frames whose moments carry kF C_F + kT C_T."""
    lv = MomentNoiseLevel()
    L = np.linalg.cholesky(kF * C_F + kT * C_T)
    for _ in range(frames):
        lv.observe(L @ rng.standard_normal(3), C_F + C_T, C_T)
        lv.add()
    return lv


@pytest.mark.parametrize(("kF", "kT"), [(0.9, 0.15), (1.0, 1.0), (0.35, 0.6)])
def test_the_two_parts_scales_are_measured_apart(kF, kT):
    """Moments whose F/T part is kF of the model's and whose cables' part (across the robot)
    is kT of it: over 400 windows of 64 frames the two measured scales' means are kF and kT
    within 4 % (the estimator is unbiased; none of these clipped), each window's within 0.65
    of them relative (p95; 0.31-0.58 measured: the weights are the model's, P at (1, 1)), and
    the moments' block of the measured covariance is kF C_F + kT C_T. The single scale (the
    mean chi^2 per component) of (0.9, 0.15) is E[chi^2] / 3: over three times the cables'."""
    rng = np.random.default_rng(11)
    got = np.array([_level_of(kF, kT, 64, rng).scales for _ in range(400)])
    assert np.mean(got, axis=0) == pytest.approx([kF, kT], rel=0.04)
    assert np.all(np.percentile(np.abs(got / [kF, kT] - 1.0), 95, axis=0) < 0.65)
    lv = _level_of(kF, kT, 64, rng)
    cov = np.eye(6) * 1e-4
    cov[3:, 3:] = C_F + C_T
    k = lv.scales
    assert np.allclose(lv.measured(cov)[3:, 3:], k[0] * C_F + k[1] * C_T, rtol=1e-12, atol=0)
    if (kF, kT) == (0.9, 0.15):  # the single scale: E[chi^2] / 3, far above the cables' kT
        P = np.linalg.inv(C_F + C_T)
        want = (kF * np.trace(P @ C_F) + kT * np.trace(P @ C_T)) / 3.0
        common = np.mean([_level_of(kF, kT, 64, rng).common for _ in range(100)])
        assert common == pytest.approx(want, rel=0.05) and common > 3 * kT, (common, want)


def test_measured_scales_the_force_moment_block_with_the_cables():
    """The measured covariance: the force block untouched, the moments' block the two parts
    scaled, the force-moment block (the cables': the tension errors move the axial force
    and the moments together) min(k_T, sqrt(k_T)) of the model's, positive definite; where
    that is not positive definite (the cables' part 2 of the model's, the F/T's 0.9), the
    force-moment block mapped with the moments (the Cholesky factors' ratio); the model's covariance itself before ``min_frames`` frames and
    at scales (1, 1); without a cables' part (the two parts not told apart) one common
    scale."""
    rng = np.random.default_rng(2)
    G = rng.standard_normal((6, 6)) * np.r_[1e-3, 1e-3, 1e-2, 1e-5, 1e-5, 1e-5]
    cov = G @ G.T + np.diag([1e-6] * 3 + [0.0] * 3)
    cov[3:, 3:] += C_F + C_T
    lv = MomentNoiseLevel(min_frames=16)
    for _ in range(15):
        lv.observe(np.zeros(3), cov[3:, 3:], C_T)
        lv.add()
    assert lv.scales == (1.0, 1.0) and lv.measured(cov) is cov
    old = cov[3:, 3:]
    for kT in (0.1, 0.5):
        lv.scales = (0.9, kT)
        c = lv.measured(cov)
        assert np.array_equal(c[:3, :3], cov[:3, :3])
        assert np.allclose(c[3:, 3:], 0.9 * (old - C_T) + kT * C_T, rtol=1e-12, atol=0)
        f = min(kT, math.sqrt(kT))
        assert np.allclose(c[:3, 3:], f * cov[:3, 3:], rtol=1e-12, atol=0)
        assert np.array_equal(c, c.T) and np.all(np.linalg.eigvalsh(c) > 0)
    lv.scales = (0.9, 2.0)  # the cables' block twice the model's: sqrt(2) of it would not fit
    c = lv.measured(cov)
    direct = c.copy()
    direct[:3, 3:] = math.sqrt(2.0) * cov[:3, 3:]
    direct[3:, :3] = direct[:3, 3:].T
    assert np.linalg.eigvalsh(direct)[0] < 0  # (why the map: not positive definite)
    M = np.linalg.cholesky(c[3:, 3:]) @ np.linalg.inv(np.linalg.cholesky(old))
    assert np.allclose(c[:3, 3:], cov[:3, 3:] @ M.T, rtol=1e-10, atol=0)
    assert np.allclose(c[3:, 3:], 0.9 * (old - C_T) + 2.0 * C_T, rtol=1e-12, atol=0)
    assert np.all(np.linalg.eigvalsh(c) > 0)
    lv.scales = (1.0, 1.0)
    assert lv.measured(cov) is cov
    flat = MomentNoiseLevel(min_frames=16)  # no cables' part: one scale, 1.5 / 3
    for _ in range(16):
        flat.observe(
            np.array([math.sqrt(1.5), 0.0, 0.0]) * 1e-5, np.eye(3) * 1e-10, np.zeros((3, 3))
        )
        flat.add()
    assert flat.scales == pytest.approx((0.5, 0.5), rel=1e-9)
    assert flat.common == pytest.approx(0.5, rel=1e-9)
    lv.skip()
    lv.add()  # nothing observed: nothing counted
    assert len(lv._stats) == 16 - 1


def test_a_contact_frame_takes_the_cables_part_with_its_margin():
    """A frame with a contact (the location and force) takes the cables' part at ``margin``
    (2) times the no-contact frames' scale, at most the model's (1) where that measured
    below it, as measured where above; the F/T's part as measured; the moments' contact
    test (no contact: its null) the no-contact frames' own scales. A margin below 1 is
    refused."""
    cov = np.eye(6) * 1e-4
    cov[3:, 3:] = C_F + C_T
    lv = MomentNoiseLevel()
    lv.observe(np.zeros(3), cov[3:, 3:], C_T)
    for (kF, kT), want in (((0.9, 0.1), 0.2), ((0.9, 0.7), 1.0), ((0.8, 1.5), 1.5)):
        lv.scales = (kF, kT)
        assert lv.contact_scales() == pytest.approx((kF, want), rel=1e-12)
        got = lv.measured(cov, contact=True)[3:, 3:]
        assert np.allclose(got, kF * C_F + want * C_T, rtol=1e-12, atol=0)
        assert np.allclose(lv.measured(cov)[3:, 3:], kF * C_F + kT * C_T, rtol=1e-12, atol=0)
    assert MomentNoiseLevel(margin=3.0).margin == 3.0
    with pytest.raises(ValueError, match="margin"):
        MomentNoiseLevel(margin=0.5)


def _near_base_coverage(dual, level, rng):
    """(coverage, median width [m], the level) of the 95 % location interval of a normal
    0.25 N contact at 6 mm over 150 frames, after 80 no-contact frames whose tension readings
    carry white noise of 0.3 of the model's floor per cable (a model that keeps the floor's
    slow part after the re-tare: the cables' part is 0.09 of the model's); during the press
    the tension noise has twice that variance (a press's own load change), the F/T torques
    the model's noise throughout; the interval there is the across moments' (the position
    prior 1 um)."""
    floor, sd_f, sd_m = 0.01, 2e-4, 4e-6  # N per cable; the F/T's noise per sample, N and N m
    nz = NoiseModel(ft_torque=sd_m, ft_force=sd_f, ft_drift_force=0.0, ft_drift_torque=0.0,
                    tension_floor=floor, tension_rel=0.0, tension_common=0.0,
                    friction_coefficient=0.0, position_model=1e-6, position_bend_rel=0.0)  # fmt: skip
    s = 6e-3
    retare = MomentRetare()
    retare.level = level
    est, bent, hit, u0, u1 = tared_press(dual, nz, s, retare)

    def noisy(w):
        return (
            np.asarray(w, float)
            + np.r_[sd_f * rng.standard_normal(3), sd_m * rng.standard_normal(3)]
        )

    def tensions(sd):
        return LOAD + sd * rng.standard_normal(8)

    for k in range(80):
        est.update(_frame(0.01 + 1e-3 * k, tensions(0.3 * floor), noisy(bent.sensed_wrench), u0))
    inside, width = [], []
    press = 0.3 * floor * math.sqrt(2.0)  # a press's own load change: twice the variance
    for k in range(150):
        e = est.update(_frame(0.1 + 1e-3 * k, tensions(press), noisy(hit.sensed_wrench), u1))
        if e.status == EstimateStatus.OK:
            inside.append(e.s_low <= s <= e.s_high)
            width.append(e.s_high - e.s_low)
    assert len(inside) >= 140
    return float(np.mean(inside)), float(np.median(width)), est.moment_retare.level


def test_the_near_base_interval_covers_with_the_two_parts_measured(dual):
    """Tension readings whose re-tared error is 0.3 of the model's floor on the no-contact
    frames (twice that variance during the press) and F/T torques at the model's noise: the
    no-contact frames measure the cables' part at 0.05-0.15 and the F/T's at 0.7-1.4 of the
    model, the contact's frames take the cables' part with the margin (2), and the 95 %
    interval of a contact at 6 mm (the across moments' width) covers 0.90-0.99 of 150
    frames. One scale for the whole block (the two parts not told apart: the mean chi^2 per
    component, over three times k_T here, with the margin) leaves the interval wider by
    about sqrt(that / k_T) and covering at least 0.99: the near-base over-coverage the two
    parts remove."""
    got, width, lv = _near_base_coverage(dual, MomentNoiseLevel(), np.random.default_rng(4))
    kF, kT = lv.scales
    assert 0.05 <= kT <= 0.15 and 0.7 <= kF <= 1.4, lv.scales
    assert 0.90 <= got <= 0.99, (got, width)

    class OneScale(MomentNoiseLevel):  # the single scale of the mean chi^2 per component
        def add(self):
            super().add()
            self.scales = (self.common, self.common)

    old, old_width, one = _near_base_coverage(dual, OneScale(), np.random.default_rng(4))
    assert one.common > 3.0 * kT, (one.common, kT)  # the twist's F/T noise in it
    assert old >= 0.99, (old, old_width)
    ratio = one.contact_scales()[1] / lv.contact_scales()[1]
    assert old_width / width == pytest.approx(math.sqrt(ratio), rel=0.25), ratio


def test_the_moments_test_takes_the_common_scale_not_the_two_parts():
    """The moments' contact test's null (MomentNoiseLevel.measured_common): on frames whose
    cables' part is quiet (the two parts measured at 1 and 1/16) the common scale is the
    mean chi^2 per component of the same frames; the moments' block is that times the
    model's, the force-moment block its square root times the model's (a congruence: still
    positive definite), the force block the model's, and at a common scale of 1 the
    covariance itself. The location's covariance takes the two parts instead."""
    rng = np.random.default_rng(11)
    G = rng.standard_normal((6, 6)) * np.r_[1e-3, 1e-3, 1e-2, 1e-4, 1e-4, 1e-5]
    CF = 1e-9 * np.eye(3)  # the F/T's part, alike about every axis [N^2 m^2]
    CT = 4e-9 * np.diag([1.0, 1.0, 0.0])  # the cables' part, across the robot
    cov = np.zeros((6, 6))
    cov[:3, :3] = G[:3, :3] @ G[:3, :3].T + 1e-5 * np.eye(3)  # [N^2]
    cov[3:, 3:] = CF + CT
    cov[:3, 3:] = 5e-9 * rng.standard_normal((3, 3))  # [N^2 m]: small beside sqrt(1e-5 * 1e-9)
    cov[3:, :3] = cov[:3, 3:].T
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    C = cov[3:, 3:]
    level = MomentNoiseLevel(64, 16)
    assert level.measured_common(cov) is cov  # before any frame: the model's
    for _ in range(64):  # F/T part at its model's level, the cables' part at 1/16 of it
        m = np.linalg.cholesky(CF + CT / 16.0) @ rng.standard_normal(3)
        level.observe(m, C, CT)
        level.add()
    kF, kT = level.scales
    chi2 = [float(x) for x in np.asarray(level._stats)[:, 0] + np.asarray(level._stats)[:, 1]]
    want = float(np.clip(np.mean(chi2) / 3.0, 0.25, 4.0))
    assert level.common == pytest.approx(want, rel=1e-12)
    assert kT < 0.5 * level.common  # the two parts apart: the cables' well below the common
    c = level.measured_common(cov)
    k = level.common
    assert np.array_equal(c[:3, :3], cov[:3, :3])
    assert np.allclose(c[3:, 3:], k * cov[3:, 3:], rtol=1e-12, atol=0.0)  # [N^2 m^2]
    assert np.allclose(c[:3, 3:], math.sqrt(k) * cov[:3, 3:], rtol=1e-12, atol=0.0)  # [N^2 m]
    assert np.all(np.linalg.eigvalsh(c) > 0)
    two = level.measured(cov)  # the two parts: another moments' block
    assert not np.allclose(two[3:, 3:], c[3:, 3:], rtol=0.1, atol=0.0)
