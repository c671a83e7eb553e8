"""The axial force re-tared on frames without a contact (:class:`ccrobot.estimation.retare.
AxialRetare`): the running mean, the covariance it leaves (against the error model written
out), a Monte Carlo of a slow bias plus white noise, and bad settings."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.estimation import NoiseModel
from ccrobot.estimation.retare import AxialRetare

NZ = NoiseModel(tension_floor=0.008, tension_rel=0.004, tension_common=0.002,
                tension_pair_correlation=-0.6, tension_drift=7e-4)  # fmt: skip
REST = np.full(8, 0.3)  # N


def _W(rng):
    W = np.zeros((6, 8))
    W[2] = 1.0  # the cables pull along the base axis
    W[3:5] = 1e-3 * rng.standard_normal((2, 8))  # their moments, ~1 mm levers
    return W


def test_the_bias_is_the_mean_of_the_last_window_frames():
    r = AxialRetare(window=4, min_frames=3)
    r.add(0.0, 0.010, REST)
    r.add(0.1, 0.020, REST)
    assert r.time is None and r.bias == 0.0  # fewer than min_frames: nothing yet
    r.add(0.2, 0.030, REST + 0.1)
    assert r.bias == pytest.approx(0.020) and r.time == pytest.approx(0.1) and r.n == 3
    for k, f in enumerate((0.040, 0.050, float("nan"))):  # (a NaN is left out)
        r.add(0.3 + 0.1 * k, f, REST)
    assert r.n == 4 and r.bias == pytest.approx(0.035)  # the last four: 20, 30, 40, 50 mN
    assert r.time == pytest.approx(0.25)
    np.testing.assert_allclose(r.tension, REST + 0.025)  # N: their mean tension
    r.reset()
    assert r.time is None and r.bias == 0.0 and r.n == 0


def test_the_re_tared_axial_variance_is_the_error_change_since_the_frames():
    """The axial force loses the bias; its variance's tension part becomes W_z C_r W_z' (C_r
    the error model about the frames' mean tension, the time since their mean time), its F/T
    part the mean's white noise and the drift since, the rest of the covariance untouched;
    before ``min_frames`` the inputs come back as they are."""
    rng = np.random.default_rng(5)
    W = _W(rng)
    T = REST + np.array([1.2, 0.1, 0.0, 0.4, 0.0, 0.9, 0.3, 0.0])  # N, a press's tensions
    peak = np.abs(T - REST)
    since, t = 12.0, 12.3  # s: the tare's age, the frame's time
    C_t = NZ.tension_covariance(T, REST, peak, since)
    A = rng.standard_normal((6, 6))
    cov = 1e-6 * (A @ A.T) + W @ C_t @ W.T
    wc = 1e-2 * rng.standard_normal(6)
    r = AxialRetare(window=8, min_frames=4)
    same = r.retared(wc, cov, t, T, C_t, NZ, W, 0.0)
    assert same[0] is wc and same[1] is cov
    for k in range(8):
        r.add(11.5 + 0.05 * k, 0.025, REST + 0.01)
    w, out = r.retared(wc, cov, t, T, C_t, NZ, W, 0.0)
    assert w[2] == pytest.approx(wc[2] - 0.025) and np.array_equal(
        np.delete(w, 2), np.delete(wc, 2)
    )
    dt = t - r.time
    C_r = NZ.tension_covariance(T, REST + 0.01, None, dt)
    wf, d = NZ.ft_white()[0], NZ.ft_drift_force
    expect = cov[2, 2] + W[2] @ (C_r - C_t) @ W[2] + wf**2 / 8 + (d * dt) ** 2 - (d * t) ** 2
    assert out[2, 2] == pytest.approx(expect, rel=1e-12)
    keep = np.ones((6, 6), bool)
    keep[2, 2] = False
    assert np.array_equal(out[keep], cov[keep])
    assert out[2, 2] < cov[2, 2]  # N^2: the change since the frames is below the tare's


def test_monte_carlo_a_slow_bias_is_taken_off_and_the_variance_covers():
    """2000 sessions: an axial bias of sd 30 mN shared by the no-contact frames and the
    contact frame after them, plus white noise of 4 mN per frame: the re-tared force's error
    is the white noise and the mean's (4 mN x sqrt(1 + 1/32)), far below the bias; a
    variance of that size, what the white floor gives through ``retared`` with the
    F/T alone (no tension error), holds 95 % of them (0.93-0.97)."""
    rng = np.random.default_rng(9)
    nz = NoiseModel(ft_force=4e-3, ft_drift_force=0.0, tension_floor=0.0, tension_rel=0.0,
                    tension_common=0.0)  # fmt: skip
    W = np.zeros((6, 8))
    W[2] = 1.0
    C0 = np.zeros((8, 8))
    z = []
    for _ in range(2000):
        bias = 0.03 * rng.standard_normal()
        r = AxialRetare()
        for k in range(32):
            r.add(0.01 * k, bias + 4e-3 * rng.standard_normal(), REST)
        cov = np.diag([1.6e-5] * 3 + [1e-10] * 3)  # the F/T's white noise, (4 mN)^2
        wc = np.zeros(6)
        wc[2] = bias + 4e-3 * rng.standard_normal()
        w, out = r.retared(wc, cov, 0.4, REST, C0, nz, W, 0.0)
        z.append(w[2] / np.sqrt(out[2, 2]))
    z = np.asarray(z)
    assert 0.93 <= np.mean(np.abs(z) < 1.96) <= 0.97
    assert np.std(z) == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize(
    "kw, match",
    [({"window": 0}, "window"), ({"window": 2.5}, "window"), ({"window": True}, "window"),
     ({"min_frames": 0}, "min_frames"), ({"window": 4, "min_frames": 5}, "min_frames")],
)  # fmt: skip
def test_axial_retare_refuses_bad_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        AxialRetare(**kw)


def test_the_two_re_tares_share_one_tension_change_per_frame(monkeypatch):
    """The moments' and the axial force's windows hold the same frames, so the tension
    errors' change since them (:meth:`tension_change`) is computed once per frame for both:
    the second re-tare takes the first's C_r (the same array), which equals the error model
    written out; a frame with other tensions, a window with other frames or another noise
    model computes its own."""
    from ccrobot.estimation.retare import MomentRetare

    calls = []
    real = NoiseModel.tension_covariance

    def counted(self, *a, **kw):
        calls.append(a)
        return real(self, *a, **kw)

    monkeypatch.setattr(NoiseModel, "tension_covariance", counted)
    rng = np.random.default_rng(11)
    m, a = MomentRetare(window=8, min_frames=4), AxialRetare(window=8, min_frames=4)
    for k in range(8):
        Tk = REST + 0.02 * k
        m.add(1.0 + 0.05 * k, 1e-4 * rng.standard_normal(3), Tk)
        a.add(1.0 + 0.05 * k, 0.01, Tk)
    calls.clear()
    T = REST + np.array([0.9, 0.1, 0.0, 0.4, 0.0, 0.7, 0.3, 0.0])  # N
    dt_m, C_m = m.tension_change(NZ, 2.0, T)
    dt_a, C_a = a.tension_change(NZ, 2.0, T)
    assert len(calls) == 1 and C_a is C_m and dt_a == dt_m == pytest.approx(2.0 - 1.175)
    np.testing.assert_array_equal(C_m, real(NZ, T, m.tension, None, dt_m))
    # another frame's tensions, another time: computed again, the model's own
    dt2, C2 = a.tension_change(NZ, 2.01, T + 0.05)
    assert len(calls) == 2
    np.testing.assert_array_equal(C2, real(NZ, T + 0.05, a.tension, None, dt2))
    # another noise model (a block of another size: NoiseModel.averaged): its own
    nz10 = NZ.averaged(10)
    _, C3 = a.tension_change(nz10, 2.01, T + 0.05)
    assert len(calls) == 3
    np.testing.assert_array_equal(C3, real(nz10, T + 0.05, a.tension, None, dt2))
    # a window that holds other frames (another mean tension): its own
    a.add(1.5, 0.01, REST + 0.5)
    dt4, C4 = a.tension_change(nz10, 2.01, T + 0.05)
    assert len(calls) == 4
    np.testing.assert_array_equal(C4, real(nz10, T + 0.05, a.tension, None, dt4))
    assert not np.array_equal(C4, C3)
