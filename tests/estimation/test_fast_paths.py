"""The estimator's speed paths give the same estimates as the plain ones: the tracking
windows of a track at the tip face solved ahead in one batch (``_follow``'s ``ahead``)
against one solve per window and the windows' shared candidates against every window solved
whole (to round-off: a shared site is matched to 0.93 nm), the re-acquisition spread over
updates against the whole grid in one update and the force-only path against the full
update (exactly); and the work of an update is bounded. On the tip-weight protocol, where these paths are taken (a twin
``contact`` session, seed 0, quick: data from the twin's rod model and sensors, not from the
estimator's own model)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ccrobot.bench.perception import estimator_for_session
from ccrobot.estimation import ContactEstimator, EstimateStatus
from ccrobot.twin import run_protocol

N_FRAMES = 1200  # 0.3 s tare window, then the weight's stroke


@pytest.fixture(scope="module")
def session():
    return run_protocol("contact", seed=0, quick=True)


@pytest.fixture(scope="module")
def default_run(session):
    """The default estimator over the first ``N_FRAMES`` frames, run once for the five tests
    that compare it with other settings (each ran it itself before: ~1 s of CPU a run),
    watched by wrappers that pass every call through unchanged: ``ahead`` the sizes of the
    windows solved ahead (``_follow``'s ``ahead``), per update ``sites`` the candidate sites
    solved and ``singles`` the single solves (counted at the solver), ``rows`` the estimates'
    rows (taken at once), ``estimates`` the estimates, ``est`` the estimator after the run."""
    run = SimpleNamespace(ahead=[], sites=[], singles=[], rows=[], estimates=[])
    plain_follow = ContactEstimator._follow

    def counted(self, score, dof, L, ahead=None):
        def spy(s):
            run.ahead.append(s.size)
            return ahead(s)

        return plain_follow(self, score, dof, L, None if ahead is None else spy)

    est = run.est = estimator_for_session(session)
    cand, single = est.solver.solve_candidates, est.solver.solve

    def solve_candidates(T, force, s, **kw):
        run.sites[-1].extend(np.atleast_1d(s).tolist())
        return cand(T, force, s, **kw)

    def solve(T, **kw):
        run.singles[-1] += 1
        return single(T, **kw)

    est.solver.solve_candidates, est.solver.solve = solve_candidates, solve
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ContactEstimator, "_follow", counted)
        for k, f in enumerate(session.frames(clock="ft")):
            if k >= N_FRAMES:
                break
            run.sites.append([])
            run.singles.append(0)
            e = est.update(f)
            run.estimates.append(e)
            run.rows.append(e.as_row())
    return run


def _estimates(est, rec):
    out = []
    for k, f in enumerate(rec.frames(clock="ft")):
        if k >= N_FRAMES:
            break
        out.append(est.update(f).as_row())
    return out


def _same_to_roundoff(got, ref):
    """Every field of two runs' estimates: flags, statuses and counts exactly, numbers to
    round-off (relative 1e-9; NaN where NaN). The update's cache matches a site to 0.93 nm
    (``candidates.MATCH``): where one path solves a site by one sum and the other takes the
    same site, an ulp or two away, from an earlier batch, the shapes differ in their last
    bits."""
    for a, b in zip(got, ref, strict=True):
        for key in a:
            x, y = np.asarray(a[key]), np.asarray(b[key])
            if x.dtype.kind == "f":
                np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-15, err_msg=key)
            else:
                np.testing.assert_array_equal(x, y, err_msg=key)


def test_windows_solved_ahead_equal_one_solve_per_window(session, default_run, monkeypatch):
    plain_follow = ContactEstimator._follow
    got = default_run.rows
    assert len(default_run.ahead) > 100  # the batched path was taken (a track at the tip face)
    monkeypatch.setattr(
        ContactEstimator,
        "_follow",
        lambda self, score, dof, L, ahead=None: plain_follow(self, score, dof, L, None),
    )
    ref = _estimates(estimator_for_session(session), session)
    n_ok = sum(r["status"] == 0 for r in ref)
    assert n_ok > 500
    _same_to_roundoff(got, ref)


def _counting(est):
    """Wrap the estimator's solver so that ``n[0]`` counts the candidate load cases it
    solves and ``n[1]`` its single solves (the no-contact shape, the tare's rest state)."""
    n = [0, 0]
    solver = est.solver
    cand, single = solver.solve_candidates, solver.solve

    def solve_candidates(T, force, s, **kw):
        n[0] += np.size(s)
        return cand(T, force, s, **kw)

    def solve(T, **kw):
        n[1] += 1
        return single(T, **kw)

    solver.solve_candidates, solver.solve = solve_candidates, solve
    return n


def test_candidate_solves_per_update_are_bounded(session, default_run):
    """Every update of the tip-weight session solves at most ``max_solves`` load cases
    (counted at the solver, not by the estimator), a lost track is re-acquired over several
    updates (at most ceil(24 / 8) - 1 = 2 in a row report SEARCHING), and the former
    path (the whole grid in the update that lost the track) breaks that bound on the same
    session: the bound is what the spread search buys."""
    run = default_run  # the default: a chunk of 8, a budget of 24
    assert (run.est.search_chunk, run.est.max_solves) == (8, 24)
    assert max(run.singles) <= 3  # the rest state's at the tare, a no-contact shape, a retry
    counts = {"spread": np.array([len(s) for s in run.sites])}
    statuses = {"spread": np.array([e.status for e in run.estimates])}
    searches = {"spread": (run.est.search_updates, sum(run.est.reacquired.values()))}
    for name, chunk, budget in (("whole grid", 24, 1000),):
        est = estimator_for_session(session)
        est.search_chunk, est.max_solves = chunk, budget
        est.reset()
        n = _counting(est)
        c, st = [], []
        for k, f in enumerate(session.frames(clock="ft")):
            if k >= N_FRAMES:
                break
            n[0] = n[1] = 0
            st.append(est.update(f).status)
            c.append(n[0])
            assert n[1] <= 3  # the rest state's at the tare, a no-contact shape and its retry
        counts[name], statuses[name] = np.array(c), np.array(st)
        searches[name] = (est.search_updates, sum(est.reacquired.values()))
    assert counts["spread"].max() <= 24
    assert counts["whole grid"].max() > 24
    assert searches["spread"][0] > 100 and searches["spread"][1] > 100  # tracks were lost
    assert not np.any(statuses["whole grid"] == EstimateStatus.SEARCHING)
    searching = np.r_[0, statuses["spread"] == EstimateStatus.SEARCHING, 0].astype(int)
    runs = np.diff(np.flatnonzero(np.diff(searching)))[::2]
    assert runs.size == 0 or runs.max() <= 2


def test_the_smallest_budget_still_tracks(session):
    """A budget of 3 solves (one window) and a chunk of 3: every update within it, no
    exception, searches that end in OK estimates."""
    est = estimator_for_session(session)
    est.search_chunk, est.max_solves = 3, 3
    est.reset()
    n = _counting(est)
    st = []
    for k, f in enumerate(session.frames(clock="ft")):
        if k >= 700:
            break
        n[0] = 0
        st.append(est.update(f).status)
        assert n[0] <= 3
    st = np.array(st)
    assert np.sum(st == EstimateStatus.OK) > 50 and np.sum(st == EstimateStatus.SEARCHING) > 5


def test_spread_search_ends_in_the_one_update_search(session):
    """The same frame given again and again to a spread search (8 of 24 candidates per
    update, a budget of 8: a new contact searches too) gives SEARCHING until the grid's rule
    can decide (at most 3 updates), then exactly the estimate of the whole grid solved in one
    update: the shapes solved earlier are scored again against the frame, the same scores
    (the force's covariance, which spreads over the candidates solved, to 1e-9)."""
    spread = estimator_for_session(session)
    spread.max_solves = 8
    whole = estimator_for_session(session)
    whole.search_chunk, whole.max_solves = 24, 1000
    whole.reset()
    for f in session.frames(clock="ft"):
        e = spread.update(f)
        if e.status == EstimateStatus.SEARCHING:
            break
        whole.update(f)
    else:
        pytest.fail("no contact in the session")
    assert e.valid and e.contact and np.isfinite(e.s) and np.isnan(e.s_low)
    assert not e.observable and e.reason == "searching: 8 of 24 candidates"
    assert np.all(np.isfinite(e.force)) and np.all(np.isfinite(e.force_cov))
    for k in range(2):
        got = spread.update(f)
        if got.status != EstimateStatus.SEARCHING:
            break
        assert got.reason == f"searching: {16 + 8 * k} of 24 candidates"
    ref = whole.update(f)
    assert ref.status == got.status == EstimateStatus.OK
    for key, a in got.as_row().items():
        if key in ("force_std", "force_cov"):  # the force's spread over the candidates
            # solved: those left unsolved weigh exp(-Delta cost / 2) ~ 0 in it
            np.testing.assert_allclose(a, ref.as_row()[key], rtol=1e-9, atol=0, err_msg=key)
            continue
        np.testing.assert_array_equal(np.asarray(a), np.asarray(ref.as_row()[key]), err_msg=key)
    assert got.reason == ref.reason == ""


def test_force_only_is_the_updates_force_at_its_location(session):
    """Right after a full update, the force-only path on the same frame gives that update's
    force (the GLS gain of the located candidate applied to the step-1 wrench: 1e-12 N),
    the flags of a bad sample (a budget of 8: SEARCHING updates too)."""
    est = estimator_for_session(session)
    est.max_solves = 8
    assert est.force_only(next(session.frames(clock="ft"))).status == EstimateStatus.UNTARED
    seen = set()
    for k, f in enumerate(session.frames(clock="ft")):
        if k >= N_FRAMES:
            break
        e = est.update(f)
        if not (est.tared and e.valid):
            continue
        fo = est.force_only(f)
        seen.add(e.status)
        assert fo.valid == e.valid and fo.contact == e.contact, (e, fo)
        if e.status == EstimateStatus.NO_CONTACT:
            assert fo.status == EstimateStatus.NO_CONTACT and not np.any(fo.force)
        else:
            assert fo.status == EstimateStatus.OK
            np.testing.assert_allclose(fo.force, e.force, rtol=0, atol=1e-12)  # N
    assert {EstimateStatus.OK, EstimateStatus.SEARCHING} <= seen
    bad = f.__class__(f.time, f.stamps, tension=np.full(8, np.nan), wrench=f.wrench)
    assert est.force_only(bad).status == EstimateStatus.BAD_INPUT and not est.force_only(bad).valid
    w = np.array(f.wrench, float)
    w[2] = 1e3  # N, beyond the F/T range
    sat = f.__class__(f.time, f.stamps, tension=f.tension, wrench=w)
    assert est.force_only(sat).status == EstimateStatus.SATURATED


def test_windows_reuse_the_candidates_of_earlier_windows(session, default_run):
    """A window that shares candidates with an earlier window of the same update takes them
    from the update's cache (``reuse_candidates``) and solves only the rest: the estimates
    of solving every window whole (each window's sums as they are), to round-off
    (:func:`_same_to_roundoff`), with fewer load cases solved (counted at the solver)."""
    got = {True: default_run.rows}  # the default reuses them
    n = {True: sum(len(s) for s in default_run.sites)}
    assert default_run.est.reuse_candidates
    for reuse in (False,):
        est = estimator_for_session(session)
        est.reuse_candidates = reuse
        count = _counting(est)
        got[reuse] = _estimates(est, session)
        n[reuse] = count[0]
    assert sum(r["status"] == 0 for r in got[True]) > 500
    assert n[True] < 0.85 * n[False], n  # 5977 of 7505 load cases
    _same_to_roundoff(got[True], got[False])


def test_the_force_only_snapshot_travels_and_gives_the_same_force(session):
    """The force-only snapshot pickled (as a worker process sends it) and applied to later
    frames gives what the estimator's own force_only gives on them, bit for bit."""
    import pickle

    from ccrobot.estimation.force_only import force_from_state

    est = estimator_for_session(session)
    frames = list(session.frames(clock="ft"))[:N_FRAMES]
    checked = 0
    for k, f in enumerate(frames[:-5]):
        est.update(f)
        if not est.tared or k % 50:
            continue
        state = pickle.loads(pickle.dumps(est.force_only_state()))
        for g in frames[k + 1 : k + 5]:
            a, b = force_from_state(state, g), est.force_only(g)
            assert (a.status, a.contact, a.valid) == (b.status, b.contact, b.valid)
            np.testing.assert_array_equal(a.force, b.force)
            checked += a.contact
    assert checked > 20  # frames with a located contact among them


def _located(session):
    """An estimator run on ``session`` up to a frame with a located contact (after 400)."""
    est = estimator_for_session(session)
    for k, f in enumerate(session.frames(clock="ft")):
        e = est.update(f)
        if est.tared and e.status == EstimateStatus.OK and k > 400:
            return est, f
    pytest.fail("no located contact")


def test_the_force_only_snapshot_carries_the_lateral_retare(session):
    """The lateral F/T bias re-tared on no-contact frames goes into the snapshot: with a
    re-tared bias b (2,) the force-only force falls by exactly the gain's lateral columns
    times b (the path is linear in the step-1 wrench), through the pickled snapshot too."""
    import pickle

    from ccrobot.estimation.force_only import force_from_state

    est, f = _located(session)
    est.retare.reset()
    plain = est.force_only(f)
    b = np.array([1.5e-3, -0.8e-3])  # N: a re-tared lateral bias
    for j in range(est.retare.min_frames):
        est.retare.add(f.time - 1e-3 * j, b)
    state = pickle.loads(pickle.dumps(est.force_only_state()))
    for got in (est.force_only(f), force_from_state(state, f)):
        assert plain.contact and got.contact and est.retare.time is not None
        want = plain.force - est._gain[:, :2] @ b
        np.testing.assert_allclose(got.force, want, rtol=0, atol=1e-12)  # N
        assert np.linalg.norm(got.force - plain.force) > 1e-4  # N: the bias did move it


def test_the_force_only_snapshot_carries_the_moment_retare(session):
    """The moments' bias re-tared on no-contact frames goes into the snapshot too: with a
    re-tared moment bias m (3,) the force-only force falls by exactly the gain's moment
    columns times m, through the pickled snapshot too."""
    import pickle

    from ccrobot.estimation.force_only import force_from_state

    est, f = _located(session)
    est.retare.reset()
    est.moment_retare.reset()
    plain = est.force_only(f)
    m = np.array([2e-4, -1e-4, 1e-5])  # N m: a re-tared moment bias
    for j in range(est.moment_retare.min_frames):
        est.moment_retare.add(f.time - 1e-3 * j, m, f.tension)
    state = pickle.loads(pickle.dumps(est.force_only_state()))
    for got in (est.force_only(f), force_from_state(state, f)):
        assert plain.contact and got.contact and est.moment_retare.time is not None
        want = plain.force - est._gain[:, 3:] @ m
        np.testing.assert_allclose(got.force, want, rtol=0, atol=1e-12)  # N
        assert np.linalg.norm(got.force - plain.force) > 1e-4  # N: the bias did move it


def test_a_track_at_the_tip_ends_in_a_one_sided_interval(session, default_run):
    """On the tip-weight session the track sits at the tip, where the tip candidate's score
    often lies within the interval's level of the minimum: with ``one_sided_tip`` (off by
    default) such an update reports the one-sided interval [lo, L] (the end cut the bound,
    the location inside it) instead of re-acquiring on the grid: far fewer lost tracks and
    grid solves, and no update over the budget."""
    plain = default_run  # the default: not one-sided
    assert not plain.est.one_sided_tip
    most = max(len(s) for s in plain.sites)
    got = {False: (sum(plain.est.reacquired.values()), plain.est.search_updates, most, None)}
    # the weight hangs from the tare on: no frame is free, so neither re-tare nor the axial
    # level ever acts (docs/perception.md, "The tip weight, free direction"): the default run
    # and the one-sided run below
    est = plain.est
    assert est.axial_retare.n == est.moment_retare.n == est.retare.n == 0
    assert est.axial_level.scale == 1.0 and est.moment_retare.scale == 1.0
    for one_sided in (True,):
        est = estimator_for_session(session)
        est.one_sided_tip = one_sided
        n = _counting(est)
        most, rows = 0, []
        for k, f in enumerate(session.frames(clock="ft")):
            if k >= N_FRAMES:
                break
            n[0] = 0
            rows.append(est.update(f))
            most = max(most, n[0])
        got[one_sided] = (sum(est.reacquired.values()), est.search_updates, most, rows)
        # the weight hangs from the tare on: no frame is free, so neither re-tare nor the
        # axial level ever acts (docs/perception.md, "The tip weight, free direction")
        assert est.axial_retare.n == est.moment_retare.n == est.retare.n == 0
        assert est.axial_level.scale == 1.0 and est.moment_retare.scale == 1.0
    lost_plain, search_plain, _, _ = got[False]
    lost, search, most, rows = got[True]
    # (45 of 105 lost tracks, 46 of 106 grid searches with the end face's position prior
    # without the friction's lever, which left the plain path fewer lost tracks; 52 of 146
    # and 53 of 147 with it)
    assert lost_plain > 100 and lost < lost_plain / 2, (lost, lost_plain)
    assert search < search_plain / 2 and most <= 24, (search, search_plain, most)
    L = estimator_for_session(session).model.length
    ok = [e for e in rows if e.status == EstimateStatus.OK]
    one_sided = [e for e in ok if e.s < L and e.s_high == L]  # (the tip's own rule: s = L)
    assert len(ok) > 500 and len(one_sided) > 100
    for e in ok:  # m: a closed lower end below the tip (a profile's crossing may lie within
        # 0.1 mm of it: 85 um on one update of the present session), the location inside the
        # interval, which reaches past the location unless that is the tip itself
        assert 0.0 < e.s_low <= e.s <= e.s_high <= L and e.s_low < L
        assert e.s_high > e.s or e.s == L


def test_no_update_solves_one_site_twice_an_ulp_apart(session, default_run, monkeypatch):
    """Candidates are matched to ``candidates.MATCH`` (0.93 nm): no update of the
    tip-weight session solves two candidates less than 1 nm apart yet not equal (one site
    reached by two sums, an ulp or two apart: a moved window's (c + h) - h, the tip as
    (L - h) + h), while with exact matching many updates do (counted at the solver)."""
    import ccrobot.estimation.candidates as candidates

    def near_twins(est):
        seen, total = [], 0
        cand = est.solver.solve_candidates

        def solve_candidates(T, force, s, **kw):
            seen.extend(np.atleast_1d(s).tolist())
            return cand(T, force, s, **kw)

        est.solver.solve_candidates = solve_candidates
        for k, f in enumerate(session.frames(clock="ft")):
            if k >= N_FRAMES:
                break
            seen.clear()
            est.update(f)
            total += int(np.count_nonzero(np.diff(np.unique(seen)) < 1e-9))  # [m]
        return total

    twins = sum(int(np.count_nonzero(np.diff(np.unique(s)) < 1e-9)) for s in default_run.sites)
    assert twins == 0  # the default run's candidates
    monkeypatch.setattr(candidates, "_PER_M", 2.0**70)  # every float its own key: exact
    assert near_twins(estimator_for_session(session)) > 100
