"""Cold start: the demo's solves compile every kernel once (no second signature from a literal
argument or an omitted default), and a process that only solves does not compile the evaluation path. Checked in a fresh
process with an empty compiled-code cache (a warm cache loads only the entry points, so their
callees would show no signatures at all)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

SCRIPT = """
import json, sys
import numpy as np
import ccrobot
from numba.core.registry import CPUDispatcher
robot = ccrobot.load_robot("dual")
ccrobot.solve(robot, np.zeros(8))
ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0})
ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0}, unloading=True)
ccrobot.Solver(robot).solve(np.full((3, 8), 0.5), parallel=False)
sigs = {}
for name, mod in list(sys.modules.items()):
    if name.startswith("ccrobot"):
        for key, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == name:
                sigs[f"{name}.{key}"] = [str(s) for s in obj.signatures]
print(json.dumps(sigs))
"""


@pytest.mark.slow
def test_demo_compiles_each_kernel_once(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=1200,
    ).stdout
    sigs = json.loads(out.splitlines()[-1])
    compiled = {k: v for k, v in sigs.items() if v}
    assert "ccrobot.statics._entry.run_serial" in compiled
    assert "ccrobot.statics._kernel._iteration_map" in compiled  # compiled, not cached
    # a second signature is a second compile of the same code (a literal argument, an
    # omitted default, a read-only array were each one)
    twice = {k: v for k, v in compiled.items() if len(v) > 1}
    assert not twice, twice
    # the kernels the demo's solves compile, numba's own helpers aside: 33 (the entry point,
    # the shared _solve_range, solve_one, the outputs and the physics below; one more is a new
    # compiled function on the demo's path: inline thin ones, see docs/speed.md)
    own = [k for k in compiled if k.startswith("ccrobot.")]
    assert len(own) <= 33, sorted(own)
    # solving only: the evaluation entry point and the inlined slicing helpers never compile
    for name in (
        "evaluate_serial",
        "evaluate_one",
        "_block",
        "_fblock",
        "_iblock",
        "_element_inputs",
        "_element_outputs",
        "model_views",
    ):
        key = (
            f"ccrobot.statics._entry.{name}"
            if name != "evaluate_one"
            else "ccrobot.statics._kernel.evaluate_one"
        )
        assert key in sigs and not sigs[key], key
    # the outputs are compiled on their own, once: inlining them into solve_one changed how
    # LLVM contracts the fixed point's arithmetic (the converged set of the working-range
    # batch and identification's start at a bound moved with it) for ~0.7 s of compile time
    assert len(sigs["ccrobot.statics._outputs.outputs"]) == 1
