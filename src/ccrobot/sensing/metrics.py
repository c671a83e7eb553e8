"""Tension error metrics: mean, max and RMS absolute error, overall and per cable."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

#: Upper end of the paper's calibrated range, N (Sec. III-A: 0-9.5 N).
PAPER_RANGE_MAX = 9.5


def _stats(err: np.ndarray) -> dict[str, float]:
    if err.size == 0:
        return {"mean_abs_error_N": None, "max_abs_error_N": None, "rmse_N": None, "n_samples": 0}
    a = np.abs(err)
    return {
        "mean_abs_error_N": float(a.mean()),
        "max_abs_error_N": float(a.max()),
        "rmse_N": float(np.sqrt(np.mean(err**2))),
        "n_samples": int(err.size),
    }


def error_metrics(
    predicted: ArrayLike,
    reference: ArrayLike,
    cables: tuple[int, ...],
    *,
    range_max: float = PAPER_RANGE_MAX,
) -> dict[str, Any]:
    """Errors of predicted tensions against the reference, over reference tensions <= range_max.

    Parameters
    ----------
    predicted, reference : array_like, shape (n_samples, n_channels)
        Tensions, N; NaN in ``predicted`` marks a flagged sample (counted, not scored), NaN
        in ``reference`` a missing reading (skipped).
    cables : tuple of int
        Cable numbers of the columns (e.g. 1..8).
    range_max : float
        Only samples whose reference tension is at most this are scored, N.

    Returns
    -------
    dict
        ``overall`` and ``per_channel`` (keys ``C1``...) with ``mean_abs_error_N``,
        ``max_abs_error_N``, ``rmse_N``, ``n_samples``; plus ``n_flagged`` and ``range_N``.
    """
    p = np.asarray(predicted, dtype=float)
    r = np.asarray(reference, dtype=float)
    if p.shape != r.shape or p.ndim != 2 or p.shape[1] != len(cables):
        raise ValueError(
            f"predicted and reference must both have shape (n, {len(cables)}), got "
            f"{p.shape} and {r.shape}"
        )
    with np.errstate(invalid="ignore"):
        scored = np.isfinite(r) & (r <= range_max)
    ok = scored & np.isfinite(p)
    err = p - r
    per = {f"C{c}": _stats(err[ok[:, j], j]) for j, c in enumerate(cables)}
    return {
        "overall": _stats(err[ok]),
        "per_channel": per,
        "n_flagged": int((scored & ~np.isfinite(p)).sum()),
        "range_N": [0.0, float(range_max)],
    }


def pooled_metrics(pairs: list[tuple[np.ndarray, np.ndarray]], cables: tuple[int, ...]) -> dict:
    """:func:`error_metrics` over several sessions stacked (list of (predicted, reference))."""
    if not pairs:
        raise ValueError("no sessions to score")
    return error_metrics(
        np.concatenate([p for p, _ in pairs]), np.concatenate([r for _, r in pairs]), cables
    )
