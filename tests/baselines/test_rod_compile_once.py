"""The rod kernel takes the same argument types for one load case and for a batch, so it is
compiled once: numba types a read-only array (np.ascontiguousarray of a broadcast, for one
case) differently from a writeable one, which compiled the whole rod kernel a second time."""

from __future__ import annotations

import re

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines._rod_batch import solve_batch
from ccrobot.baselines.rod import solve_rod
from fresh_process import compiled_signatures


def test_one_case_and_a_batch_share_one_signature():
    robot = ccrobot.load_robot("single-linear")
    one = solve_rod(robot, {"C1": 1.0})
    before = set(solve_batch.signatures)
    assert len(before) >= 1
    t = np.zeros((3, 8))
    t[:, 0] = (1.0, 0.5, 0.2)
    batch = solve_rod(robot, t)
    frozen = np.zeros(8)
    frozen[0] = 1.0
    frozen.flags.writeable = False  # a read-only input makes no new type either
    again = solve_rod(robot, frozen)
    contact = solve_rod(
        robot, {"C1": 1.0}, contact=ccrobot.Contact([0.0, 0.01, 0.0], s=0.5 * robot.length)
    )
    assert set(solve_batch.signatures) == before
    assert bool(one.converged) and bool(np.all(batch.converged)) and bool(contact.converged)
    assert np.array_equal(one.tip_pose, again.tip_pose)
    # batch equals single (1e-12 m: the same element through the same compiled code)
    assert np.allclose(batch.tip_pose[0], one.tip_pose, atol=1e-12, rtol=0)


# Python's cyclic garbage collector is off in the fresh process: numba's compiler keeps it
# busy, and the process frees everything at exit (its compile of the rod, cold cache,
# alternated in one sitting at load 6-8: 26.5 and 26.9 s of CPU instead of 29.9 and 28.4 s;
# 460 MB at most instead of 315). What it compiles is the same.
COLD = """
import gc
gc.disable()
from numba.core import event
compiled = []
class Seen(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Seen())
import ccrobot
from ccrobot.baselines.rod import solve_rod
# 16 N: the rims-free path stops at a closure, the rims take over (direct, then their load
# path), 10.5 k shooting passes where 23 N took 16.9 k; what compiles is the same for any case
res = solve_rod(ccrobot.load_robot("single"), {"C1": 16.0})
assert res.converged and res.closed_notches.any()  # every phase of a case ran
# no array slice assignment (dst[:] = src) in the rod's tree: with the first one numba
# compiles its shape-mismatch message, string formatting of about 4 s (numerics.jit.copy_into)
assert not [q for q in compiled if "raise_with_shape_context" in q], "a slice assignment"
"""


@pytest.mark.slow
def test_a_closing_case_compiles_each_rod_kernel_once(tmp_path):
    # in a fresh process with an empty cache (a warm cache loads only the entry point): the
    # rims flag is a run-time bool, so the shooting tree is compiled once, not once per
    # literal True / False; the phase helpers are inlined into the batch entry point
    sigs = compiled_signatures(COLD, tmp_path, timeout_s=1800)
    for name in (
        "_rod_kernel.iterate",
        "_rod_kernel._newton",
        "_rod_shoot.shoot",
        "_rod_rims.notch_with_rims",
        "_rod_batch.solve_batch",
    ):
        assert len(sigs[f"ccrobot.baselines.{name}"]) == 1, name
    for name in ("_solve_path", "solve_element"):
        assert sigs[f"ccrobot.baselines._rod_batch.{name}"] == [], name
    # copy_into is compiled once per array rank it copies (1-D, 2-D, 3-D): not the same code
    copies = sigs["ccrobot.numerics.jit.copy_into"]
    ranks = [re.findall(r"Array\(\w+, (\d+)", s)[0] for s in copies]
    assert len(set(ranks)) == len(ranks), copies
    twice = {k: v for k, v in sigs.items() if len(v) > 1 and k != "ccrobot.numerics.jit.copy_into"}
    assert not twice, twice
