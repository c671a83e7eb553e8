"""The tension error model of the bench's gauge chain, from its calibration's held-out errors.

A lab fits its tension calibration on calibration sessions and scores it on sessions the fit
never saw (``ccrobot.sensing.fit_calibration``). Those held-out errors give the contact
estimator's tension noise (:class:`ccrobot.estimation.NoiseModel`): per cable, a standard
deviation ``tension_floor + tension_rel x |T - T_rest|`` of its own (T_rest: the reference over
the tared rest window) plus a common-mode part shared by the cables. The common part from the
error of the eight cables' sum, E[(sum_a e_a)^2] - sum_a E[e_a^2] = tension_common^2
(E[(sum_a d_a)^2] - sum_a E[d_a^2]), d = |T - T_rest| (the cross terms; the shared gain and hysteresis errors that add up in the axial
force); the own part by least squares to the RMS error, less the common part's share, in ten
bins of |T - T_rest| (equal counts). Nothing here reads the
truth of a bench session.
"""

from __future__ import annotations

import functools

import numpy as np

from ccrobot.twin.sensors import calibration_fit

__all__ = ["tension_noise_from_errors", "tension_noise_of_calibration"]


def tension_noise_from_errors(error, load) -> dict:
    """``tension_floor`` [N], ``tension_rel`` [-] and ``tension_common`` [-] from held-out
    tension errors ``error`` (n, 8) [N] at loads ``load`` (n, 8) = |T - T_rest| [N] (NaN
    samples left out). ValueError with fewer than 100 finite samples."""
    e = np.asarray(error, dtype=float)
    d = np.asarray(load, dtype=float)
    if e.shape != d.shape or e.ndim != 2:
        raise ValueError(f"error {e.shape} and load {d.shape}: must both be (n, channels)")
    ok = np.isfinite(e) & np.isfinite(d)
    if np.count_nonzero(ok) < 100:
        raise ValueError(f"{np.count_nonzero(ok)} finite error samples: need >= 100")
    rows = np.all(ok, axis=1)
    s = e[rows].sum(axis=1)
    excess = np.mean(s**2) - np.sum(np.mean(e[rows] ** 2, axis=0))
    den = np.mean(d[rows].sum(axis=1) ** 2) - np.sum(np.mean(d[rows] ** 2, axis=0))
    common = float(np.sqrt(max(excess, 0.0) / den)) if den > 0 else 0.0
    ee, dd = e[ok], d[ok]
    edges = np.quantile(dd, np.linspace(0.0, 1.0, 11))
    which = np.clip(np.searchsorted(edges, dd, side="right") - 1, 0, 9)
    x, y, w = [], [], []
    for b in range(10):
        k = which == b
        if np.count_nonzero(k) >= 10:
            # the independent part: the RMS less the common part's share of each cable
            own = np.mean(ee[k] ** 2) - common**2 * np.mean(dd[k] ** 2)
            x.append(dd[k].mean())
            y.append(np.sqrt(max(own, 0.0)))
            w.append(np.count_nonzero(k))
    A = np.column_stack([np.ones(len(x)), x]) * np.sqrt(w)[:, None]
    floor, rel = np.linalg.lstsq(A, np.asarray(y) * np.sqrt(w), rcond=None)[0]
    if rel < 0:  # no growth with the load: a constant error
        floor, rel = float(np.average(y, weights=w)), 0.0
    return {
        "tension_floor": float(max(floor, 0.0)),
        "tension_rel": float(rel),
        "tension_common": common,
    }


@functools.lru_cache(maxsize=8)
def tension_noise_of_calibration(unit_seed: int = 0, kind: str = "linear_hyst") -> dict:
    """:func:`tension_noise_from_errors` of the bench's calibration of ``kind`` for drive unit
    ``unit_seed`` (:func:`ccrobot.twin.sensors.calibration_fit`) on its held-out sessions
    (tared at their rest window, as the bench reads its gauges)."""
    _, sessions, fit = calibration_fit(unit_seed, kind)
    by_id = {s.session_id: s for s in sessions}
    errs, loads = [], []
    for sid, pred in fit.test_predictions["tare"].items():
        ses = by_id[sid]
        ref = np.asarray(ses.tension_ref, dtype=float)
        rest_rows = np.asarray(ses.known_state, bool) if ses.known_state is not None else None
        if rest_rows is None or not rest_rows.any():
            rest_rows = np.zeros(ref.shape[0], bool)
            rest_rows[: max(ref.shape[0] // 50, 1)] = True
        rest = np.nanmean(ref[rest_rows], axis=0)
        errs.append(np.asarray(pred, dtype=float) - ref)
        loads.append(np.abs(ref - rest))
    return tension_noise_from_errors(np.concatenate(errs), np.concatenate(loads))
