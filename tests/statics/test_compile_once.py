"""Cold start: the demo's solves compile every kernel once (no second signature from a literal
argument or an omitted default), and a process that only solves does not compile the evaluation path. Checked in a fresh
process with an empty compiled-code cache (a warm cache loads only the entry points, so their
callees would show no signatures at all): the process of the ``cold_statics`` fixture
(statics/cold_start.py), whose signatures are read right after the demo's solves."""

from __future__ import annotations

import pytest


@pytest.mark.slow
def test_demo_compiles_each_kernel_once(cold_statics):
    sigs = cold_statics.signatures
    compiled = {k: v for k, v in sigs.items() if v}
    assert "ccrobot.statics._entry.solve_range" in compiled
    assert "ccrobot.statics._kernel._iteration_map" in compiled  # compiled, not cached
    # a second signature is a second compile of the same code (a literal argument, an
    # omitted default, a read-only array were each one)
    twice = {k: v for k, v in compiled.items() if len(v) > 1}
    assert not twice, twice
    # the kernels the demo's solves compile, numba's own helpers aside: 34 (the entry point
    # solve_range, the three buffer-slicing helpers (one signature each: cheaper than
    # inlining them at some 35 call sites), the outputs and the physics below; one more is a
    # new compiled function on the demo's path: inline thin ones, see docs/speed.md)
    own = [k for k in compiled if k.startswith("ccrobot.")]
    assert len(own) <= 34, sorted(own)
    # solving only: the evaluation entry point and the inlined helpers never compile on their
    # own (solve_one is inlined into the entry point: one level less of re-optimising the
    # whole tree below it)
    for name in (
        "evaluate_serial",
        "evaluate_one",
        "solve_one",
        "_element_inputs",
        "_element_outputs",
        "model_views",
    ):
        key = (
            f"ccrobot.statics._entry.{name}"
            if name not in ("evaluate_one", "solve_one")
            else f"ccrobot.statics._kernel.{name}"
        )
        assert key in sigs and not sigs[key], key
    # the outputs are compiled on their own, once: inlined into the entry point they made its
    # compile dearer than the two apart (docs/speed.md, "Cold start")
    assert len(sigs["ccrobot.statics._outputs.outputs"]) == 1
