"""Multi-start identification (``ccrobot.identify.multistart``): the seeded starting points,
``identify(start=...)``, a case where the prior's start stops on a bound and other starts
find the minimum (reported as a distinct minimum), a two-worker LocalCluster equal to the
in-process run bit for bit, no start converging, and ``ccrobot identify --starts``."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ccrobot.identify import (
    apply_parameters,
    identify,
    identify_multistart,
    parameters_from_names,
    start_points,
)
from ccrobot.identify.multistart import _choose
from identify.test_identify import _synthetic

NAMES = ["root_length", "E"]
OPTIONS = {"angle_sigma": np.radians(0.1)}


@pytest.fixture(scope="module")
def case(single_linear):
    """single-linear: root length prior 0 (its lower bound), truth 0.45 dL/w and E +5 %
    (collinear with the root length here: E is held), 8-frame strokes to 5 N, seed 3."""
    params = parameters_from_names(single_linear, NAMES)
    truth = apply_parameters(single_linear, params, [0.45, 1.05])
    return single_linear, _synthetic(truth, seed=3, n=8, top=5.0)


def test_start_points_are_seeded_and_in_the_middle_half(single, dual):
    names = ["root_length", "thickness", "E_m", "eps_onset"]
    x = start_points(dual, names, starts=6, seed=4)
    params = parameters_from_names(dual, names)
    prior = np.array([p.prior for p in params])
    assert x.shape == (6, len(params))
    np.testing.assert_array_equal(x[0], prior)  # start 0: the prior
    for j, p in enumerate(params):
        if p.prior_sigma is not None:  # per-beam thickness (regularised): at the prior
            np.testing.assert_array_equal(x[:, j], p.prior)
        else:
            lo, hi = p.prior - (p.prior - p.lower) / 2, p.prior + (p.upper - p.prior) / 2
            assert np.all((x[1:, j] >= lo) & (x[1:, j] <= hi)), p.name
            assert np.unique(x[1:, j]).size == 5, p.name  # drawn, not copies
    np.testing.assert_array_equal(x, start_points(dual, names, starts=6, seed=4))
    assert not np.array_equal(x, start_points(dual, names, starts=6, seed=5))
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="starts"):
            start_points(single, ["E_m"], starts=bad)


def test_identify_starts_where_asked(case):
    robot, data = case
    a = identify(robot, data, NAMES, **OPTIONS)
    b = identify(robot, data, NAMES, start={"root_length:A": 0.3}, **OPTIONS)
    assert a.options["start"] == {"root_length:A": 0.0, "E": 1.0}
    assert b.options["start"] == {"root_length:A": 0.3, "E": 1.0}
    assert not np.array_equal(a.x, b.x)  # the optimiser went elsewhere
    np.testing.assert_array_equal(a.x_prior, b.x_prior)  # the prior did not move
    assert a.held == b.held  # decided at the prior, not at the start
    for bad, msg in (
        ({"E_m": 1.0}, "unknown parameter"),
        ({"E": float("nan")}, "finite number"),
        ({"E": True}, "finite number"),
        ([0.3, 1.0], "must map"),
    ):
        with pytest.raises(ValueError, match=msg):
            identify(robot, data, NAMES, start=bad, **OPTIONS)


def test_other_starts_find_the_minimum_the_prior_misses(case):
    """From the prior (root length 0, on its bound) the fit stops on the bound with a robust
    cost 410; starts 1 and 2 reach 0.390 dL/w at cost 42.6 (docs/identify.md), agreeing with
    each other within 2 standard errors: start 0 is a distinct minimum, the best is kept."""
    robot, data = case
    ms = identify_multistart(robot, data, NAMES, starts=3, seed=0, workers=0, **OPTIONS)
    cost = [r.residual_stats["cost"] for r in ms.results]
    assert all(r.converged for r in ms.results)
    assert cost[0] == pytest.approx(410.2, abs=0.1)
    assert cost[1] == pytest.approx(42.63, abs=0.01) and cost[2] == pytest.approx(42.63, abs=0.01)
    assert ms.best_index in (1, 2) and ms.best is ms.results[ms.best_index]
    assert ms.best.residual_stats["cost"] == min(cost)
    assert ms.distinct == [0] and not ms.agree
    j = [p.name for p in ms.best.parameters].index("root_length:A")
    assert ms.results[0].x[j] < 1e-6  # stopped on the bound
    assert ms.best.x[j] == pytest.approx(0.390, abs=0.001)
    other = ms.results[3 - ms.best_index]
    assert abs(other.x[j] - ms.best.x[j]) < 2 * ms.best.standard_error[j]
    rows = ms.rows()
    assert [r["best"] for r in rows].count(True) == 1 and rows[0]["distinct"]
    assert rows[1]["start:root_length:A"] == ms.starts[1, j]
    # a start within 2 standard errors of the best is not distinct; beyond them it is
    near = replace(other, x=ms.best.x + 1.9 * np.nan_to_num(ms.best.standard_error))
    far = replace(other, x=ms.best.x + 2.1 * np.nan_to_num(ms.best.standard_error))
    assert _choose([ms.best, near]) == (0, [])
    assert _choose([ms.best, far]) == (0, [1])


def test_two_worker_cluster_equals_in_process(case):
    """The workers are forked from a forkserver that imported the identification once
    (tests/cluster_workers.py)."""
    from cluster_workers import forked_workers

    robot, data = case
    here = identify_multistart(robot, data, NAMES, starts=3, seed=1, workers=0, **OPTIONS)
    done = []
    with forked_workers():
        dask = identify_multistart(
            robot,
            data,
            NAMES,
            starts=3,
            seed=1,
            workers=2,
            progress=lambda d, n: done.append((d, n)),
            timeout=300,
            **OPTIONS,
        )
    np.testing.assert_array_equal(here.starts, dask.starts)
    for a, b in zip(here.results, dask.results, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        assert a.residual_stats["cost"] == b.residual_stats["cost"]
    assert (here.best_index, here.distinct) == (dask.best_index, dask.distinct)
    assert done == [(1, 3), (2, 3), (3, 3)]


def test_a_fit_that_did_not_converge_is_kept_only_when_none_did(case):
    """Out of budget (2 evaluations): start 0 stops at once on the bound (converged, cost
    410), starts 1 and 2 do not converge (cost 44 and 109): start 0 is kept, not the lower
    unconverged cost. With no start converged, the lowest cost is kept (and says so)."""
    robot, data = case
    ms = identify_multistart(robot, data, NAMES, starts=3, workers=0, max_evaluations=2, **OPTIONS)
    assert [r.converged for r in ms.results] == [True, False, False]
    cost = [r.residual_stats["cost"] for r in ms.results]
    assert cost[1] < cost[0]
    assert ms.best_index == 0 and ms.distinct == []  # only converged starts are compared
    none = [replace(r, converged=False) for r in ms.results]
    assert _choose(none) == (int(np.argmin(cost)), [])
    assert "did not converge" in ms.results[1].message
    with pytest.raises(ValueError, match="sets 'log'"):
        identify_multistart(robot, data, NAMES, starts=2, workers=0, log=print)
