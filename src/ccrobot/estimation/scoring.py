"""Estimates against a session's contact truth: the metrics of ``ccrobot estimate``.

The truth stream holds the contact at the truth knots (``contact_force``, ``contact_s``,
``contact_theta``, ``in_contact``); the sensors interpolate linearly between knots, so the
true force at a frame time is the linear interpolation of the knots' forces, and the true
location that of the press the frame lies in (the knot before, or the one after when the
knot before has no contact).
"""

from __future__ import annotations

import math

import numpy as np

from ccrobot.frames import Recording

__all__ = ["METRIC_KEYS", "estimate_arrays", "score_estimates", "truth_at"]

METRIC_KEYS = (
    "force_error_mean_mN",
    "force_error_max_mN",
    "force_magnitude_error_mean_mN",
    "force_coverage_95",
    "location_error_mean_mm",
    "location_error_p95_mm",
    "location_error_max_mm",
    "location_error_mean_mm_all",
    "location_error_p95_mm_all",
    "location_error_max_mm_all",
    "observable_fraction",
    "coverage_95",
    "false_contact_rate",
    "missed_contact_rate",
    "rate_hz",
    "n_frames",
)
_TRUTH = ("contact_force", "contact_s", "in_contact")
CHI2_3_95 = 7.815  # 95 % point of chi^2 with 3 degrees of freedom


def truth_at(recording: Recording, time: np.ndarray) -> dict:
    """The contact truth at ``time`` (n,) [s]: force (n, 3) [N], s (n,) [m] (NaN: none),
    theta (n,), in_contact (n,) bool. ValueError when the session has no contact truth."""
    if "truth" not in recording.streams or any(k not in recording["truth"].data for k in _TRUTH):
        raise ValueError(
            "session has no contact truth (/truth/contact_force, contact_s, "
            "in_contact): an older simulated session, or a real rig"
        )
    tr = recording["truth"]
    tk = tr.time
    F = np.column_stack([np.interp(time, tk, tr["contact_force"][:, j]) for j in range(3)])
    on = np.asarray(tr["in_contact"], dtype=bool)
    i = np.clip(np.searchsorted(tk, time, side="right") - 1, 0, tk.size - 1)
    j = np.minimum(i + 1, tk.size - 1)
    use = np.where(on[i], i, j)
    s = np.asarray(tr["contact_s"], dtype=float)[use]
    th = (
        np.asarray(tr["contact_theta"], dtype=float)[use]
        if "contact_theta" in tr.data
        else np.full(time.size, np.nan)
    )
    touching = (on[i] | on[j]) & (np.linalg.norm(F, axis=1) > 1e-9)
    return {"force": F, "s": np.where(touching, s, np.nan), "theta": th, "in_contact": touching}


def estimate_arrays(estimates) -> dict:
    """The estimates as arrays (the ``estimate`` stream's datasets plus ``time``)."""
    est = list(estimates)
    rows = [e.as_row() for e in est]
    out = {"time": np.array([e.time for e in est])}
    for k in rows[0] if rows else ():
        out[k] = np.array([r[k] for r in rows])
    return out


def _stats(err: np.ndarray, scale: float) -> tuple[float, float, float]:
    if err.size == 0:
        return math.nan, math.nan, math.nan
    return (
        float(err.mean() * scale),
        float(np.percentile(err, 95) * scale),
        float(err.max() * scale),
    )


def _force_coverage(est: dict, truth: np.ndarray, use: np.ndarray) -> float:
    """Fraction of the frames ``use`` whose true force (n, 3) lies inside the estimate's 95 %
    ellipsoid (NaN: no such frame)."""
    if not np.any(use):
        return math.nan
    err = (np.asarray(est["force"], float) - truth)[use]
    if "force_cov" in est:
        C = np.asarray(est["force_cov"], float)[use]
    elif "force_std" not in est:
        return math.nan
    else:
        C = np.einsum("bi,ij->bij", np.asarray(est["force_std"], float)[use] ** 2, np.eye(3))
    ok = np.all(np.isfinite(C), axis=(1, 2))
    d2 = np.full(err.shape[0], np.inf)
    if np.any(ok):
        d2[ok] = np.einsum("bi,bi->b", err[ok], np.linalg.solve(C[ok], err[ok][..., None])[..., 0])
    return float(np.mean(d2 <= CHI2_3_95))


def score_estimates(recording: Recording, est: dict, *, rate_hz: float = math.nan) -> dict:
    """Metrics of estimate arrays (:func:`estimate_arrays`) against the session's truth.

    Force errors (norm of the vector error; ``magnitude``: the error of its norm, the
    paper's apparent metric) over valid frames with a true contact (a missed contact counts
    with its zero force); location errors over frames the estimator calls contact and the
    truth has one (flagged observable only, and ``_all``); observable fraction over valid
    frames with a true contact; coverage over frames with an interval; ``force_coverage_95``:
    the fraction of valid true-contact frames called contact whose true force lies in the
    estimate's 95 % ellipsoid (``force_cov``; the diagonal of ``force_std`` where there is
    none); false contacts over valid no-contact frames; missed contacts over valid
    true-contact frames.
    """
    t = est["time"]
    tr = truth_at(recording, t)
    valid = np.asarray(est["valid"], dtype=bool)
    on = tr["in_contact"]
    said = valid & np.asarray(est["contact"], dtype=bool)
    obs = said & np.asarray(est["observable"], dtype=bool)
    fe = np.linalg.norm(est["force"] - tr["force"], axis=1)[valid & on]
    fm = np.abs(np.linalg.norm(est["force"], axis=1) - np.linalg.norm(tr["force"], axis=1))
    fm = fm[valid & on]
    se = np.abs(est["s"] - tr["s"])
    lo, hi = est["s_low"], est["s_high"]
    has_iv = said & on & np.isfinite(lo) & np.isfinite(hi)
    inside = (lo <= tr["s"]) & (tr["s"] <= hi)
    m = {
        "force_error_mean_mN": float(fe.mean() * 1e3) if fe.size else math.nan,
        "force_error_max_mN": float(fe.max() * 1e3) if fe.size else math.nan,
        "force_magnitude_error_mean_mN": float(fm.mean() * 1e3) if fm.size else math.nan,
        "force_coverage_95": _force_coverage(est, tr["force"], said & on),
    }
    m["location_error_mean_mm"], m["location_error_p95_mm"], m["location_error_max_mm"] = _stats(
        se[obs & on], 1e3
    )
    (
        m["location_error_mean_mm_all"],
        m["location_error_p95_mm_all"],
        m["location_error_max_mm_all"],
    ) = _stats(se[said & on], 1e3)
    n_on = int(np.sum(valid & on))
    m["observable_fraction"] = float(np.sum(obs & on) / n_on) if n_on else math.nan
    m["coverage_95"] = float(np.mean(inside[has_iv])) if np.any(has_iv) else math.nan
    off = valid & ~on
    m["false_contact_rate"] = float(np.mean(said[off])) if np.any(off) else math.nan
    m["missed_contact_rate"] = float(np.mean(~said[valid & on])) if n_on else math.nan
    m["rate_hz"] = float(rate_hz)
    m["n_frames"] = int(t.size)
    return m
