"""The contact force on non-ideal data: a press's onset inside an averaged block of frames,
a tension error model that overstates the axial error of a quiet session, and a biased
axial tension (frames from the estimator's own static model with planted errors)."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import ContactEstimator, EstimateStatus, NoiseModel
from ccrobot.estimation.axial_level import AxialLevel
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.retare import AxialRetare
from ccrobot.frames import Frame
from ccrobot.statics import model_arrays
from normal_contact import normal_contact

REST = np.full(8, 0.3)  # N, every cable at the rest state
LOAD = np.array([2.5, 3.5, 1.0, 0.3, 0.02, 0.02, 0.02, 0.3])  # N, a bend (C5-C7 slack)


def _frame(t, T, w, u):
    return Frame(
        float(t),
        {"ft": t, "gauges": t, "encoder": t},
        tension=np.asarray(T, float),
        capstan_travel=np.asarray(u, float),
        wrench=np.asarray(w, float),
        wrench_saturated=np.zeros(6, bool),
        known_state=False,
    )


@pytest.fixture(scope="module")
def press(dual):
    """The bent robot without a contact and with a 0.3 N normal contact distal on it."""
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    rest = solver.solve(REST)
    bent = solver.solve(LOAD, previous=rest)
    s = m.ring_start[16] + 0.4 * m.ring_length[16]
    F, hit = normal_contact(solver, m, LOAD, rest, bent, s, 0.8, 0.30)
    assert hit.converged
    u0 = -(bent.cable_length_change - rest.cable_length_change)[:4]
    u = -(hit.cable_length_change - rest.cable_length_change)[:4]
    return rest, bent, (s, F, hit), u0, u


def _tared(dual, rest, noise=None):
    """An estimator tared at the rest state (the frames carry the model's sensed wrench, so
    the F/T bias is zero), the frames' travel the model's path change."""
    est = ContactEstimator(dual, noise=noise, cable_compliance=0.0)
    est.set_tare(np.zeros(6), REST)
    return est


def test_a_press_onset_inside_a_block_gives_the_mean_of_its_frames_forces(dual, press):
    """A 10-frame block whose last 4 frames press (a step onset at its 7th frame): the
    estimate is that of the block's mean inputs, at the block's mean time: a contact near
    the press's place (within 1 mm: the new contact's first estimate, from the grid)
    carrying 0.4 of its force, within 1 mN across the base axis (the F/T's lateral force
    is linear in the frames) and within two of its standard deviations along it."""
    rest, bent, (s, F, hit), u0, u = press
    est = _tared(dual, rest)
    t = 0.0
    for _ in range(3):  # free blocks
        for k in range(10):
            t += 1e-3
            f = _frame(t, LOAD, bent.sensed_wrench, u0)
            e = est.observe(f) if k < 9 else est.update(f)
        assert e.valid and not e.contact
    times = []
    for k in range(10):
        t += 1e-3
        times.append(t)
        pressed = k >= 6
        f = _frame(t, LOAD, hit.sensed_wrench if pressed else bent.sensed_wrench,
                   u if pressed else u0)  # fmt: skip
        e = est.observe(f) if k < 9 else est.update(f)
    assert e.status == EstimateStatus.OK and e.contact, e
    assert e.time == pytest.approx(np.mean(times), abs=1e-12)
    assert abs(e.s - s) < 1e-3, (e.s, s)  # m
    d = e.force - 0.4 * F
    assert np.all(np.abs(d[:2]) < 1e-3), d  # N
    assert abs(d[2]) < 2 * e.force_std[2], (d, e.force_std)


def _bracket_moment(W, moment):
    """Tension errors (8,) [N] that move the cables' moment by ``moment`` (2,) [N m] and
    leave their sum alone (each bracket's pulled cable high, its partner as much low)."""
    D = np.zeros((8, 4))
    for k in range(4):
        D[k, k], D[k + 4, k] = 1.0, -1.0
    return D @ np.linalg.lstsq(W[3:5] @ D, np.asarray(moment, float), rcond=None)[0]


def test_an_overstated_axial_error_is_narrowed_by_the_no_contact_frames(dual, press):
    """The tension model gives the axial force an error of about 31 mN (5 mN per cable and
    a common-mode 0.4 % of the loads) while the frames' tensions carry 2 mN of white noise
    (under 2 mN on a 10-frame mean's sum): a moment error of 0.1 mN m on the press, along
    the moment an axial force at the contact makes, moves the axial force through the
    moments' lever. The no-contact frames show the axial force at a few percent of the
    model's variance: the level narrows the axial variance 4-fold (its floor), and the
    axial force error falls by more than a third (18 to 9 mN); the estimator that keeps
    the model's (``lowest`` 1) leaves it at 18 mN."""
    rest, _, (s, F, hit), _, _ = press
    nz = NoiseModel(tension_floor=0.005, tension_rel=0.0, tension_common=0.004)
    W = _tared(dual, rest).W
    point, _ = backbone_frames(model_arrays(dual), hit, np.array([s]))
    lever = np.cross(point[0], [0.0, 0.0, 1.0])[:2]  # the moment of an axial force there
    dM = _bracket_moment(W, 1e-4 * lever / np.linalg.norm(lever))
    assert abs(dM.sum()) < 1e-12
    errs = {}
    for lowest in (0.25, 1.0):
        est = _tared(dual, rest, nz)
        est.axial_level = AxialLevel(lowest=lowest)
        e = _press_after_free_blocks(est, press, np.zeros(8), dM)
        errs[lowest] = (e.force - F)[2]
        assert est.axial_level.scale == lowest
    assert abs(errs[0.25]) < 0.65 * abs(errs[1.0]), errs


def _press_after_free_blocks(est, press, offset, moment_error, seed=4):
    """The last estimate of 60 free blocks of 10 frames, then 3 pressed blocks, on the tared
    ``est``: every frame's tensions with white noise of 2 mN and ``offset`` (8,) [N], the
    pressed frames' also with ``moment_error`` (8,) [N]."""
    rest, bent, (s, F, hit), u0, u = press
    rng = np.random.default_rng(seed)
    t = 0.0
    for b in range(63):
        pressed = b >= 60
        for k in range(10):
            t += 1e-3
            T = LOAD + offset + 2e-3 * rng.standard_normal(8) + (moment_error if pressed else 0)
            w = hit.sensed_wrench if pressed else bent.sensed_wrench
            f = _frame(t, T, w, u if pressed else u0)
            e = est.observe(f) if k < 9 else est.update(f)
        assert e.valid and e.contact == pressed, (b, e)
    return e


def test_a_biased_axial_tension_is_re_tared_on_the_no_contact_frames(dual, press):
    """Every cable reads 4 mN high on every frame (32 mN on the axial force, about the
    model's 31 mN): the no-contact frames measure that bias (:class:`AxialRetare`), so the
    press's axial force, 32 mN off in step 1 before the re-tare, is within 3 mN and 2.5 of
    its standard deviations; the estimator without the re-tare (its window never filled)
    keeps the level the free frames show (the axial variance the model's) and the press's
    axial force stays more than 10 mN off (15 mN)."""
    rest, _, (s, F, _), _, _ = press
    nz = NoiseModel(tension_floor=0.005, tension_rel=0.0, tension_common=0.004)
    est = _tared(dual, rest, nz)
    e = _press_after_free_blocks(est, press, np.full(8, 4e-3), np.zeros(8))
    assert est.axial_retare.bias == pytest.approx(0.032, abs=2e-3)  # N
    assert est.axial_level.scale < 0.6  # the re-tared free frames: 2 mN white alone
    d = e.force - F
    assert abs(d[2]) < 3e-3 and abs(d[2]) < 2.5 * e.force_std[2], (d, e.force_std)
    assert abs(e.residual_force[2] - F[2]) < 3e-3  # N: the step-1 force re-tared too
    _, _, (_, _, hit), _, u = press  # the force-only path takes the same bias off
    f = _frame(1.0, LOAD + 4e-3, hit.sensed_wrench, u)
    e2 = est.update(f)
    assert e2.status == EstimateStatus.OK
    np.testing.assert_allclose(est.force_only(f).force, e2.force, rtol=0, atol=1e-12)  # N
    plain = _tared(dual, rest, nz)
    plain.axial_retare = AxialRetare(window=10_000, min_frames=10_000)  # (never re-tares)
    e = _press_after_free_blocks(plain, press, np.full(8, 4e-3), np.zeros(8))
    assert plain.axial_level.scale > 0.9, plain.axial_level.scale
    d = e.force - F
    assert abs(d[2]) > 10e-3 and abs(d[2]) < 2.5 * e.force_std[2], (d, e.force_std)


def test_a_sliding_contact_has_its_force_at_the_location_not_at_a_candidate(dual, press):
    """A 0.3 N contact that slides 0.25 mm distally between updates (ideal frames from the
    estimator's own model): the track's window is centred on the previous location, so the
    location is a parabola's vertex 0.25 mm from the window's middle candidate; the force at
    that location is right to 0.5 mN on every axis, while the middle candidate's force is
    4-5 mN off on the axial one (the moments' lever turns a shift of s into F_z)."""
    rest, bent, (s0, _, _), _, _ = press
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    est = _tared(dual, rest)
    for j, ds in enumerate((0.0, 0.0, 0.0, 0.25e-3, 0.5e-3, 0.75e-3)):
        F, hit = normal_contact(solver, m, LOAD, rest, bent, s0 + ds, 0.8, 0.30)
        u = -(hit.cable_length_change - rest.cable_length_change)[:4]
        e = est.update(_frame(0.01 * (j + 1), LOAD, hit.sensed_wrench, u))
        assert e.status == EstimateStatus.OK and abs(e.s - s0 - ds) < 0.1e-3, (j, e.s - s0 - ds)
    assert np.all(np.abs(e.force - F) < 0.5e-3), e.force - F  # N


def test_the_force_covariance_spreads_about_the_reported_force(dual, press, monkeypatch):
    """The same sliding contact: the covariance the estimate reports is the located
    candidate's GLS covariance plus the likelihood-weighted spread of the window's forces
    about the force reported (the interpolated one, 4-5 mN from the middle candidate's on
    the axial axis), written out here from the window's scores; about the middle
    candidate's force its axial variance would differ by over 2e-6 N^2."""
    import ccrobot.estimation.tracking as tracking

    seen = []
    real = tracking.force_over_candidates

    def spy(sc, i, birge, about=None):
        seen.append((sc, i, birge))
        return real(sc, i, birge, about=about)

    monkeypatch.setattr(tracking, "force_over_candidates", spy)
    rest, bent, (s0, _, _), _, _ = press
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    est = _tared(dual, rest)
    for j, ds in enumerate((0.0, 0.0, 0.0, 0.25e-3)):
        _, hit = normal_contact(solver, m, LOAD, rest, bent, s0 + ds, 0.8, 0.30)
        u = -(hit.cable_length_change - rest.cable_length_change)[:4]
        e = est.update(_frame(0.01 * (j + 1), LOAD, hit.sensed_wrench, u))
    assert e.status == EstimateStatus.OK and seen
    sc, i, birge = seen[-1]
    ok = np.asarray(sc.converged) & np.isfinite(sc.cost)
    w = np.where(ok, np.exp(-0.5 * (sc.cost - sc.cost[i]) / birge), 0.0)
    w /= w.sum()

    def about(F):
        d = np.where(ok[:, None], sc.force - F, 0.0)
        return sc.force_cov[i] + np.einsum("b,bi,bj->ij", w, d, d)

    assert np.linalg.norm(e.force - sc.force[i]) > 3e-3  # N: the interpolated force moved
    np.testing.assert_allclose(e.force_cov, about(e.force), rtol=1e-9, atol=1e-18)  # N^2
    assert abs(about(sc.force[i])[2, 2] - e.force_cov[2, 2]) > 2e-6  # N^2 (1.4 mN squared)
