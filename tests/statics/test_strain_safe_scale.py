"""ccrobot.statics.strain_safe_scale: the largest factor on a tension set that keeps every
beam within the robot's strain limit (docs/model.md section 5)."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import ScaleStatus, Status, strain_safe_scale

XTOL = 1e-6  # [-] the default bracket width


@pytest.fixture(scope="module")
def dual_solver(dual):
    return ccrobot.Solver(dual)


@pytest.fixture(scope="module")
def single_solver(single):
    return ccrobot.Solver(single)


def peak(solver, t, **kw):
    res = solver.solve(t, **kw)
    assert np.all(res.converged)
    return res.peak_strain.max(axis=-1)


def test_two_cables_past_the_limit_are_scaled_onto_it(dual_solver):
    """C1 = 9.5 N (A) with C2 = 4.3 N (B): each within its own range, together past 8 %; the
    scale brackets the limit to XTOL: within at scale, beyond at upper = scale + <= XTOL."""
    t = np.array([9.5, 4.3, 0, 0, 0, 0, 0, 0])
    assert peak(dual_solver, t) > 0.08
    out = strain_safe_scale(dual_solver, t)
    assert out.status == ScaleStatus.LIMIT_REACHED and out.solve_status == Status.CONVERGED
    s, up = float(out.scale), float(out.upper)
    assert 0.5 < s < 1.0 and 0 < up - s <= XTOL
    assert peak(dual_solver, s * t) <= 0.08 < peak(dual_solver, up * t)
    assert float(out.peak_strain) == peak(dual_solver, s * t)
    assert 0.08 - float(out.peak_strain) < 1e-6  # [-] the limit reached to 1e-6 strain


def test_one_for_sets_at_or_within_the_limit(single_solver):
    """A set scaled onto the limit comes back with 1 (WITHIN_LIMIT); so does one inside."""
    t = np.array([0, 0, 12.0, 0, 0, 0, 0, 0])  # C3 past its 9.51 N
    out = strain_safe_scale(single_solver, t)
    assert out.status == ScaleStatus.LIMIT_REACHED
    at = float(out.scale) * t
    again = strain_safe_scale(single_solver, at)
    assert again.status == ScaleStatus.WITHIN_LIMIT and float(again.scale) == 1.0
    assert np.isnan(again.upper)
    inside = strain_safe_scale(single_solver, {"C1": 5.0})
    assert inside.status == ScaleStatus.WITHIN_LIMIT and float(inside.scale) == 1.0


def test_headroom_with_max_scale_is_the_documented_tension_at_the_limit(single_solver):
    """max_scale > 1 finds the headroom: C1 = 5 N may grow to 9.96 N (the presets README's
    tension at 8 %); the paper's unloading law at 9.5 N must come down to 7.43 N."""
    up = strain_safe_scale(single_solver, {"C1": 5.0}, max_scale=3.0)
    assert float(up.scale) * 5.0 == pytest.approx(9.96, abs=0.005)  # [N]
    down = strain_safe_scale(single_solver, {"C1": 9.5}, unloading=True)
    assert float(down.scale) * 9.5 == pytest.approx(7.43, abs=0.005)  # [N]


@pytest.mark.parametrize("shape", [(3,), (2, 3)])
def test_batch_equals_single(dual_solver, shape):
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 9.5, (*shape, 8))
    out = strain_safe_scale(dual_solver, t)
    assert out.scale.shape == out.status.shape == out.peak_strain.shape == shape
    for idx in np.ndindex(shape):
        one = strain_safe_scale(dual_solver, t[idx])
        assert one.scale.shape == ()
        assert float(one.scale) == pytest.approx(out.scale[idx], abs=1e-12)
        assert int(one.status) == out.status[idx]


def test_a_failed_solve_is_its_own_status(dual):
    """A solver that cannot converge (one map evaluation, no continuation) verifies nothing:
    scale 0, SOLVE_FAILED, the solve's status and a reason that names it."""
    solver = ccrobot.Solver(dual, max_iter=1, continuation=False)
    out = strain_safe_scale(solver, np.array([[6.0, 0, 0, 0, 0, 0, 0, 0], [0.0] * 8]))
    assert list(out.status) == [ScaleStatus.SOLVE_FAILED, ScaleStatus.WITHIN_LIMIT]
    assert out.scale[0] == 0.0 and out.solve_status[0] == Status.MAX_ITERATIONS
    assert "max_iterations" in out.reasons[0] and "within" in out.reasons[1]


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(tensions=[1.0] * 7), "shape"),
        (dict(tensions=[-1.0] + [0.0] * 7), "tension"),
        (dict(tensions=[np.nan] + [0.0] * 7), "tension"),
        (dict(max_scale=0.0), "max_scale"),
        (dict(max_scale=np.inf), "max_scale"),
        (dict(max_scale=True), "max_scale"),
        (dict(xtol=0.0), "xtol"),
        (dict(xtol=0.5), "xtol"),
        (dict(grid=0), "grid"),
        (dict(grid=2.5), "grid"),
        (dict(unloading=[True, False]), "unloading"),
    ],
)
def test_bad_input(dual_solver, kw, match):
    args = dict(tensions=[1.0] + [0.0] * 7) | kw
    t = args.pop("tensions")
    with pytest.raises(ValueError, match=match):
        strain_safe_scale(dual_solver, t, **args)


def test_not_a_solver(dual):
    with pytest.raises(ValueError, match="Solver"):
        strain_safe_scale(dual, [1.0] + [0.0] * 7)
