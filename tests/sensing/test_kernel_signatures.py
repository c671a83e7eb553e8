"""The gauge kernels are compiled once whatever the caller's arrays: a read-only array (a
recording's field, a broadcast offset) is another argument type to numba, which compiled
``features_kernel`` three times and the step kernel twice (about 1 s of CPU each); the callers
pass writeable copies of read-only inputs (sensing/features.py, sensing/inference.py)."""

from __future__ import annotations

import numpy as np
from numba import types

from ccrobot.sensing.features import features_kernel
from ccrobot.sensing.inference import TensionEstimator, _step_kernel, estimate_tensions


def _read_only(a):
    a = np.array(a)
    a.flags.writeable = False
    return a


def _read_only_arrays(sig, positions):
    return [k for k in positions if isinstance(sig[k], types.Array) and not sig[k].mutable]


def test_read_only_inputs_compile_no_second_signature(small_fit, small_sessions):
    cal = small_fit.calibration
    s = small_sessions[4]
    n = 40
    counts, time, status = _read_only(s.counts[:n]), _read_only(s.time[:n]), s.status[:n]
    offset = _read_only(
        np.broadcast_to(np.linspace(-0.01, 0.02, cal.n_channels), (n, cal.n_channels))
    )
    est = estimate_tensions(cal, counts, time, status=status, offset=offset)
    stream = TensionEstimator(cal, offset=offset[0])
    for i in range(n):
        stream.step(counts[i], float(time[i]), _read_only(status[i]))
    assert np.isfinite(est.tension).any()
    # volts, time and offset (features_kernel); counts and status (the step kernel)
    for sig in features_kernel.signatures:
        assert not _read_only_arrays(sig, (0, 1, 2)), sig
    for sig in _step_kernel.signatures:
        assert not _read_only_arrays(sig, (0, 1)), sig
