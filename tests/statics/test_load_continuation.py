"""The load continuation's bounds (ccrobot.numerics.continuation, docs/model.md section 6): at
most CONTINUATION_MAX_CUTS halvings of the step in a row, no step below CONTINUATION_MIN_STEP,
CONTINUATION_MAX_ATTEMPTS attempts in all; the compiled kernel and the loop reference agree.

A tight iteration budget (``max_iter``) makes the load path long: each attempt converges only
from a near shape, so the step has to stay small, which is how these tests reach each bound
on a cheap one-cable `single` case."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.numerics import (
    CONTINUATION_FIRST_STEP,
    CONTINUATION_MAX_ATTEMPTS,
    CONTINUATION_MAX_CUTS,
    CONTINUATION_MIN_STEP,
)
from ccrobot.statics import STATUS_REASONS, Status
from statics.cases import tensions

OLD_MAX_ATTEMPTS = 24  # the bound on attempts in all before the bounds on the step


def test_the_bounds():
    # 12 halvings of the first step reach the smallest step; a path without failures needs
    # 3 attempts (0.25, 0.75, 1)
    assert CONTINUATION_MIN_STEP == CONTINUATION_FIRST_STEP / 2**CONTINUATION_MAX_CUTS
    assert CONTINUATION_MAX_ATTEMPTS == 96
    # the status' reason names the three bounds
    reason = STATUS_REASONS[Status.NO_EQUILIBRIUM_ON_LOAD_PATH]
    assert f"below 2^{int(np.log2(CONTINUATION_MIN_STEP))} of the load" in reason
    assert f"{CONTINUATION_MAX_CUTS} halvings in a row" in reason
    assert f"{CONTINUATION_MAX_ATTEMPTS} attempts" in reason


@pytest.mark.parametrize(("max_iter", "c1"), [(4, 6.0), (6, 8.0)])
def test_a_path_longer_than_the_old_budget_converges(single, max_iter, c1):
    """With 4 (6) iterations per attempt, C1 = 6 N (8 N) needs more than 24 attempts (failures
    between the successes): it converges, to the equilibrium of the default solve, and the
    loop reference takes the same path."""
    t = tensions(C1=c1)
    res = ccrobot.solve(single, t, max_iter=max_iter)
    assert res.status == Status.CONVERGED and res.load_fraction == 1.0
    # every attempt takes at most max_iter map evaluations: more than 24 attempts were made
    assert res.iterations > max_iter * (1 + OLD_MAX_ATTEMPTS)
    ref = ccrobot.solve(single, t)
    # both converged to tol 1e-8 (state): the tips agree far below a micrometre [m]
    np.testing.assert_allclose(res.tip_position, ref.tip_position, rtol=0, atol=1e-8)
    loop = ccrobot.solve(single, t, max_iter=max_iter, method="loop")
    assert loop.status == res.status and loop.iterations == res.iterations


def test_halvings_in_a_row_end_the_path(single):
    """One iteration per attempt: every attempt fails, so the path from lambda = 0 halves the
    first step CONTINUATION_MAX_CUTS times and stops at the next failure:
    no_equilibrium_on_load_path at load_fraction 0, after the direct attempt and 13 attempts
    (the old rule made 24)."""
    t = tensions(C1=9.0)
    for method in ("fast", "loop"):
        res = ccrobot.solve(single, t, max_iter=1, method=method)
        assert res.status == Status.NO_EQUILIBRIUM_ON_LOAD_PATH
        assert res.load_fraction == 0.0
        assert res.iterations == 1 + CONTINUATION_MAX_CUTS + 1, method


def test_the_attempts_in_all_end_a_path_that_keeps_failing(single):
    """Five iterations per attempt at C1 = 9 N: the path alternates success and failure at a
    step that does not shrink, so it ends on the attempts in all, short of the load, kernel
    and loop reference at the same lambda."""
    t = tensions(C1=9.0)
    res = ccrobot.solve(single, t, max_iter=5)
    assert res.status == Status.NO_EQUILIBRIUM_ON_LOAD_PATH
    assert 0.5 < res.load_fraction < 1.0
    # more than the old 24 attempts, at most the direct one and 96
    assert 5 * (1 + OLD_MAX_ATTEMPTS) < res.iterations <= 5 * (1 + CONTINUATION_MAX_ATTEMPTS)
    loop = ccrobot.solve(single, t, max_iter=5, method="loop")
    assert loop.load_fraction == res.load_fraction and loop.iterations == res.iterations


def test_single_closing_notches_needs_no_continuation(single):
    """`single`, C1 = 20-24 N every 0.01 N (4-6 notches closed): every case converges in its
    direct attempt (at most 11 iterations), so a solve there that ends on the load path
    (status 6) cannot come from the continuation's bounds."""
    t = np.linspace(20.0, 24.0, 401)[:, None] * tensions(C1=1.0)
    res = ccrobot.solve(single, t, continuation=False)
    assert np.all(res.converged)
    assert res.iterations.max() <= 11
    assert np.all(np.count_nonzero(res.closed_notches, axis=-1) >= 4)
