"""The pieces of the bounded update: the compiled GLS gain against a readable per-candidate
least squares (random wrenches and covariances, not the estimator's model), the scores of
stored frames against those of a batch result, the search order, the options' checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import ContactEstimator
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.locate import weighted_scores, weighted_scores_of_frames
from ccrobot.estimation.search import GridSearch, search_order
from ccrobot.statics import Contact, model_arrays


def _gls_one(point, tan, wc, C, wt, Q):
    """One candidate's GLS force and gain, written out: F = (A' P A + wt t t' + Q)^-1 A' P wc,
    A = [I; [r]x]."""
    r = point
    A = np.vstack([np.eye(3), [[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]]])
    P = np.linalg.inv(C)
    N = A.T @ P @ A + wt * np.outer(tan, tan) + Q
    G = np.linalg.solve(N, A.T @ P)
    return G @ wc, G


@pytest.mark.parametrize("prior", [False, True])
def test_compiled_gain_is_the_least_squares_map(dual, prior):
    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 7)
    T = np.array([2.0, 3.0, 1.0, 0.3, 0.3, 0.3, 0.3, 0.3])
    F = np.array([0.1, -0.2, 0.03])
    res = ccrobot.Solver(dual).solve(T, contacts=Contact(F, s=s, theta=0.4))
    rng = np.random.default_rng(7)
    wc = rng.normal(size=6) * np.array([0.1, 0.1, 0.1, 1e-3, 1e-3, 1e-3])
    R = rng.normal(size=(6, 6)) * 1e-3
    cov = R @ R.T + np.diag([1e-5] * 3 + [1e-9] * 3)
    lm = rng.normal(size=8) * 1e-4
    lm[2] = np.nan  # a slack cable
    ls = np.full(8, 5e-5)
    tstd = np.where(s >= m.length - 1e-6, np.inf, 0.01)
    pos = 0.5e-3 + 0.01 * s
    d = np.array([0.0, 0.6, 0.8])
    Q = (np.eye(3) - np.outer(d, d)) / 0.01**2 if prior else np.zeros((3, 3))
    sc = weighted_scores(m, res, s, wc, cov, F, pos, lm, ls, tstd, 0.5, Q if prior else None)
    point, rot = backbone_frames(m, res, s)
    fhat = F / np.linalg.norm(F)
    for b in range(s.size):
        C = cov.copy()
        C[3:, 3:] += pos[b] ** 2 * (F @ F) * (np.eye(3) - np.outer(fhat, fhat))
        wt = 0.0 if math.isinf(tstd[b]) else 1 / tstd[b] ** 2
        Fb, Gb = _gls_one(point[b], rot[b][:, 2], wc, C, wt, Q)
        np.testing.assert_allclose(sc.gain[b], Gb, rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(sc.force[b], Fb, rtol=1e-8, atol=1e-12)  # N
        np.testing.assert_allclose(sc.gain[b] @ wc, sc.force[b], rtol=0, atol=1e-12)


def test_scores_of_stored_frames_equal_those_of_the_batch(dual):
    """A search scores frames it stored earlier: the same numbers as the batch result's."""
    m = model_arrays(dual)
    s = np.linspace(0.0, m.length, 5)
    res = ccrobot.Solver(dual).solve(
        np.array([1.0, 2.0, 0.5, 0.3, 0.3, 0.3, 0.3, 0.3]),
        contacts=Contact(np.array([0.0, 0.2, 0.0]), s=s, theta=1.0),
    )
    wc = np.array([0.0, 0.2, 0.01, 1e-3, 0.0, -2e-3])
    cov = np.diag([1e-4] * 3 + [1e-8] * 3)
    args = (wc, cov, np.array([0.0, 0.2, 0.0]), 1e-3, np.full(8, 1e-4), np.full(8, 1e-4),
            np.full(5, 0.02))  # fmt: skip
    a = weighted_scores(m, res, s, *args)
    srch = GridSearch(s, 2)
    for idx in (np.array([4, 2]), np.array([0, 3]), np.array([1])):
        p, r = backbone_frames(m, res, s)
        srch.store(idx, p[idx], r[idx], _Cases(res, idx))
    assert srch.complete and srch.solved().tolist() == [0, 1, 2, 3, 4]
    b = weighted_scores_of_frames(srch.point, srch.rot, srch.length_change, srch.converged, *args)
    for key in ("cost", "chi2", "force", "force_cov", "gain"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    np.testing.assert_array_equal(srch.tip_pose, res.tip_pose)


class _Cases:
    """Cases ``idx`` of a batch result (what a chunk's own solve would return)."""

    def __init__(self, res, idx):
        for k in ("state", "span_tensions", "tip_pose", "cable_length_change", "converged"):
            setattr(self, k, np.asarray(getattr(res, k))[idx])


def test_search_order_covers_the_grid_coarse_first():
    for n, chunk in ((24, 8), (24, 5), (7, 3), (10, 10), (5, 1)):
        o = search_order(n, chunk)
        assert sorted(o.tolist()) == list(range(n))
        first = o[:chunk]
        assert first[0] == n - 1  # the tip end first
        if chunk > 1:  # the first chunk spans the grid: no gap wider than the stride
            assert np.max(np.diff(np.sort(np.r_[first, -1]))) <= -(-n // chunk)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"search_chunk": 0}, "search_chunk"),
        ({"search_chunk": 2.0}, "search_chunk"),
        ({"max_solves": 2}, "max_solves"),
        ({"max_solves": True}, "max_solves"),
        ({"search_chunk": 30, "max_solves": 24}, "fit in one update"),
    ],
)
def test_bad_search_options(dual, kw, match):
    with pytest.raises(ValueError, match=match):
        ContactEstimator(dual, **kw)


def test_force_only_without_a_located_contact_is_step_1(dual):
    """At rest: zero force and NO_CONTACT like the full update; a force of 20 sigma of the
    F/T noise on x: a contact, the step-1 force (no location to take the gain from)."""
    from ccrobot.estimation import EstimateStatus, NoiseModel
    from ccrobot.frames import Frame

    rest = ccrobot.Solver(dual).solve(np.full(8, 0.3))
    est = ContactEstimator(dual, tare_duration=0.004, cable_compliance=0.0)

    def frame(t, w):
        return Frame(
            t,
            {"ft": t, "gauges": t, "encoder": t},
            tension=np.full(8, 0.3),
            capstan_travel=np.zeros(4),
            wrench=np.asarray(w, float),
            wrench_saturated=np.zeros(6, bool),
            known_state=t < 0.0045,
        )

    for k in range(6):
        e = est.update(frame(k * 1e-3, rest.sensed_wrench))
    assert e.status == EstimateStatus.NO_CONTACT
    fo = est.force_only(frame(6e-3, rest.sensed_wrench))
    assert fo.valid and not fo.contact and fo.status == EstimateStatus.NO_CONTACT
    assert not np.any(fo.force)
    w = np.array(rest.sensed_wrench, float)
    w[0] += 20 * NoiseModel().ft_force  # N (sensor frame = base frame in the preset)
    fo = est.force_only(frame(7e-3, w))
    assert fo.contact and fo.status == EstimateStatus.OK
    np.testing.assert_allclose(fo.force, [20 * NoiseModel().ft_force, 0, 0], atol=1e-9)  # N
    est.reset()
    assert est.force_only(frame(8e-3, w)).status == EstimateStatus.UNTARED


def test_ring_of_one_arc_length_equals_the_batch_rule(dual):
    """The tracker's scalar ring lookup (a bisection) against ``ring_of`` on every ring's
    start and end, points between, and beyond both ends of the robot."""
    from ccrobot.estimation.geometry import ring_of

    est = ContactEstimator(dual)
    m = est.model
    s = np.concatenate(
        [m.ring_start, m.ring_start + m.ring_length, np.linspace(-1e-3, m.length + 1e-3, 997)]
    )
    k, _, _ = ring_of(m, s)
    assert [est._ring_at(float(x)) for x in s] == k.tolist()
