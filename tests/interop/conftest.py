"""Sessions for the interop tests: a short probe session of the simulated bench (every stream,
the contact truth) with an ``estimate`` stream beside it (shapes and dtypes of the contact
estimator's output, NaN where it reports none). What the tests before one left on the heap is
frozen while it runs, as in tests/runtime/conftest.py (the runs of ``run_loop`` here collect
it fully otherwise)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from ccrobot.frames import Recording, Stream

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")
pytest.importorskip("rosbags")


@pytest.fixture(autouse=True)
def _earlier_heap_frozen():
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def estimate_stream(t: np.ndarray, T_tip: np.ndarray, seed: int = 0) -> Stream:
    rng = np.random.default_rng(seed)
    n = t.size
    force = rng.normal(0, 0.2, (n, 3))
    s = rng.uniform(0.0, 0.05, n)
    none = rng.random(n) < 0.3  # no contact: NaN force and location, as the estimator writes
    force[none] = np.nan
    s[none] = np.nan
    T = T_tip.copy()
    T[none[: len(T)]] = np.nan
    return Stream(t, {
        "force": force, "force_std": np.abs(rng.normal(0, 0.01, (n, 3))), "s": s,
        "s_low": s - 0.002, "s_high": s + 0.002, "theta": rng.uniform(-3, 3, n),
        "contact": ~none, "observable": rng.random(n) < 0.5, "T_base_tip": T,
        "status": rng.integers(0, 4, n).astype(np.int32), "valid": rng.random(n) < 0.9,
    })  # fmt: skip


@pytest.fixture(scope="session")
def probe_session(pytestconfig):
    """The quick probe session of seed 0 (3 presses), shared with the other processes of the
    run (tests/shared_sessions.py): the timing step's export and publish budgets read the one
    the parallel step simulated."""
    from ccrobot.twin import run_probe
    from shared_sessions import shared_recording

    return shared_recording(
        pytestconfig, "probe-seed0-quick-3", lambda: run_probe(seed=0, quick=True, n_presses=3)
    )


@pytest.fixture(scope="session")
def full_session(probe_session):
    """The probe session with an estimate stream at every 10th F/T sample."""
    ft = probe_session["ft"]
    tr = probe_session["tracker"]
    t = ft.time[::10]
    i = np.clip(np.searchsorted(tr.time, t) - 1, 0, tr.time.size - 1)
    est = estimate_stream(t, tr["T_base_tip"][i])
    return Recording(probe_session.kind, {**probe_session.streams, "estimate": est},
                     probe_session.meta)  # fmt: skip


@pytest.fixture(scope="session")
def session_file(full_session, tmp_path_factory):
    from ccrobot.frames import write_recording

    path = tmp_path_factory.mktemp("interop") / "session.h5"
    write_recording(full_session, path)
    return path


def _assert_same_recording(a: Recording, b: Recording, tol: float = 1e-12) -> int:
    """Every stream and dataset of ``a`` in ``b``: times to the integer ns, floats within
    ``tol`` (NaN where ``a`` has NaN), other dtypes equal; returns the datasets compared."""
    from ccrobot.interop.messages import ns_from_seconds

    assert set(b.streams) == set(a.streams)
    n = 0
    for name, s in a.streams.items():
        got = b[name]
        assert np.array_equal(ns_from_seconds(got.time), ns_from_seconds(s.time)), name
        assert np.max(np.abs(got.time - s.time)) <= 1e-9  # s: within 1 ns
        assert set(got.data) == set(s.data), name
        for k, x in s.data.items():
            y = got.data[k]
            assert y.dtype == x.dtype and y.shape == x.shape, (name, k)
            if x.dtype.kind == "f":
                nan = np.isnan(x)
                assert np.array_equal(nan, np.isnan(y)), (name, k)
                assert np.max(np.abs(y[~nan] - x[~nan]), initial=0.0) <= tol, (name, k)
            else:
                assert np.array_equal(y, x), (name, k)
            n += 1
    return n


@pytest.fixture(scope="session")
def assert_same_recording():
    return _assert_same_recording
