"""The side contact's force acts on the tube's surface (``locate.surface_points``): its
friction's moment is in the wrench model rather than in the position prior. An exact wrench
of a frictional press is located at its site; a Monte Carlo of presses with known errors (the
tangential force uniform over the friction cone, Gaussian moment noise) is covered 95 % by
the estimator's interval rule, where the backbone point's model leaves the site biased."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import ContactEstimator, EstimateStatus
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.locate import (
    interval_from_profile,
    parabola,
    surface_points,
    weighted_scores_of_frames,
)
from ccrobot.estimation.noise import NoiseModel
from ccrobot.estimation.tracking import CHI2_95
from ccrobot.statics import Contact, model_arrays
from normal_contact import LOAD, REST
from normal_contact import frame as _frame

R = 1.75e-3  # m, the tube's outer radius (dual preset)
MU = 0.17  # the probe's friction coefficient
CONE = MU / math.sqrt(1.0 + MU * MU)  # the most |t . F| / |F| inside the cone


def test_surface_points_move_opposite_the_force_across_the_tangent():
    """The point moves R against the force's part across the tangent (any tangent, any
    force leaning along it), not along the tangent; 0 on the backbone (radius 0, no force);
    a force less than half across the tangent moves it in proportion."""
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    rot = q[None]
    t = q[:, 2]
    n_out = q[:, 0]
    f = -0.98 * n_out + 0.2 * t  # pushes inward on the n_out side, leans along t
    f = f / np.linalg.norm(f)
    p = np.array([[1e-3, 2e-3, 3e-2]])
    got = surface_points(p, rot, f, R)[0]
    assert np.allclose(got, p[0] + R * n_out, atol=1e-15)  # m
    assert np.array_equal(surface_points(p, rot, f, 0.0), p)
    assert np.array_equal(surface_points(p, rot, np.zeros(3), R), p)
    lean = 0.3 * -n_out + math.sqrt(1 - 0.09) * t  # 0.3 across the tangent
    got = surface_points(p, rot, lean, R)[0]
    assert np.allclose(got, p[0] + R * 0.3 / 0.5 * n_out, atol=1e-15)


def _straight(s: np.ndarray):
    """Backbone points and section frames (tangent along z) of a straight robot at ``s``."""
    point = np.zeros((s.size, 3))
    point[:, 2] = s
    return point, np.broadcast_to(np.eye(3), (s.size, 3, 3)).copy()


def _press(s0: float, f: float, lean: float, angle: float):
    """The exact contact wrench (6,) of a press of ``f`` [N] on the straight robot's surface
    at ``s0`` [m] (material side ``angle``), its tangential part ``lean`` x f toward the
    tip, the moment of the surface point r + R n_out."""
    n_out = np.array([math.cos(angle), math.sin(angle), 0.0])
    F = f * (-math.sqrt(1.0 - lean * lean) * n_out + lean * np.array([0.0, 0.0, 1.0]))
    at = np.array([0.0, 0.0, s0]) + R * n_out
    return np.r_[F, np.cross(at, F)]


def _scores(s, wc, cov, f, radius):
    point, rot = _straight(s)
    B = s.size
    return weighted_scores_of_frames(
        point, rot, np.zeros((B, 8)), np.ones(B, bool), wc, cov, wc[:3], np.zeros(B),
        np.full(8, np.nan), np.ones(8), np.full(B, 0.03 * f + 1e-6), 0.5, None,
        np.full(B, CONE * f), radius,
    )  # fmt: skip


def test_an_exact_frictional_press_is_located_at_its_site():
    """A 0.3 N press at 30 mm leaning 0.15 along the tangent (inside the cone), exact wrench:
    on the surface points the scores' parabola puts it at 30 mm within 2 um; on the
    backbone points R x 0.15 / sqrt(1 - 0.15^2) = 0.27 mm distal, the friction's lever."""
    s0, f, lean = 0.030, 0.3, 0.15
    wc = _press(s0, f, lean, 0.7)
    cov = np.diag([4e-6] * 3 + [1e-10] * 3)
    s = s0 + np.linspace(-0.6e-3, 0.6e-3, 25)
    shift = R * lean / math.sqrt(1.0 - lean * lean)
    for radius, want in ((R, s0), (None, s0 + shift)):
        sc = _scores(s, wc, cov, f, radius)
        i = int(np.argmin(sc.cost))
        x, _ = parabola(s[i - 1 : i + 2], sc.cost[i - 1 : i + 2])
        assert abs(x - want) < 2e-6, (radius, x, want)  # m
    assert shift == pytest.approx(0.2655e-3, abs=1e-6)


def _coverage(radius, n: int, rng) -> tuple[float, float]:
    """(coverage, mean signed error [m]) of the 95 % interval (the profile's level
    CHI2_95, as the estimator takes it from its candidates) over ``n`` presses of 0.3 N at
    20 mm on a random side, their lean uniform over the friction cone, the F/T force and
    moments with Gaussian noise of 2 mN and 30 uN m per axis (the site's sigma about
    0.1 mm), candidates 10 um apart."""
    s0, f = 0.020, 0.3
    sd = np.r_[np.full(3, 2e-3), np.full(3, 3e-5)]
    cov = np.diag(sd**2)
    s = s0 + np.arange(-150, 151) * 1e-5
    inside, err = [], []
    for _ in range(n):
        wc = _press(s0, f, rng.uniform(-CONE, CONE), rng.uniform(0, 2 * math.pi))
        wc = wc + sd * rng.standard_normal(6)
        sc = _scores(s, wc, cov, f, radius)
        i = int(np.argmin(sc.cost))
        lo, hi = interval_from_profile(s, sc.cost, i, CHI2_95)
        assert s[0] < lo < hi < s[-1]  # the interval closes inside the candidates
        inside.append(lo <= s0 <= hi)
        err.append(s[i] - s0)
    return float(np.mean(inside)), float(np.mean(err))


def test_the_interval_covers_frictional_presses_95_percent():
    """Monte Carlo, 400 presses with known errors: on the surface points the 95 % interval
    covers 0.93-0.97 (binomial sd 0.011) and the site is unbiased (mean error under 10 um,
    its sd over 400 about 5 um); on the backbone points (the friction's lever left out of the
    wrench model, and of the prior) it covers under 0.85."""
    cov, bias = _coverage(R, 400, np.random.default_rng(5))
    assert 0.93 <= cov <= 0.97, cov
    assert abs(bias) < 10e-6, bias  # m
    cov0, _ = _coverage(None, 400, np.random.default_rng(5))
    assert cov0 < 0.85, cov0


def test_a_bad_radius_is_refused():
    s = np.array([0.02, 0.021])
    wc = _press(0.02, 0.3, 0.0, 0.0)
    cov = np.diag([4e-6] * 3 + [1e-10] * 3)
    for bad in (-1e-3, math.nan, math.inf, np.array([1e-3, -1e-3])):
        with pytest.raises(ValueError, match="radius"):
            _scores(s, wc, cov, 0.3, bad)
    # None and 0 are the backbone points, bit for bit; a non-default radius moves the scores
    a, b = _scores(s, wc, cov, 0.3, None), _scores(s, wc, cov, 0.3, 0.0)
    assert np.array_equal(a.cost, b.cost) and np.array_equal(a.force, b.force)
    assert not np.array_equal(_scores(s, wc, cov, 0.3, R).cost, a.cost)


def test_the_estimator_locates_a_leaning_press_on_its_site(dual):
    """The estimator with ``surface_point`` on noise-free frames of the bent robot pressed at
    30 mm by 0.25 N that leans 0.15 along the tangent toward the tip (a sticking probe),
    sensors finer than the bench's: the site within 0.06 mm (0.015 mm measured), where the
    backbone point's moment (the default) puts it R x 0.15 = 0.27 mm distal."""
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    rest = solver.solve(REST)
    bent = solver.solve(LOAD, previous=rest)
    s0, theta, f, lean = 0.030, 0.0, 0.25, 0.15
    _, rot = backbone_frames(m, bent, np.array([s0]))
    a = theta - m.ring_frame_twist[np.searchsorted(m.ring_start, s0, side="right") - 1]
    F = None
    for _ in range(3):  # the lean along the loaded shape's tangent
        n_in = -(rot[0] @ np.array([math.cos(a), math.sin(a), 0.0]))
        t = rot[0][:, 2]
        n_in = n_in - t * (t @ n_in)
        n_in = n_in / np.linalg.norm(n_in)
        F = f * (math.sqrt(1 - lean * lean) * n_in + lean * t)
        hit = solver.solve(LOAD, contacts=Contact(F, s=s0, theta=theta), previous=rest)
        _, rot = backbone_frames(m, hit, np.array([s0]))
    # sensors an order finer than the bench's, the model's position error small: the site
    # is then set to a few tens of um by the moments, and the lever's 0.27 mm is many sigma
    nz = NoiseModel(ft_drift_force=0.0, ft_drift_torque=0.0, tension_floor=1e-3,
                    tension_rel=0.0, tension_common=0.0, position_bend_rel=0.003)  # fmt: skip
    u0 = -(bent.cable_length_change - rest.cable_length_change)[:4]
    u1 = -(hit.cable_length_change - rest.cable_length_change)[:4]

    def located(surface: bool) -> float:
        est = ContactEstimator(dual, noise=nz, tare_duration=0.004, cable_compliance=0.0)
        est.surface_point = surface
        for k in range(5):
            est.update(_frame(k * 1e-3, REST, rest.sensed_wrench, np.zeros(4), known=True))
        for k in range(40):
            assert not est.update(_frame(0.01 + 1e-3 * k, LOAD, bent.sensed_wrench, u0)).contact
        got = []
        for k in range(30):
            e = est.update(_frame(0.1 + 1e-3 * k, LOAD, hit.sensed_wrench, u1))
            if e.status == EstimateStatus.OK:
                got.append(e.s)
        assert len(got) >= 25
        return float(np.median(got))

    assert abs(located(True) - s0) < 0.06e-3  # m
    assert located(False) - s0 > 0.15e-3  # m: the backbone's point (the default) distal


def test_the_cone_is_bounded_by_the_surfaces_turn(dual):
    """A side candidate's tangential prior is uniform over +-min(cone, turn) f: a probe that
    sticks keeps its push while the surface turns under it by ``turn``, and its tangential
    part is then at most that angle (the twin's contact law, ``force_in_friction_cone``, over
    turns of 0-60 deg: |t . F| / |F| = sin(min(turn, atan mu)) <= min(cone, turn)); the end
    face's stays +-f, and with no turn given the cone alone."""
    from ccrobot.twin.probe import force_in_friction_cone

    for deg in np.linspace(0.0, 60.0, 13):
        a = math.radians(float(deg))
        push = np.array([0.0, 0.0, 1.0])  # along the normal at the touch-down
        n_now = np.array([math.sin(a), 0.0, math.cos(a)])  # the normal turned by a
        d = force_in_friction_cone(push, n_now, MU)
        tangential = float(np.linalg.norm(d - n_now * (d @ n_now)))
        assert tangential <= min(CONE, a) + 1e-12
        assert tangential == pytest.approx(math.sin(min(a, math.atan(MU))), abs=1e-12)
    est = ContactEstimator(dual)
    L = dual.length
    s = np.array([0.005, 0.02, 0.03, L])
    f = 0.2
    turn = np.array([0.0, 0.05, 1.0, 1.0])
    sd, cone = est._tangential_prior(s, f, turn)
    assert np.allclose(cone, [0.0, 0.05 * f, CONE * f, f], rtol=1e-12, atol=0.0)  # N
    assert np.all(np.isfinite(sd))
    _, cone = est._tangential_prior(s, f)
    assert np.allclose(cone, [CONE * f] * 3 + [f], rtol=1e-12)


def test_the_turn_is_counted_from_the_touch_down(dual, monkeypatch):
    """The robot is bent by the tensions before a light press (0.05 N): the turn the estimator bounds the
    friction's lever and cone with at the candidate nearest the site is bend_turn of the
    press's own change of the notch angles (the touch-down shape is the last no-contact
    one), a fraction of the bend from the base there."""
    import ccrobot.estimation.tracking as tr
    from ccrobot.estimation.noise import bend_turn
    from normal_contact import normal_contact

    seen = []
    real = tr.candidate_priors

    def spy(nz, ss, theta, touch, mid, tip_face, force, radius, free, surface_point=False):
        # the turn the priors bound the friction's lever with (candidate_priors: position_std
        # of this turn, 0 on the end face; tests/estimation/test_priors.py)
        turn = bend_turn(ss, theta if touch is None else theta - touch, mid)
        seen.append((np.array(ss, float).ravel(), np.where(ss >= tip_face, 0.0, turn)))
        return real(nz, ss, theta, touch, mid, tip_face, force, radius, free, surface_point)

    monkeypatch.setattr(tr, "candidate_priors", spy)
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    rest = solver.solve(REST)
    bent = solver.solve(LOAD, previous=rest)
    s0 = 0.030
    _, hit = normal_contact(solver, m, LOAD, rest, bent, s0, 0.8, 0.05)
    est = ContactEstimator(dual, tare_duration=0.004, cable_compliance=0.0)
    for k in range(5):
        est.update(_frame(k * 1e-3, REST, rest.sensed_wrench, np.zeros(4), known=True))
    u0 = -(bent.cable_length_change - rest.cable_length_change)[:4]
    u1 = -(hit.cable_length_change - rest.cable_length_change)[:4]
    for k in range(20):
        est.update(_frame(0.01 + 1e-3 * k, LOAD, bent.sensed_wrench, u0))
    seen.clear()
    assert est.update(_frame(0.1, LOAD, hit.sensed_wrench, u1)).contact
    ss = np.concatenate([a for a, _ in seen])
    tt = np.concatenate([b for _, b in seen])
    j = int(np.argmin(np.abs(ss - s0)))
    assert abs(ss[j] - s0) < 0.5e-3  # m
    mid = 0.5 * (m.ring_start[:-1] + m.ring_length[:-1] + m.ring_start[1:])
    th_hit, th_bent = np.asarray(hit.state)[None, :, 2], np.asarray(bent.state)[None, :, 2]
    own = float(bend_turn(np.array([ss[j]]), th_hit - th_bent, mid)[0])
    total = float(bend_turn(np.array([ss[j]]), th_hit, mid)[0])
    assert total > 2 * own, (own, total)  # rad: the bend from the base is mostly the tensions'
    assert abs(tt[j] - own) < 0.3 * own + 0.01, (tt[j], own, total)  # rad
