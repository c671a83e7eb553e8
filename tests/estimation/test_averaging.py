"""Estimates from the mean of the frames between them (``ContactEstimator.observe``,
``run(every=n, average=...)``, :mod:`ccrobot.estimation.decimation`) and the noise model's
white-versus-slow split (``NoiseModel.tension_white``, ``frames``).

Synthetic frames with known noise: zero rest tensions and a zero F/T bias, so that the
step-1 force is the injected noise alone (W T with T the tension noise, the F/T noise in the
base frame) and no contact is called."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.estimation import ContactEstimator, EstimateStatus, NoiseModel
from ccrobot.frames import Frame, Recording, Stream
from ccrobot.robot import load_robot

SIGMA_T = 2e-3  # white tension noise per sample [N]
SIGMA_W = 3e-3  # white F/T force noise per sample [N] (torques: SIGMA_W x 1 mm)


@pytest.fixture(scope="module")
def robot():
    return load_robot("dual")


def _estimator(robot, noise=None):
    est = ContactEstimator(robot, noise=noise)
    est.set_tare(np.zeros(6), np.zeros(8))
    return est


def _frame(t, rng, slow=None):
    """A no-contact frame at ``t`` [s]: white tension and F/T noise (plus ``slow`` (8,)
    tension offsets [N] held over a block)."""
    T = SIGMA_T * rng.standard_normal(8) + (0.0 if slow is None else slow)
    w = np.r_[SIGMA_W * rng.standard_normal(3), 1e-3 * SIGMA_W * rng.standard_normal(3)]
    return Frame(time=t, tension=T, wrench=w, capstan_travel=np.zeros(4))


def _block_estimates(est, n, blocks, seed, slow_std=0.0):
    """Estimates of ``blocks`` blocks of ``n`` frames (1 kHz): the first n - 1 observed,
    the last updated."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    for _ in range(blocks):
        slow = slow_std * rng.standard_normal(8) if slow_std else None
        for k in range(n):
            t += 1e-3
            f = _frame(t, rng, slow)
            if k < n - 1:
                est.observe(f)
            else:
                out.append(est.update(f))
    return out


def test_averaging_n_white_frames_divides_the_force_variance_by_n(robot):
    """Monte Carlo: 600 estimates of single frames against 600 of 10-frame means. The
    ratio of two variances of 600 samples each has a relative sd of about
    sqrt(2 / 600 + 2 / 600) = 0.082 per axis (0.047 summed over the three axes): the ratio
    of the summed variances must lie in 10 x [0.8, 1.25] (more than 4 sd)."""
    one = _block_estimates(_estimator(robot), 1, 600, seed=1)
    ten = _block_estimates(_estimator(robot), 10, 600, seed=2)
    assert all(e.valid and not e.contact for e in one + ten)
    r1 = np.array([e.residual_force for e in one])
    r10 = np.array([e.residual_force for e in ten])
    ratio = r1.var(axis=0).sum() / r10.var(axis=0).sum()
    assert 8.0 <= ratio <= 12.5, ratio


def test_the_covariance_shrinks_by_the_white_part_only_and_coverage_holds(robot):
    """A model whose tension error is half white (``tension_white``) and half slow (drawn
    once per block): the 10-frame means' step-1 force against their covariance (the
    averaged model) gives chi^2 (3 dof) below 7.81 in 95 % of 600 blocks (binomial sd
    0.9 %: within [0.92, 0.98]); the covariance treating the slow part as white too
    (``tension_white`` = the whole error) under-covers."""
    sd_T = SIGMA_T * math.sqrt(2.0)
    noise = NoiseModel(
        ft_force=SIGMA_W,
        ft_torque=1e-3 * SIGMA_W,
        ft_drift_force=0.0,
        ft_drift_torque=0.0,
        tension_floor=sd_T,
        tension_rel=0.0,
        tension_common=0.0,
        tension_white=SIGMA_T,
    )
    est = _estimator(robot, noise)
    out = _block_estimates(est, 10, 600, seed=3, slow_std=SIGMA_T)

    def covered(ests):
        chi2 = [e.residual_force @ np.linalg.solve(e.force_cov, e.residual_force) for e in ests]
        return float(np.mean(np.array(chi2) <= 7.81))

    assert 0.92 <= covered(out) <= 0.98
    assert all(e.valid and not e.contact for e in out)
    # the slow part taken for white: the covariance shrinks by 10, the coverage collapses
    wrong = _estimator(robot, NoiseModel(**{**noise.__dict__, "tension_white": sd_T}))
    assert covered(_block_estimates(wrong, 10, 600, seed=3, slow_std=SIGMA_T)) < 0.8


def test_a_nan_or_saturated_frame_is_left_out_of_the_mean(robot):
    rng = np.random.default_rng(4)
    frames = [_frame(1e-3 * (k + 1), rng) for k in range(10)]
    bad_nan = Frame(time=frames[3].time, tension=np.full(8, np.nan), wrench=frames[3].wrench,
                    capstan_travel=np.zeros(4))  # fmt: skip
    bad_sat = Frame(time=frames[6].time, tension=frames[6].tension, wrench=frames[6].wrench,
                    wrench_saturated=np.r_[True, np.zeros(5, bool)],
                    capstan_travel=np.zeros(4))  # fmt: skip
    block = frames[:3] + [bad_nan] + frames[4:6] + [bad_sat] + frames[7:]
    est = _estimator(robot)
    for f in block[:-1]:
        est.observe(f)
    got = est.update(block[-1])
    assert got.valid and est.dropped_frames == 2
    good = [f for k, f in enumerate(frames) if k not in (3, 6)]
    assert got.time == pytest.approx(np.mean([f.time for f in good]), abs=1e-12)
    # the same step-1 force as one frame holding the good frames' mean inputs (it does not
    # depend on the noise model: to rounding)
    mean = Frame(time=got.time, tension=np.mean([f.tension for f in good], axis=0),
                 wrench=np.mean([f.wrench for f in good], axis=0), capstan_travel=np.zeros(4))  # fmt: skip
    ref = _estimator(robot).update(mean)
    np.testing.assert_allclose(got.residual_force, ref.residual_force, rtol=0, atol=1e-15)
    # the averaged covariance is that of 8 frames
    assert np.trace(got.force_cov) < np.trace(ref.force_cov)
    # a block of nothing but flagged frames: the last frame's flag
    est = _estimator(robot)
    est.observe(bad_nan)
    flagged = est.update(bad_sat)
    assert not flagged.valid and flagged.status == EstimateStatus.SATURATED
    assert est.dropped_frames == 2


def _recording(n=900, seed=5):
    """A synthetic 1 kHz session: 0.3 s of rest (the tare window), then a lateral force on
    the F/T from 0.5 s (a contact the cables do not explain), with white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    T = 0.3 + SIGMA_T * rng.standard_normal((n, 8))
    w = np.column_stack([SIGMA_W * rng.standard_normal((n, 3)),
                         1e-3 * SIGMA_W * rng.standard_normal((n, 3))])  # fmt: skip
    w[t >= 0.5, 0] += np.minimum((t[t >= 0.5] - 0.5) * 2.0, 0.3)
    rest = t < 0.3
    return Recording(
        "test",
        {
            "ft": Stream(t, {"wrench": w, "saturated": np.zeros((n, 6), bool)}),
            "gauges": Stream(t, {"tension": T, "known_state": rest}),
        },
        {},
    )


def _old_run(est, rec, every):
    """The decimation without averaging as it was written: every frame until the tare is
    done, then every ``every``-th."""
    out = []
    for k, frame in enumerate(rec.frames(clock="ft")):
        if not est.tared or k % every == 0:
            e = est.update(frame)
            if k % every == 0:
                out.append(e)
    return out


def test_averaging_off_gives_the_old_estimates_bit_for_bit(robot):
    rec = _recording()
    got = list(ContactEstimator(robot).run(rec, every=10, average=False))
    ref = _old_run(ContactEstimator(robot), rec, 10)
    assert any(e.contact for e in ref) and any(e.valid and not e.contact for e in ref)
    assert len(got) == len(ref) == 90
    for a, b in zip(got, ref, strict=True):
        ra, rb = a.as_row(), b.as_row()
        for key in ra:  # bit for bit (NaN where NaN)
            np.testing.assert_array_equal(np.asarray(ra[key]), np.asarray(rb[key]), err_msg=key)
    # every=1: averaging has nothing to do, the default is off
    one = list(ContactEstimator(robot).run(rec, every=1))
    ref1 = _old_run(ContactEstimator(robot), rec, 1)
    for a, b in zip(one, ref1, strict=True):
        np.testing.assert_array_equal(a.residual_force, b.residual_force)


def test_averaging_on_estimates_at_the_blocks_centre_and_detects_the_contact(robot):
    rec = _recording()
    out = list(ContactEstimator(robot).run(rec, every=10))
    t = np.array([e.time for e in out])
    tared = np.array([e.status != EstimateStatus.UNTARED for e in out])
    # a block of frames k - 9 .. k carries their mean time, 4.5 ms before its last frame
    k = np.flatnonzero(tared)[2:]
    np.testing.assert_allclose(t[k], (10 * k - 4.5) * 1e-3, atol=1e-12)
    on = np.array([bool(e.contact) for e in out])
    assert on[t > 0.6].all() and not on[(t > 0.31) & (t < 0.5)].any()


def test_run_refuses_a_bad_average(robot):
    rec = _recording(n=50)
    with pytest.raises(ValueError, match="average = 'yes'"):
        list(ContactEstimator(robot).run(rec, every=10, average="yes"))


def test_noise_model_white_and_slow_parts():
    """Non-default values: the averaged model's F/T white noise over sqrt(frames), the
    drift kept; each cable's own variance less (1 - 1/frames) of tension_white^2, at most
    the per-sample error's; the common part kept."""
    nz = NoiseModel(ft_force=0.004, ft_drift_force=1e-3, ft_torque=2e-5, ft_drift_torque=1e-6,
                    tension_floor=0.012, tension_rel=0.02, tension_white=0.008,
                    tension_common=0.01, tension_drift=0.0)  # fmt: skip
    av = nz.averaged(16)
    assert av.frames == 16 and nz.frames == 1 and nz.averaged(1) is nz
    assert av.ft_white() == pytest.approx((0.001, 5e-6), rel=1e-12)
    C1, C16 = nz.wrench_covariance(2.0), av.wrench_covariance(2.0)
    assert C16[0, 0] == pytest.approx(0.004**2 / 16 + (2e-3) ** 2, rel=1e-12)
    assert C16[5, 5] == pytest.approx(2e-5**2 / 16 + (2e-6) ** 2, rel=1e-12)
    assert C1[0, 0] == pytest.approx(0.004**2 + (2e-3) ** 2, rel=1e-12)
    T, rest = np.array([0.3, 0.8, 0.3, 0.3, 1.3, 0.3, 0.3, 0.3]), np.full(8, 0.3)
    sd1 = nz.tension_std(T, rest)
    sd16 = av.tension_std(T, rest)
    np.testing.assert_allclose(sd16**2, sd1**2 - 0.008**2 * (15 / 16), rtol=1e-12)
    g = 0.01 * np.abs(T - rest)  # the common part: slow, the same for both
    np.testing.assert_allclose(
        av.tension_covariance(T, rest) - np.diag(sd16**2), np.outer(g, g), atol=1e-15
    )
    # a white part larger than the per-sample error: all of that error is white
    big = NoiseModel(tension_floor=0.005, tension_rel=0.0, tension_white=0.02).averaged(4)
    np.testing.assert_allclose(big.tension_std(T, rest), np.full(8, 0.0025), rtol=1e-12)
    # frames = 1: the per-sample model exactly
    same = NoiseModel(tension_white=0.008)
    np.testing.assert_array_equal(same.tension_std(T, rest), NoiseModel().tension_std(T, rest))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("frames", 0),
        ("frames", 2.0),
        ("frames", True),
        ("tension_white", -1e-3),
        ("tension_white", math.nan),
    ],  # fmt: skip
)
def test_noise_model_refuses_bad_white_fields(field, value):
    with pytest.raises(ValueError, match=f"NoiseModel.{field}"):
        NoiseModel(**{field: value})
