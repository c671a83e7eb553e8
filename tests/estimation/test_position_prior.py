"""The model's backbone-position error at the contact (``NoiseModel.position_std``): its
bend lever against a uniformly bent beam's closed form and against a Monte Carlo of the
static model under tension errors; its fields' checks and non-default values."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.noise import NoiseModel, bend_lever
from ccrobot.statics import model_arrays
from normal_contact import normal_contact


def _arc_point(k: float, s: float) -> np.ndarray:
    """A planar arc of curvature k [1/m] from the origin along z, bending toward x, at s."""
    if k == 0.0:
        return np.array([0.0, s])
    return np.array([(1.0 - math.cos(k * s)) / k, math.sin(k * s) / k])


@pytest.mark.parametrize("bend_deg", [5.0, 30.0, 90.0])
def test_bend_lever_of_a_uniformly_bent_beam(bend_deg):
    """N equal notches of a beam of length L bent uniformly by ``bend_deg`` in all: the lever
    at every notch boundary is k s^2 / 2 (the midpoint rule is exact on the linear
    integrand k (s - u)), and a relative angle error e moves the arc's point at s by the
    closed form e k |dp/dk| at most e x lever, the two equal to 2nd order in k s."""
    L, N = 0.04, 40
    k = math.radians(bend_deg) / L
    h = L / N
    mid = (np.arange(N) + 0.5) * h
    theta = np.full((1, N), k * h)
    for n in (1, 7, 20, 40):
        s = n * h
        lever = float(bend_lever(np.array([s]), theta, mid)[0])
        assert abs(lever - 0.5 * k * s * s) < 1e-12 * max(k * s * s, 1.0)  # m rad
        e = 1e-4  # the curvature 1 + e of itself: the arc's point moves by e k dp/dk
        moved = float(np.linalg.norm(_arc_point(k * (1 + e), s) - _arc_point(k, s)))
        assert moved <= e * lever * (1 + 1e-3)  # a bound (the chord is shorter than the arc)
        ks = k * s  # |dp/dk| k = k s^2/2 (1 - (ks)^2/36 + ...): the bound's slack is 2nd order
        assert moved >= e * lever * (1 - ks * ks / 30 - 1e-3)


def test_bend_lever_of_a_straight_robot_and_at_the_base():
    mid = np.array([1e-3, 3e-3, 5e-3])
    theta = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]])
    lev = bend_lever(np.array([4e-3, 4e-3]), theta, mid)
    assert lev[0] == 0.0  # straight: no bend, no lever
    # only the notches proximal to s count, each by |theta| x (s - s_j): a sign slip or a
    # distal notch counted moves this
    assert abs(lev[1] - (0.1 * 3e-3 + 0.2 * 1e-3)) < 1e-15
    assert bend_lever(np.array([0.0]), theta[1:], mid)[0] == 0.0  # pinned at the base


def test_position_error_follows_the_model_under_tension_errors(dual):
    """Monte Carlo of the static model: one cable pulled (3 N over a 0.5 N rest) with the
    noise model's relative tension error alone (2.5 % of |T - T_rest|); every notch's bend
    then errs by the same fraction e = sigma_T / |T - T_rest|, and the spread of the
    backbone point at s over the samples is e x the nominal shape's bend lever: pinned at
    the base, growing along the bent segment and on through the straight one as the
    lever does (within 10 %; the bend is not exactly linear in the tension)."""
    m = model_arrays(dual)
    nz = NoiseModel(tension_floor=0.0, tension_common=0.0, tension_rel=0.025)
    rest = np.full(8, 0.5)
    T0 = rest.copy()
    T0[0] = 3.0
    sd = nz.tension_std(T0, rest)
    e = float(sd[0] / (T0[0] - rest[0]))
    n = 48
    z = np.random.default_rng(11).standard_normal(n)
    T = np.tile(T0, (n, 1))
    T[:, 0] += sd[0] * (z - z.mean()) / z.std()  # the sample's spread exactly sigma_T
    solver = ccrobot.Solver(dual)
    res = solver.solve(T)
    nom = solver.solve(T0)
    assert np.all(res.converged) and bool(nom.converged)
    mid = 0.5 * (m.ring_start[:-1] + m.ring_length[:-1] + m.ring_start[1:])
    for s in (0.5e-3, 5e-3, 12e-3, 19e-3, 30e-3, m.length):
        pts, _ = backbone_frames(m, res, np.full(n, s))
        spread = float(np.sqrt(np.mean(np.sum((pts - pts.mean(axis=0)) ** 2, axis=1))))
        lever = float(bend_lever(np.array([s]), np.asarray(nom.state)[None, :, 2], mid)[0])
        if s < m.ring_length[0]:  # on the base ring: the model is pinned there
            assert spread < 1e-9 and lever == 0.0
            continue
        assert 0.9 * e * lever <= spread <= 1.1 * e * lever, (s, spread, e * lever)
        sigma = NoiseModel(position_model=0.0, position_model_rel=0.0, position_bend_rel=e)
        assert (
            abs(float(sigma.position_std(np.array([s]), np.array([lever]))[0]) - e * lever) < 1e-15
        )


def test_position_std_terms_and_their_checks():
    s = np.array([0.0, 0.01, 0.04])
    lever = np.array([0.0, 2e-3, 9e-3])
    nz = NoiseModel(position_model=0.1e-3, position_model_rel=0.004, position_bend_rel=0.05)
    want = np.sqrt(0.1e-3**2 + (0.004 * s) ** 2 + (0.05 * lever) ** 2)
    assert np.allclose(nz.position_std(s, lever), want, rtol=1e-14, atol=0)  # m
    assert nz.position_std(s, lever)[0] == pytest.approx(0.1e-3, abs=1e-15)  # base: a alone
    # each term alone
    assert np.allclose(NoiseModel(position_model=0.0, position_model_rel=0.0,
                                  position_bend_rel=0.05).position_std(s, lever), 0.05 * lever)  # fmt: skip
    assert np.allclose(NoiseModel(position_model=0.0, position_model_rel=0.004,
                                  position_bend_rel=0.0).position_std(s, lever), 0.004 * s)  # fmt: skip
    for bad in (-0.01, 1.5, math.nan, "0.1", True):
        with pytest.raises(ValueError, match="position_bend_rel"):
            NoiseModel(position_bend_rel=bad)


def _estimate(dual, noise, s, f=0.25):
    """The weighted estimate of a normal contact of ``f`` [N] at ``s`` [m] on the bent
    robot, ideal sensors from the estimator's own model, after a tare and four updates."""
    from ccrobot.estimation import ContactEstimator
    from ccrobot.frames import Frame

    rest_T = np.full(8, 0.3)
    load_T = np.array([2.5, 3.5, 1.0, 0.3, 0.02, 0.02, 0.02, 0.3])
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    rest = solver.solve(rest_T)
    bent = solver.solve(load_T, previous=rest)
    theta = 0.8
    F, hit = normal_contact(solver, m, load_T, rest, bent, s, theta, f)
    assert hit.converged
    stamps = {"ft": None, "gauges": None, "encoder": None}

    def frame(t, T, w, u, known=False):
        return Frame(float(t), {k: t for k in stamps}, tension=T, capstan_travel=u,
                     wrench=np.asarray(w, float), wrench_saturated=np.zeros(6, bool),
                     known_state=known)  # fmt: skip

    est = ContactEstimator(dual, noise=noise, tare_duration=0.004, cable_compliance=0.0)
    for k in range(5):
        est.update(frame(k * 1e-3, rest_T, rest.sensed_wrench, np.zeros(4), known=True))
    u = -(hit.cable_length_change - rest.cable_length_change)[:4]
    for k in range(4):
        e = est.update(frame(0.01 + k * 1e-3, load_T, hit.sensed_wrench, u))
    return e, est, hit


def test_the_estimators_interval_follows_the_bend_lever(dual, monkeypatch):
    """The estimator hands each candidate's own solved bend to the prior: the lever of the
    shape it hands the priors (:func:`~ccrobot.estimation.priors.candidate_priors`, which is
    ``position_std`` of :func:`bend_lever`, tests/estimation/test_priors.py) at the
    candidate nearest the contact is :func:`bend_lever` of the contact's true shape there
    (its force bends the robot too: the shape without it has several times the lever here),
    and a bend-angle error widens the interval of a distal contact (35 mm) where a base term
    alone does not."""
    import ccrobot.estimation.tracking as tr

    m = model_arrays(dual)
    s = 35e-3
    seen, radii, faces = [], [], []
    real = tr.candidate_priors

    def spy(nz, ss, theta, touch, mid, tip_face, force, radius, free, surface_point=False):
        seen.append((np.array(ss, float), bend_lever(ss, theta, mid)))
        radii.append(0.0 if surface_point else radius)
        faces.append(bool(np.any(np.asarray(ss) >= dual.length - 1e-6)))
        return real(nz, ss, theta, touch, mid, tip_face, force, radius, free, surface_point)

    monkeypatch.setattr(tr, "candidate_priors", spy)
    base = NoiseModel(position_model=0.05e-3, position_model_rel=0.0, position_bend_rel=0.0)
    bend = NoiseModel(position_model=0.05e-3, position_model_rel=0.0, position_bend_rel=0.2)
    e0, _, hit = _estimate(dual, base, s)
    e1, _, _ = _estimate(dual, bend, s)
    assert e0.contact and e1.contact and abs(e0.s - s) < 0.3e-3 and abs(e1.s - s) < 0.3e-3
    mid = 0.5 * (m.ring_start[:-1] + m.ring_length[:-1] + m.ring_start[1:])
    ss = np.concatenate([a for a, _ in seen])
    lev = np.concatenate([b for _, b in seen])
    j = int(np.argmin(np.abs(ss - s)))
    assert abs(ss[j] - s) < 0.3e-3  # m
    ref = float(bend_lever(np.array([s]), np.asarray(hit.state)[None, :, 2], mid)[0])
    assert ref > 2e-3  # m rad: the robot is bent proximal of the contact
    assert abs(lev[j] - ref) < 0.05 * ref, (lev[j], ref)
    # m: the friction's lever on the surface, for every batch; a batch that holds the end
    # face asks again without it for the end face (its load acts on the backbone)
    R = 0.5 * dual.outer_diameter
    assert R in radii and all(r == R or (r == 0.0 and f) for r, f in zip(radii, faces, strict=True))
    w0, w1 = e0.s_high - e0.s_low, e1.s_high - e1.s_low
    assert w1 > 1.25 * w0, (w0, w1)  # m (2.2 -> 3.1 mm)
