"""A Solver's result builds its arrays on first read (ccrobot.statics._views.BufferResult):
every field equals, in value, shape and dtype, the view of the same output block built up
front (ccrobot.statics._layout.unpack_outputs), for single and batch shapes, full and light
output; and a warm single solve pays little over its compiled kernel."""

from __future__ import annotations

import dataclasses
import pickle
import time

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import _layout
from ccrobot.statics._views import LAZY_FIELDS, BufferResult
from ccrobot.statics.result import StaticsResult

ROBOT = ccrobot.load_robot("dual-linear")
FIELDS = [f.name for f in dataclasses.fields(StaticsResult)]


def _eager(solver, res):
    """The result's fields built straight from its buffers, every view up front."""
    d = res.__dict__
    batch = d["_batch_shape"]
    out = _layout.unpack_outputs(
        d["_fout"], batch, solver.n_beams, solver._J, solver._nc, solver.full_output
    )
    lengths = out.pop("cable_lengths")
    out["cable_lengths"], out["cable_length_change"] = lengths[..., 0], lengths[..., 1]
    out["status"] = d["_iout"][:, 0].reshape(batch)
    out["iterations"] = d["_iout"][:, 1].reshape(batch)
    return out


@pytest.mark.parametrize("full", [True, False])
@pytest.mark.parametrize("shape", [(), (3,), (2, 2)])
def test_every_field_equals_the_eager_view(shape, full):
    solver = ccrobot.Solver(ROBOT, full_output=full)
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 3.0, (*shape, 8))
    res = solver.solve(t, parallel=False)
    assert isinstance(res, StaticsResult) and isinstance(res, BufferResult)
    assert not set(LAZY_FIELDS) & set(res.__dict__)  # nothing built by the solve itself
    eager = _eager(solver, res)
    assert set(eager) == set(LAZY_FIELDS)
    for name in LAZY_FIELDS:
        value, ref = getattr(res, name), eager[name]
        if ref is None:
            assert value is None and not full, name
            continue
        assert value.shape == ref.shape and value.dtype == ref.dtype, name
        assert np.array_equal(value, ref, equal_nan=True), name
        assert np.shares_memory(value, ref), name  # a view of the buffer, not a copy
        assert getattr(res, name) is value, name  # built once, then kept
    assert res.status.shape == shape and res.tip_position.shape == (*shape, 3)
    assert res.info["robot"] == "dual-linear" and res.strain_limit == (ROBOT.material.strain_limit)


def test_single_solve_against_the_loop_reference_and_batch():
    """The lazy fields carry the solution: a single solve equals the same case in a batch
    (bit for bit) and the per-beam Python reference (1e-9 m on the tip)."""
    solver = ccrobot.Solver(ROBOT)
    t = np.zeros(8)
    t[0], t[1] = 2.5, 0.8
    one = solver.solve(t)
    batch = solver.solve(np.stack([np.zeros(8), t]), parallel=False)
    for name in LAZY_FIELDS:
        a, b = getattr(one, name), getattr(batch, name)
        assert np.array_equal(a, b[1], equal_nan=True), name
    loop = ccrobot.solve(ROBOT, t, method="loop")
    assert np.allclose(one.tip_position, loop.tip_position, atol=1e-9, rtol=0)  # [m]


def test_result_protocols():
    """replace, repr, pickle and the derived properties work on a lazy result."""
    res = ccrobot.Solver(ROBOT).solve({"C1": 2.0})
    moved = dataclasses.replace(res, info={"robot": "x"})
    assert moved.info == {"robot": "x"} and np.array_equal(moved.state, res.state)
    assert "tip_pose=" in repr(res)
    back = pickle.loads(pickle.dumps(res))
    for name in LAZY_FIELDS:
        a, b = getattr(back, name), getattr(res, name)
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), name
    assert back.info == res.info and back.strain_limit == res.strain_limit
    assert set(FIELDS) == {*LAZY_FIELDS, "info", "strain_limit"}
    assert bool(res.converged) and not bool(res.strain_limit_exceeded)
    assert res.min_ring_gap.shape == () and res.closed_notches.shape == (ROBOT.n_beams,)
    assert res.raise_for_status() is res


def _median_cpu_us(fn, n: int) -> float:
    times = np.empty(n)
    for k in range(n):
        t0 = time.thread_time()
        fn()
        times[k] = time.thread_time() - t0
    return float(np.median(times)) * 1e6


def test_warm_single_solve_costs_little_over_its_kernel():
    """Median CPU time of a warm Solver.solve over that of its compiled kernel call on the
    same element (dual-linear, interleaved rounds, thread CPU time). Measured 1.10-1.12 on
    the 2-core development machine; with all 18 views built per call it was 1.31 there. The
    bound 1.35 leaves room for a loaded machine and fails where the views come back eager on
    top of another microsecond of Python per call."""
    solver = ccrobot.Solver(ROBOT)
    t = np.zeros(8)
    t[0], t[1] = 2.5, 0.8
    solver.solve(t)
    kernel = solver.kernel_call(t)
    kern, full = [], []
    for _ in range(15):
        kern.append(_median_cpu_us(kernel, 100))
        full.append(_median_cpu_us(lambda: solver.solve(t), 100))
    ratio = float(np.median(full)) / float(np.median(kern))
    assert ratio <= 1.35, (ratio, np.median(full), np.median(kern))
