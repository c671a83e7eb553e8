"""Offline estimation of a recording by the replay path: what ``ccrobot estimate`` runs on a
runtime log, so that it and ``ccrobot run --backend replay`` give the same estimates bit for bit.

:func:`estimate_recording` replays the file through :func:`~ccrobot.runtime.session.run_session`
(offline: every check on the sample clock, the tare and the contact estimator inline, as
fast as possible) with a sink that keeps each contact estimate the stage made; the same
estimates reach the replay's log as its ``estimate`` stream.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ccrobot.runtime.session import RunOptions, run_session

__all__ = ["estimate_recording", "metrics_without_truth"]


def estimate_recording(
    path,
    *,
    method: str | None = None,
    every: int | None = None,
    calibration: str | None = None,
    average: bool = True,
) -> tuple[dict, dict]:
    """(estimate arrays, loop statistics) of the contact estimator over a recording.

    Parameters
    ----------
    path : path
        A runtime log (``ccrobot run --log``) or any recording the replay backend reads.
    method : {"weighted", "paper"} or None
    every : int or None
        Estimate every n-th reading once tared (the rest window in full); None: the
        replay's default (``ccrobot.runtime.session.REPLAY_CONTACT_EVERY``).
    calibration : path or None
        Tension calibration (default: the twin's own for a simulated bench's log).
    average : bool
        Each estimate from the mean of the readings since the last (default), or from its
        own reading alone (``RunOptions.estimate_average``).

    Returns
    -------
    arrays : dict
        ``time`` and the ``estimate`` stream's datasets (``ContactEstimate.as_row``), one
        row per estimate made (the rest window's, ``status`` UNTARED, included).
    stats : dict
        The replay's ``stats.json``.
    """
    from ccrobot.runtime.contact_stage import estimate_row

    times, rows = [], []

    def keep(est, _stats):
        # one row per estimate made, as the log keeps them (later than the last row)
        row = estimate_row(est) if est.fresh else None
        if row is not None and (not times or est.time > times[-1]):
            times.append(est.time)
            rows.append(row)

    opts = RunOptions(backend="replay", replay_file=str(Path(path)), estimate="contact",
                      estimate_every=every, estimate_method=method, calibration=calibration,
                      estimate_average=average)  # fmt: skip
    stats = run_session(opts, sinks=(keep,))
    arrays = {"time": np.array(times, dtype=float)}
    for k in rows[0] if rows else ():
        arrays[k] = np.array([r[k] for r in rows])
    return arrays, stats.as_dict()


def metrics_without_truth(arrays: dict, stats: dict) -> dict:
    """What can be said of estimates without a truth: counts, fractions and the rate."""
    valid = np.asarray(arrays.get("valid", ()), dtype=bool)
    contact = np.asarray(arrays.get("contact", ()), dtype=bool)
    n = int(valid.size)
    return {
        "estimates": n,
        "valid": int(valid.sum()),
        "valid_fraction": float(valid.mean()) if n else math.nan,
        "contact_fraction_of_valid": float(contact[valid].mean()) if valid.any() else math.nan,
        "estimates_per_s": float(n / stats["duration_s"]) if stats["duration_s"] else 0.0,
        "truth": "none in this recording: no error metrics",
    }
