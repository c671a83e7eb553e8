"""Inference speed benchmark (not a unit test): single-sample latency and batch throughput."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ccrobot.sensing.calibration import Calibration, load_calibration
from ccrobot.sensing.inference import TensionEstimator, estimate_tensions

__all__ = ["bench_inference"]

def _benchmark_calibration(seed: int = 0) -> Calibration:
    """A calibration with the default MLP architecture and features, fitted quickly on short
    simulated sessions (speed depends on the architecture, not on the weight values)."""
    from ccrobot.sensing.fitting import FitOptions, fit_calibration
    from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol

    sessions = simulate_protocol(
        protocol=ProtocolParams(n_sessions=3, duration=10.0, sample_rate=200.0), seed=seed
    )
    opts = FitOptions(candidates=("mlp",), max_iter=30, decimation=2, seed=seed)
    return fit_calibration(sessions, opts).calibration


def bench_inference(
    calibration: Calibration | str | Path | None = None,
    *,
    n_single: int = 20000,
    n_batch: int = 60000,
    repeats: int = 3,
    seed: int = 0,
) -> dict[str, Any]:
    """Time the compiled single-sample path and the batch path.

    Parameters
    ----------
    calibration : Calibration or path, optional
        Defaults to a quickly fitted calibration with the default architecture.
    n_single : int
        Samples fed one at a time through :class:`TensionEstimator.step`.
    n_batch : int
        Samples per :func:`estimate_tensions` call (60000 = one minute at 1 kHz).
    repeats : int
        Best of this many batch runs.
    seed : int

    Returns
    -------
    dict
        ``single_sample_latency_us`` (median), ``single_sample_latency_p99_us``,
        ``batch_throughput_samples_per_s``, ``n_channels``, ``model_kind``,
        ``hidden_layer_sizes``, ``n_features_per_bracket``.
    """
    if calibration is None:
        cal = _benchmark_calibration(seed)
    elif isinstance(calibration, Calibration):
        cal = calibration
    else:
        cal = load_calibration(calibration)
    rng = np.random.default_rng(seed)
    n_ch = cal.n_channels
    counts = np.round(8000 + 3000 * np.sin(np.arange(n_batch)[:, None] / 300.0 + np.arange(n_ch)))
    counts = counts + rng.integers(-5, 6, counts.shape)
    time_s = np.arange(n_batch) / 1000.0
    est = TensionEstimator(cal)
    for i in range(200):  # compile and warm up
        est.step(counts[i], time_s[i])
    est.reset()
    lat = np.empty(min(n_single, n_batch))
    clock = time.perf_counter
    for i in range(lat.size):
        row = counts[i]
        t0 = clock()
        est.step(row, time_s[i])
        lat[i] = clock() - t0
    estimate_tensions(cal, counts[:100], time_s[:100])
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        estimate_tensions(cal, counts, time_s)
        best = min(best, clock() - t0)
    return {
        "single_sample_latency_us": float(np.median(lat) * 1e6),
        "single_sample_latency_p99_us": float(np.percentile(lat, 99) * 1e6),
        "batch_throughput_samples_per_s": float(n_batch / best),
        "n_channels": n_ch,
        "model_kind": cal.model_kind,
        "hidden_layer_sizes": list(cal.network.hidden_sizes),
        "n_features_per_bracket": cal.features.n_features,
    }
