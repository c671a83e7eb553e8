"""The contact estimator's estimates do not depend on its kernels' compile history.

A process with a fresh numba cache compiles the estimator's kernels; a warm cache loads them.
They were once compiled in the first update that needed them (the shape's frames in the first
update after the tare, ~1.5 s, the scores and the friction cone's posterior in the first
contact, 5-6 s: late in a real-time loop); the estimator now compiles (or loads) them all when
it is built (``candidates.warm_update_kernels``), and the fresh process below checks that none
of its updates spends any time in numba's compiler. An update's CPU time budget once counted
the compile: with a fresh cache those two updates were flagged SOLVE_FAILED, loaded from the
cache they were not (the seed-5 quick probe's all-called p95 was 2.92 mm fresh, 3.31 mm
warm). The budget leaves out the compiler's time (ccrobot.numerics.compile_clock), and a
short session's estimates must be the same bits both ways.

The fresh process gets a copy of this run's cache without the kernels of ccrobot.estimation
(the statics kernels, whose compile history tests/statics/test_deterministic_kernel.py
covers, are loaded, not compiled again); what it compiles is shared back with the run's cache
(tests/fresh_process.py), so this process then loads the estimator's kernels from there. The
session's noise model (the tension error of its gauges' calibration: a calibration session
simulated and fitted, ~5 s of CPU) is computed here, where the loaded estimator needs it
anyway, and handed to the fresh process in a file (the same bits): both estimators are built
by ``estimator_for_session`` with that one noise model, so only the estimator's kernels
differ between them.

A second test holds the budget itself: an update that compiles a new kernel for longer than
its budget is not flagged, the same CPU time spent outside the compiler is.
"""

from __future__ import annotations

import pickle
import shutil
import time
from pathlib import Path

import numba
import numpy as np
import pytest

import ccrobot
from ccrobot import _numba_cache
from ccrobot.bench.perception import estimate_session, noise_for_session
from ccrobot.estimation import ContactEstimator, EstimateStatus
from ccrobot.frames import Frame
from ccrobot.numerics.compile_clock import compiler_thread_time
from ccrobot.twin import run_probe
from ccrobot.twin.sessions import load_session, write_session
from fresh_process import compiled_signatures, share_compiled

# estimate the session sys.argv[1] and save the estimate arrays to sys.argv[2], with the CPU
# time the estimator spent in numba's compiler building it and in each of its updates; the
# session's noise model read from the pickle sys.argv[3] (``noise_for_session`` of this process)
ESTIMATE = """
import pickle
import sys
import numpy as np
import ccrobot.bench.perception as perception
from ccrobot.bench.perception import estimator_for_session
from ccrobot.estimation.scoring import estimate_arrays
from ccrobot.numerics.compile_clock import compiler_thread_time
from ccrobot.twin.sessions import load_session
rec = load_session(sys.argv[1])
with open(sys.argv[3], "rb") as f:
    noise = pickle.load(f)
perception.noise_for_session = lambda r: noise
c0 = compiler_thread_time()
est = estimator_for_session(rec, "weighted")
build_s = compiler_thread_time() - c0
in_update = []
update = est.update
def timed(frame):
    c = compiler_thread_time()
    try:
        return update(frame)
    finally:
        in_update.append(compiler_thread_time() - c)
est.update = timed
arrays = estimate_arrays(list(est.run(rec, every=10)))
np.savez(sys.argv[2], build_s=build_s, update_compile_s=np.array(in_update),
         **{k: np.asarray(v) for k, v in arrays.items()})
"""


def _cache_without_estimation(run_cache: Path, fresh: Path) -> None:
    """``fresh``: this run's compiled functions, less those of every ccrobot.estimation module."""
    share_compiled(run_cache, base=fresh)
    root = Path(ccrobot.__file__).parent.resolve()
    for module in (root / "estimation").glob("*.py"):
        shutil.rmtree(fresh / _numba_cache.module_key(root, module), ignore_errors=True)


@pytest.mark.slow
def test_estimates_are_the_same_bits_with_kernels_compiled_or_loaded(tmp_path):
    if _numba_cache.configured is None:
        pytest.skip("the numba cache is not keyed (CCROBOT_NUMBA_CACHE_KEYED=0)")
    session = write_session(run_probe(seed=5, quick=True, n_presses=1), tmp_path / "s.h5")
    fresh = tmp_path / "cache"
    _cache_without_estimation(_numba_cache.configured, fresh)
    out = tmp_path / "fresh.npz"
    noise = noise_for_session(load_session(session))
    assert noise is not None  # the session's gauges were read through a calibration
    noise_file = tmp_path / "noise.pkl"
    noise_file.write_bytes(pickle.dumps(noise))
    compiled_signatures(
        "",
        fresh,
        timeout_s=1200,
        after=ESTIMATE,
        args=(str(session), str(out), str(noise_file)),
        env={"CCROBOT_NUMBA_CACHE_PRUNE": "0"},
    )
    compiled = dict(np.load(out))
    assert compiled.pop("build_s") > 0.0, "the fresh process compiled no kernel"
    # the estimator compiled (or loaded) every kernel of its update when it was built: no
    # update of the fresh process (the tare's, no-contact, contact, re-acquiring) compiles
    in_update = compiled.pop("update_compile_s")
    # every F/T frame until the tare is done, then every 10th (one per estimate)
    assert in_update.size > compiled["status"].size > 400
    assert np.count_nonzero(in_update) == 0, (
        f"{np.count_nonzero(in_update)} updates compiled, the first "
        f"{in_update[np.flatnonzero(in_update)[0]]:.3f} s of CPU"
    )
    loaded, _ = estimate_session(load_session(session), "weighted", every=10)
    assert set(loaded) == set(compiled)
    # 6 (SOLVE_FAILED): an update that compiled went over its time budget
    np.testing.assert_array_equal(loaded["status"], compiled["status"], err_msg="status")
    for name, want in compiled.items():
        got = np.asarray(loaded[name])
        np.testing.assert_array_equal(got, want, err_msg=name)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), name  # bit for bit
    status = np.asarray(loaded["status"])
    assert (status == 0).sum() > 100 and (status == 1).sum() > 100  # contacts and free frames


def _new_kernel():
    """A numba function no process has compiled or cached (cache off): its first call compiles."""

    @numba.njit(cache=False)
    def kernel(x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = np.exp(-x[i]) * np.cos(x[i])
        return out

    return kernel


def _spin(seconds):
    """Spend ``seconds`` of this thread's CPU time outside the compiler."""
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_the_time_budget_leaves_out_a_compile_inside_the_update(dual):
    """An update that compiles a kernel for longer than its time budget is not flagged; the
    same CPU time spent outside the compiler is (SOLVE_FAILED)."""
    rest = ccrobot.Solver(dual).solve(np.full(8, 0.3))
    est = ContactEstimator(dual, tare_duration=0.004, cable_compliance=0.0)

    def frame(t, known=False):
        stamps = dict.fromkeys(("ft", "gauges", "encoder"), t)
        return Frame(
            t,
            stamps,
            tension=np.full(8, 0.3),
            capstan_travel=np.zeros(4),
            wrench=np.asarray(rest.sensed_wrench, float),
            wrench_saturated=np.zeros(6, bool),
            known_state=known,
        )

    for k in range(5):  # the tare window, 4 ms
        est.update(frame(k * 1e-3, known=True))
    assert est.tared
    est.time_budget = 0.03  # s of CPU: a compile takes longer, the update itself far less
    inner = est._update
    spent = []

    def compiling(fr):
        c0 = compiler_thread_time()
        _new_kernel()(np.linspace(0.0, 1.0, 4))
        spent.append(compiler_thread_time() - c0)
        return inner(fr)

    est._update = compiling
    e = est.update(frame(0.01))
    assert spent[0] > est.time_budget  # the compile alone was over the budget
    assert e.valid and e.status == EstimateStatus.NO_CONTACT, e.reason
    est._update = lambda fr: (_spin(spent[0]), inner(fr))[1]
    e = est.update(frame(0.011))
    assert e.status == EstimateStatus.SOLVE_FAILED and "over the time budget" in e.reason
