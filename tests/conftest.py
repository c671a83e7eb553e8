"""Shared fixtures: the preset robots, loaded once per test session.

``ccrobot.solve`` keeps its Solvers in a cache keyed on the robot's value
(``ccrobot.statics.solver_for``), so equal robots share the flattened arrays either way.

ccrobot is imported in the fixtures, not here: with xdist the controller process loads this
file before it starts the workers and runs no test (importing ccrobot.cli, numba with it, cost
it 0.7 s of CPU before the workers started).
"""

from __future__ import annotations

import gc
import os

import pytest


@pytest.fixture(autouse=True)
def _no_first_run_notice(monkeypatch):
    """The CLI's first-run notice depends on whether this source's kernels are cached yet,
    which changes during a test session; tests of CLI output see no notice
    (tests/cli/test_progress_cli.py tests it on its own)."""
    import ccrobot.cli

    monkeypatch.setattr(ccrobot.cli, "_kernels_cold", lambda: False)


# the runtime and interop tests: what the tests before one left on the heap is frozen
# (``gc.freeze``) while it runs. ``run_loop`` makes a full collection before it freezes the
# collector for the run (``gc_period_s``); a ``ccrobot run`` process does that once, on its
# own heap, but a test worker did it in every test that runs a loop, over everything the
# earlier tests and the imports of the whole suite left (tests/runtime at load 8: 61 full
# collections, 8.4 s of CPU). Frozen objects are skipped by the collector, so the loop's
# collection covers what this test made, as in the CLI's process; ``run_loop`` is unchanged
# (it still collects, freezes and unfreezes), and the heap is unfrozen after the test
# (``gc.freeze`` and ``gc.unfreeze`` move whole generations: no cost per object).
_FROZEN_HEAP = ("runtime", "interop")


@pytest.fixture(autouse=True)
def _earlier_heap_frozen(request):
    if request.path.parent.name not in _FROZEN_HEAP:
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@pytest.fixture(scope="session")
def single():
    """Segment A only, superelastic (preset ``single``)."""
    import ccrobot

    return ccrobot.load_robot("single")


@pytest.fixture(scope="session")
def single_linear():
    """Segment A only, linear elastic, literal Table 1 values (preset ``single-linear``)."""
    import ccrobot

    return ccrobot.load_robot("single-linear")


@pytest.fixture(scope="session")
def dual():
    """Segments A + B, superelastic (preset ``dual``)."""
    import ccrobot

    return ccrobot.load_robot("dual")


@pytest.fixture(scope="session")
def dual_linear():
    """Segments A + B, linear elastic (preset ``dual-linear``)."""
    import ccrobot

    return ccrobot.load_robot("dual-linear")


# ---- scheduling on pytest-xdist workers (`make test`: --dist loadgroup --no-loadscope-reorder)
# Each test gets an xdist group, its file by default (as --dist loadfile: a file's module
# fixtures are built once), so that a worker builds once what several files share: "rod", the
# tests of the Cosserat rod baseline, and one group for each folder whose conftest.py builds
# simulated sessions once per worker (sensing, interop, bench, twin). Groups are queued
# slowest first (_QUEUE), so that no long one is left for the end while the other worker idles.
# Compile once: the compile-once tests compile in fresh processes with empty caches, and
# tests/fresh_process.py then shares what they compiled with the run's cache. So the rod's
# cold start (~35-43 s CPU) runs first in the rod's group, whose other tests then load the rod,
# and the statics cold start (_COLD_STATICS, one fresh process for both files, then a second
# one for the deterministic kernel, ~60 s CPU: the statics solve path and the parallel batch)
# first on the other worker, whose later tests and the rod's load it. The rod's load scan
# (~90 s CPU, one test of ~65 s) is a group of its own, queued next: that worker takes it
# once the rod's cold start (~35 s CPU) has shared the rod, so the rod's group no longer holds
# one worker for most of the run, and the run's longest test starts early.
_ROD_FILES = ("baselines/test_rod",)
_ROD_DOCTESTS = "test_docs.py::test_docstring_examples[ccrobot.baselines"
_ROD_COLD = "baselines/test_rod_compile_once.py::test_a_closing_case_compiles_each_rod_kernel_once"
_ROD_SCAN = "baselines/test_rod_rims_scan.py"
# the statics cold start: one fresh process for both files (the ``cold_statics`` fixture,
# tests/statics/cold_start.py), so one group
_COLD_STATICS = ("statics/test_compile_once.py", "statics/test_deterministic_kernel.py")
_QUEUE = (  # slowest first: CPU s of each group (own + subprocesses) in a profiled `make test`
    *_COLD_STATICS,  # 62 (the two in one process: 48 + 14, load 19-22; 34 + 21 at load 6-10
    # when the second process solved in parallel)
    _ROD_SCAN,  # 88 (with the closing cases that read its batch; load 19-22; 139 at load
    # 12-20 before the rims-free steps beyond a closure were abandoned early)
    # 27: a fresh process compiles the estimator's kernels and shares them with the run's
    # cache (tests/fresh_process.py); queued before bench/, whose perception tests then load
    # them (queued after it, bench/ compiled them first, on the worker that ran the rod: the
    # estimation kernels' cache files were written 100-140 s into bench/'s 400 s at load 12;
    # bench/test_perception_docs.py alone at load 12-17: 34.0 s CPU compiling them, 22.5 s
    # after this test shared them)
    "estimation/test_compile_history.py",
    "bench/",  # 54
    "sensing/",  # 14 (51 with two BLAS threads per worker)
    "interop/",  # 14
    "test_packaging.py",  # 7 (28 s of wall time: pip and a venv)
    # 8 in this process, ~20 with chromium's own processes (one page per module since
    # tests/runtime/headless.py; 38.6-52.3 s with a browser per screenshot, load 7-12), and
    # the worker waits on them: queued by that, no longer among the last
    "runtime/test_view.py",
    "runtime/test_loop.py",  # 18
    "runtime/test_contact_adapter.py",  # 14
    "beams/test_map_speedups.py",  # 13
    "estimation/test_fast_paths.py",  # 13
    "twin/",  # 12
    "identify/test_cli_identify.py",  # 12
    "runtime/test_control.py",  # 10
    "robot/test_presets.py",  # 10
    "cli/test_estimate.py",  # 10
    "runtime/test_faults.py",  # 9
    "runtime/test_exit_codes.py",  # 9
    "runtime/test_offline.py",  # 8
    "identify/test_multistart.py",  # 8
    "runtime/test_log.py",  # 7
    "statics/test_working_range.py",  # 7
    "test_docs.py",  # 2 (45 before the statics cold start was shared)
)


def _xdist_group(nodeid: str) -> tuple[str, int]:
    """(group, rank in the queue) of a test by its node id (relative to tests/)."""
    path = nodeid.split("::", 1)[0]
    if nodeid.startswith(_ROD_COLD):
        return "rod", -1  # the group's first test
    rod = path.startswith(_ROD_FILES) and path != _ROD_SCAN
    if rod or nodeid.startswith(_ROD_DOCTESTS):
        return "rod", 0
    if path in _COLD_STATICS:
        return "statics-cold", _QUEUE.index(_COLD_STATICS[0]) + 1
    for rank, prefix in enumerate(_QUEUE, start=1):
        if nodeid.startswith(prefix):  # a folder, a file or one test
            return (path if prefix.endswith(".py") else prefix), rank
    return path, len(_QUEUE) + 1


# budgets in CPU or real time that the other xdist worker distorts on a 2-vCPU machine (each
# worker slows the other's CPU time): marked ``timing``, which `make test` runs alone after the
# parallel run (the budgets themselves are unchanged)
_TIMING = (
    "interop/test_export_speed.py",
    "interop/test_foxglove.py::test_publish_cost_p99_within_budget",
    "runtime/test_contact_adapter.py::test_the_real_time_loop_runs_the_real_contact_estimator_in_a_process",
    "cli/test_bench.py::test_bench_speed_quick_runs",
    "runtime/test_rig_session.py::test_the_rig_files_watchdog_robot_and_calibration_reach_the_loop",
)


# one BLAS / OpenMP thread per xdist worker: with one worker per core, a second BLAS thread
# has no core of its own and OpenBLAS's threads spin while they wait for work (the sensing
# fixture's MLP fit, measured in one process at load 13: 33.7 s of CPU with two threads,
# 1.2 s with one). numba's own threads (NUMBA_NUM_THREADS) are left as they are.
_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pytest_configure(config):
    """Before xdist starts its workers (they and their subprocesses inherit the variables);
    a value set in the environment is kept."""
    workers = getattr(config.option, "numprocesses", None)
    if isinstance(workers, int) and workers > 1 and not os.environ.get("PYTEST_XDIST_WORKER"):
        for name in _ONE_THREAD:
            os.environ.setdefault(name, "1")
        _rewrite_test_files_once(config)


def _rewrite_test_files_once(config):
    """The xdist controller writes each test file's assertion-rewritten bytecode before the
    workers start, where it is missing or stale (a fresh clone, an edited file): each worker
    collects every file, and on a fresh clone both rewrote all of them at the same moment
    (~4 s of CPU each). The same code as a worker writes (pytest's own rewrite of the file,
    with this run's configuration, in pytest's hash-checked pyc beside it); a worker still
    rewrites any file it finds no valid pyc for, and with the bytecode cache off nothing is
    written here either."""
    import sys

    from _pytest.assertion import rewrite

    if sys.dont_write_bytecode or config.getoption("assertmode") != "rewrite":
        return
    state = config.stash.get(rewrite.assertstate_key, None)
    private = ("get_cache_dir", "try_makedirs", "PYC_TAIL", "_read_pyc", "_rewrite_test")
    private += ("_write_pyc",)
    if state is None or not all(hasattr(rewrite, name) for name in private):
        return  # another pytest: the workers rewrite as before
    root = config.rootpath / "tests"
    for fn in sorted(root.rglob("*.py")):
        if not (fn.name == "conftest.py" or fn.name.startswith("test_")):
            continue
        cache_dir = rewrite.get_cache_dir(fn)
        if not rewrite.try_makedirs(cache_dir):
            return
        pyc = cache_dir / (fn.name[:-3] + rewrite.PYC_TAIL)
        if rewrite._read_pyc(fn, pyc, state.trace) is None:
            try:
                source_hash, co = rewrite._rewrite_test(fn, config)
            except (SyntaxError, ValueError, OSError):  # the worker reports it when collecting
                continue
            rewrite._write_pyc(state, co, source_hash, pyc)


def pytest_ignore_collect(collection_path, config):
    """With ``-m timing`` alone (the second `make test` step), collect only the files that hold
    a test of ``_TIMING``: the marker comes from that list only, so no other file can hold a
    selected test, and collecting every file cost that process ~8 s CPU of its ~50 s."""
    if config.getoption("markexpr", "") != "timing" or not collection_path.match("test_*.py"):
        return None
    try:
        rel = collection_path.relative_to(config.rootpath / "tests").as_posix()
    except ValueError:  # a file outside tests/ (named on the command line)
        return None
    return None if rel in {t.split("::", 1)[0] for t in _TIMING} else True


def pytest_collection_modifyitems(config, items):
    root = config.rootpath / "tests"
    keyed = []
    for index, item in enumerate(items):
        try:
            rel = item.path.relative_to(root).as_posix()
        except ValueError:  # a test outside tests/ (named on the command line)
            rel = item.nodeid
        test = item.nodeid.partition("::")[2]
        if f"{rel}::{test}".startswith(_TIMING):
            item.add_marker(pytest.mark.timing)
        group, rank = _xdist_group(f"{rel}::{test}" if test else rel)
        if config.pluginmanager.hasplugin("xdist"):
            item.add_marker(pytest.mark.xdist_group(group))
        keyed.append((rank, index, item))
    items[:] = [item for _, _, item in sorted(keyed, key=lambda t: t[:2])]
