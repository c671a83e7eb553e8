"""The compiled and lean pieces of the weighted update against the numpy they replace, bit for
bit, and against an independent check: the force's spread over the candidates
(``_kernels.spread_covariance``), the candidates scored into the update's cache slots
(``candidates.CandidateCache``) and the input checks' fast path (``inputs._fast_inputs``)."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import EstimateStatus
from ccrobot.estimation._kernels import spread_covariance
from ccrobot.estimation.candidates import CandidateCache, force_over_candidates
from ccrobot.estimation.inputs import WRENCH_RANGE, frame_inputs
from ccrobot.estimation.locate import Scores, weighted_scores_of_frames
from ccrobot.frames import Frame


def _force_over_candidates_numpy(sc, i, birge):
    """The force's covariance with the location's uncertainty, in numpy (the readable
    version the compiled sum replaced)."""
    ok = sc.converged & np.isfinite(sc.cost)
    if np.count_nonzero(ok) < 2:
        return sc.force[i], sc.force_cov[i]
    w = np.where(ok, np.exp(-0.5 * (sc.cost - sc.cost[i]) / birge), 0.0)
    w = w / w.sum()
    F = sc.force[i]
    dF = np.where(ok[:, None], sc.force - F, 0.0)
    C = sc.force_cov[i] + np.einsum("b,bi,bj->ij", w, dF, dF)
    return F, 0.5 * (C + C.T)


def _random_scores(rng, B):
    cost = rng.normal(0.0, 3.0, B)
    converged = rng.random(B) > 0.2
    cost[~converged] = np.inf
    force = rng.normal(0.0, 0.1, (B, 3)) * 10 ** rng.uniform(-3, 0)
    A = rng.normal(0.0, 1e-3, (B, 3, 3))
    cov = A @ np.swapaxes(A, 1, 2) + 1e-8 * np.eye(3)
    z = np.zeros((B, 3))
    return Scores(cost, cost.copy(), force, cov, z, np.zeros((B, 3, 3)), converged)


def test_force_spread_equals_the_numpy_sum_bit_for_bit():
    """Over windows (3) and grids (up to 24 candidates), unconverged ones among them."""
    rng = np.random.default_rng(7)
    n = 0
    for B in (2, 3, 5, 8, 9, 17, 24):
        for _ in range(300):
            sc = _random_scores(rng, B)
            ok = np.flatnonzero(sc.converged)
            if ok.size == 0:
                continue
            i = int(rng.choice(ok))
            birge = float(rng.uniform(1.0, 4.0))
            F, C = force_over_candidates(sc, i, birge)
            F_ref, C_ref = _force_over_candidates_numpy(sc, i, birge)
            np.testing.assert_array_equal(F, F_ref)
            np.testing.assert_array_equal(C, C_ref)
            n += ok.size >= 2
    assert n > 1500  # (cases with a spread to add)


def test_force_spread_of_two_equal_weights():
    """Two candidates of equal weight whose forces differ by d: the spread about candidate 0
    is d d' / 2 (the weighted second moment about it), symmetric; an unconverged third adds
    nothing."""
    base = np.diag([1e-6, 2e-6, 3e-6])  # N^2
    d = np.array([0.01, -0.02, 0.005])  # N
    force = np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3] + d, [5.0, 5.0, 5.0]])
    cov = np.stack([base, base, base])
    out = np.empty((3, 3))
    spread_covariance(np.array([0.5, 0.5, 0.0]), np.array([True, True, False]), force, cov, 0, out)
    np.testing.assert_allclose(out, base + 0.5 * np.outer(d, d), rtol=1e-14, atol=1e-20)
    np.testing.assert_array_equal(out, out.T)


@pytest.fixture(scope="module")
def batch():
    robot = ccrobot.load_robot("dual")
    solver = ccrobot.Solver(robot, max_iter=60)
    t = np.zeros(8)
    t[0], t[1], t[4] = 2.5, 0.8, 0.3
    L = solver.model.length
    s = np.array([0.2, 0.5, 0.9, 0.97, 1.0]) * L
    force = np.array([0.05, -0.1, 0.02])
    return solver, t, s, force, solver.solve_candidates(t, force, s)


def test_candidates_scored_into_slots_equal_the_batch_scores(batch):
    """Two batches scored into the cache's slots give, slot for slot, the scores of
    ``weighted_scores_of_frames`` on each batch; a window read from slots of both batches, in
    any order, is those candidates' scores in that order; the cache refuses a batch beyond
    its capacity."""
    from ccrobot.estimation.geometry import backbone_frames

    solver, t, s, force, res = batch
    rng = np.random.default_rng(2)
    wc = np.r_[force + rng.normal(0, 0.01, 3), rng.normal(0, 1e-3, 3)]
    A = rng.normal(0, 1e-2, (6, 6))
    cov = A @ A.T + 1e-4 * np.eye(6)
    length = rng.normal(0, 1e-4, 8)
    length[3] = np.nan
    length_std = np.full(8, 2e-5)
    f2 = float(force @ force)
    fhat = force / np.sqrt(f2)
    cache = CandidateCache()
    cache.clear(8)
    slots, refs = [], []
    for part in (slice(0, 3), slice(3, 5)):
        sp = s[part]
        r = solver.solve_candidates(t, force, sp)
        pos = 1e-4 + 0.01 * sp
        tan = np.where(sp >= s[-1] - 1e-6, np.inf, 0.02 * np.sqrt(f2))
        cone = np.where(np.isinf(tan), 0.0, 0.3 * np.sqrt(f2))
        got = cache.score(sp, r, solver.model, wc, cov, fhat, f2, pos, tan, cone, length,
                          length_std, 0.5, np.zeros((3, 3)))  # fmt: skip
        point, rot = backbone_frames(solver.model, r, sp)
        ref = weighted_scores_of_frames(point, rot, np.asarray(r.cable_length_change),
                                        r.converged, wc, cov, force, pos, length, length_std,
                                        tan, 0.5, None, cone)  # fmt: skip
        win = cache.window(got)
        for name in ("cost", "chi2", "force", "force_cov", "point", "rotation", "converged",
                     "gain"):  # fmt: skip
            np.testing.assert_array_equal(getattr(win, name), getattr(ref, name), err_msg=name)
        slots += got
        refs.append(ref)
    order = [slots[4], slots[0], slots[2]]
    mixed = cache.window(order)
    np.testing.assert_array_equal(mixed.cost, [refs[1].cost[1], refs[0].cost[0], refs[0].cost[2]])
    assert cache.ref(slots[4])[1] == 1 and cache.ref(slots[0])[1] == 0
    cache.register(s, slots)
    assert cache.missing(np.array([s[1], 0.123, s[4]])) == [1]
    assert cache.slots(s[::-1]) == slots[::-1]
    with pytest.raises(ValueError, match="more than"):
        cache.score(s, res, solver.model, wc, cov, fhat, f2, np.zeros(5), np.ones(5),
                    np.zeros(5), length, length_std, 0.5, np.zeros((3, 3)))  # fmt: skip


def _frames():
    """A good frame and one of each kind the checks flag (or pass by another rule)."""
    t = 1.0
    good = dict(tension=np.linspace(0.1, 2.0, 8), wrench=np.array([0.1, -0.2, 0.3, 1e-3, 0, 0]),
                capstan_travel=np.array([1e-3, 0, -1e-3, 2e-4]),
                wrench_saturated=np.zeros(6, bool))  # fmt: skip
    stamps = {"ft": t, "gauges": t, "encoder": t}
    out = [Frame(t, dict(stamps), **good)]
    for key, value in (
        ("tension", np.r_[np.nan, np.ones(7)]),
        ("tension", np.r_[-0.6, np.ones(7)]),
        ("tension", np.r_[1e4, np.ones(7)]),
        ("tension", np.ones(6)),
        ("tension", None),
        ("wrench", np.array([0.1, 0, 20.0, 0, 0, 0])),
        ("wrench", np.array([0.1, 0, np.inf, 0, 0, 0])),
        ("wrench", None),
        ("capstan_travel", np.array([np.nan, 0, 0, 0])),
        ("capstan_travel", None),
        ("wrench_saturated", np.r_[False, True, False, False, False, False]),
        ("wrench_saturated", None),
    ):
        out.append(Frame(t, dict(stamps), **{**good, key: value}))
    for stream in ("ft", "gauges", "encoder"):
        out.append(Frame(t, {**stamps, stream: t - 0.5}, **good))
        out.append(Frame(t, {**stamps, stream: t - 0.5}, **{**good, "capstan_travel": None}))
    return out


def test_one_unconverged_candidate_of_a_batch_scores_inf(batch):
    """A batch whose one candidate did not converge: that slot's cost and chi^2 are inf, the
    others' the batch scores', as the scores of the frames give them."""
    from ccrobot.estimation.geometry import backbone_frames

    solver, t, s, force, _ = batch
    f2 = float(force @ force)
    fhat = force / np.sqrt(f2)
    wc = np.r_[force, 0.0, 1e-3, 0.0]
    cov = np.eye(6) * 1e-4
    length, length_std = np.zeros(8), np.full(8, 2e-5)
    for bad in range(3):
        r = solver.solve_candidates(t, force, s[:3])
        r.status[bad] = 2  # (MAX_ITERATIONS: the candidate left unconverged)
        pos, tan, cone = np.full(3, 1e-4), np.full(3, 0.01), np.full(3, 0.03)
        cache = CandidateCache()
        cache.clear(3)
        win = cache.window(cache.score(s[:3], r, solver.model, wc, cov, fhat, f2, pos, tan,
                                       cone, length, length_std, 0.5, np.zeros((3, 3))))  # fmt: skip
        point, rot = backbone_frames(solver.model, r, s[:3])
        ref = weighted_scores_of_frames(point, rot, np.asarray(r.cable_length_change),
                                        r.converged, wc, cov, force, pos, length, length_std,
                                        tan, 0.5, None, cone)  # fmt: skip
        assert not win.converged[bad] and np.isinf(win.cost[bad]) and np.isinf(win.chi2[bad])
        assert np.isfinite(np.delete(win.cost, bad)).all()
        for name in ("cost", "chi2", "converged"):
            np.testing.assert_array_equal(getattr(win, name), getattr(ref, name), err_msg=name)


def test_input_fast_path_equals_the_checks_one_by_one(monkeypatch):
    """Every frame gets from the fast path what the checks one by one give it (status and
    detail, or the same arrays); the flagged ones are flagged."""
    import ccrobot.estimation.inputs as inputs

    frames = _frames()
    fast = [frame_inputs(f, 0.01, np.array(WRENCH_RANGE)) for f in frames]
    monkeypatch.setattr(inputs, "_fast_inputs", lambda *a: None)
    slow = [frame_inputs(f, 0.01, np.array(WRENCH_RANGE)) for f in frames]
    flagged = 0
    for a, b in zip(fast, slow, strict=True):
        assert isinstance(a[0], EstimateStatus) == isinstance(b[0], EstimateStatus)
        if isinstance(a[0], EstimateStatus):
            assert a == b
            flagged += 1
            continue
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    assert flagged >= 11
