"""A batch whose buffers would exceed the Solver's memory budget is refused with a clear
ValueError before anything is allocated (never a swapping machine); within the budget, and
with the light output's smaller buffers, it is solved."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import _layout
from ccrobot.statics._views import LAZY_FIELDS

ROBOT = ccrobot.load_robot("dual-linear")


def _per_case_bytes(solver):
    m = solver
    inputs = sum(int(np.prod(s)) for _, s in _layout.input_shapes(m.n_beams, m._nc, m._J))
    return 8 * (m._out_size + inputs + 2)


def test_output_size_is_what_a_result_holds():
    """The per-case output the budget counts is the sum of the result's arrays."""
    for full in (True, False):
        solver = ccrobot.Solver(ROBOT, full_output=full)
        res = solver.solve(np.zeros((2, 8)), parallel=False)
        held = sum(
            getattr(res, f).nbytes
            for f in LAZY_FIELDS
            if getattr(res, f) is not None and f not in ("status", "iterations")
        )
        assert held == 2 * 8 * solver._out_size, full


def test_over_budget_batch_is_refused_with_the_figures():
    solver = ccrobot.Solver(ROBOT, memory_budget=1e6)  # [bytes]
    per_case = _per_case_bytes(solver)
    B = int(1e6 // per_case) + 1  # one case more than fits
    with pytest.raises(ValueError, match=rf"batch of {B:,} load cases") as err:
        solver.solve(np.zeros((B, 8)))
    msg = str(err.value)
    assert "memory budget of 0.001 GB" in msg and "full_output=False needs" in msg
    assert f"{per_case / 1e3:.1f} kB per case" in msg
    res = solver.solve(np.zeros((B - 1, 8)), parallel=False)  # fits: solved
    assert res.status.shape == (B - 1,) and bool(np.all(res.converged))
    # a contact batch and the candidate search are counted the same way
    with pytest.raises(ValueError, match="memory budget"):
        solver.solve(np.zeros(8), contacts=ccrobot.Contact([0.0, 0.01, 0.0], s=np.full(B, 0.01)))
    with pytest.raises(ValueError, match="memory budget"):
        solver.solve_candidates(np.zeros(8), np.array([0.0, 0.01, 0.0]), np.full(B, 0.01))


def test_light_output_fits_more_cases():
    full = ccrobot.Solver(ROBOT, memory_budget=1e6)
    light = ccrobot.Solver(ROBOT, memory_budget=1e6, full_output=False)
    B = int(1e6 // _per_case_bytes(full)) + 1
    assert _per_case_bytes(light) < _per_case_bytes(full) / 3
    with pytest.raises(ValueError):
        full.solve(np.zeros((B, 8)))
    assert light.solve(np.zeros((B, 8)), parallel=False).converged.all()


def test_default_budget_is_half_the_available_memory(monkeypatch):
    monkeypatch.setattr(_layout, "available_memory_bytes", lambda: 2e6)  # [bytes]
    solver = ccrobot.Solver(ROBOT)
    B = int(1e6 // _per_case_bytes(solver)) + 1
    with pytest.raises(ValueError, match=r"50% of the 0.0 GB available"):
        solver.solve(np.zeros((B, 8)))
    assert solver.solve(np.zeros((B - 1, 8)), parallel=False).converged.all()
    monkeypatch.undo()
    assert 0 < _layout.available_memory_bytes() < np.inf


@pytest.mark.parametrize("bad", [0, -1.0, "1e9", True, float("nan")])
def test_bad_memory_budget(bad):
    with pytest.raises(ValueError, match="memory_budget"):
        ccrobot.Solver(ROBOT, memory_budget=bad)


def test_documented_bytes_per_case():
    """docs/speed.md: 17.4 kB per case on dual with full output (14.8 kB of outputs, the rest
    inputs), 4.7 kB with full_output=False."""
    robot = ccrobot.load_robot("dual")
    full = ccrobot.Solver(robot)
    light = ccrobot.Solver(robot, full_output=False)
    assert _per_case_bytes(full) == 17416 and 8 * full._out_size == 14832
    assert _per_case_bytes(light) == 4680
    # half of 32 GB available: about 0.9 million full cases, 3.4 million light ones
    assert round(16e9 / 17416 / 1e5) / 10 == 0.9 and round(16e9 / 4680 / 1e5) / 10 == 3.4
