"""The tension error model of the bench's gauge chain, from its calibration's held-out errors.

A lab fits its tension calibration on calibration sessions and scores it on sessions the fit
never saw (``ccrobot.sensing.fit_calibration``). Those held-out errors give the contact
estimator's tension noise (:class:`ccrobot.estimation.NoiseModel`): per cable, a standard
deviation ``tension_floor + tension_rel x |T - T_rest|`` of its own (T_rest: the reference over
the tared rest window), growing with the time since the tare (``tension_drift``), correlated
``tension_pair_correlation`` with the other cable of its bracket (the bracket's two gauges see
both cables: an error of its calibration moves the two readings apart), plus a common-mode
part from the cross terms of cables in different brackets, E[e_a e_b] = tension_common^2
E[d_a d_b], d = |T - T_rest|. The reference sensor's white noise is taken off every own
variance (it is the reference's error, not the gauges'). The white part of each cable's own
error (``tension_white``: independent from one sample to the next, the bridges' noise) is half
the mean squared step between consecutive held-out errors of a session (1 ms apart), less the
reference's variance (:func:`tension_white_from_errors`); the rest is slow (it does not
average out over a block of frames). Nothing here reads the truth of a bench session.
"""

from __future__ import annotations

import functools

import numpy as np

from ccrobot.sensing.channels import ChannelLayout
from ccrobot.twin.calibration_rig import ProtocolParams
from ccrobot.twin.sensors import calibration_fit

__all__ = [
    "tension_noise_from_errors",
    "tension_noise_of_calibration",
    "tension_white_from_errors",
]


def tension_noise_from_errors(
    error, load, *, reference_std: float = 0.0, pairs=(), elapsed=None
) -> dict:
    """``tension_floor`` [N], ``tension_rel`` [-], ``tension_common`` [-] and
    ``tension_pair_correlation`` [-] from held-out tension errors ``error`` (n, 8) [N] at
    loads ``load`` (n, 8) = |T - T_rest| [N] (NaN samples left out).

    ``reference_std`` [N]: white noise of the reference the errors were taken against (the
    calibration rig's reference sensor): its variance is taken off every cable's own error
    variance (it is the reference's, not the gauges'), so it neither inflates the floor nor
    dilutes the correlations. ``pairs``: the cables (0-based) one bracket measures; their
    own errors' correlation is the mean over the pairs of cov(e_a, e_b) / sqrt(var_a var_b)
    (the reference's variance off each), and they are left out of the common part's cross
    terms. ``elapsed`` (n,) [s]: time since the tare of each sample; the own error's growth
    with it (offsets, creep and hysteresis memory accumulating after the tare) is
    ``tension_drift`` [N/s], own variance = (floor + rel x load)^2 + (drift x elapsed)^2,
    from the variance's least-squares slope on elapsed^2 in ten equal-count bins of elapsed
    (0 without ``elapsed``). ValueError with fewer than 100 finite samples."""
    e = np.asarray(error, dtype=float)
    d = np.asarray(load, dtype=float)
    if e.shape != d.shape or e.ndim != 2:
        raise ValueError(f"error {e.shape} and load {d.shape}: must both be (n, channels)")
    ok = np.isfinite(e) & np.isfinite(d)
    if np.count_nonzero(ok) < 100:
        raise ValueError(f"{np.count_nonzero(ok)} finite error samples: need >= 100")
    ref2 = float(reference_std) ** 2
    rows = np.all(ok, axis=1)
    er, dr = e[rows], d[rows]
    m = e.shape[1]
    cross = np.ones((m, m), bool)
    np.fill_diagonal(cross, False)
    for a, b in pairs:
        cross[a, b] = cross[b, a] = False
    # the common part from the cross terms of cables in different brackets
    excess = float(np.sum((er.T @ er / max(er.shape[0], 1))[cross]))
    den = float(np.sum((dr.T @ dr / max(dr.shape[0], 1))[cross]))
    common = float(np.sqrt(max(excess, 0.0) / den)) if den > 0 else 0.0
    rho = []
    for a, b in pairs:
        va = np.mean(er[:, a] ** 2) - ref2 - common**2 * np.mean(dr[:, a] ** 2)
        vb = np.mean(er[:, b] ** 2) - ref2 - common**2 * np.mean(dr[:, b] ** 2)
        cab = np.mean(er[:, a] * er[:, b]) - common**2 * np.mean(dr[:, a] * dr[:, b])
        if va > 0 and vb > 0:
            rho.append(cab / np.sqrt(va * vb))
    pair_corr = float(np.clip(np.mean(rho), -0.99, 0.99)) if rho else 0.0
    drift = 0.0
    own2 = e**2
    if elapsed is not None:
        tt = np.broadcast_to(np.asarray(elapsed, dtype=float)[:, None], e.shape)
        okt = ok & np.isfinite(tt)
        own = (e**2 - ref2 - common**2 * d**2)[okt]
        edges_t = np.quantile(tt[okt], np.linspace(0.0, 1.0, 11))
        bt = np.clip(np.searchsorted(edges_t, tt[okt], side="right") - 1, 0, 9)
        used = [b for b in range(10) if np.any(bt == b)]
        xs = np.array([np.mean(tt[okt][bt == b] ** 2) for b in used])
        ys = np.array([np.mean(own[bt == b]) for b in used])
        if xs.size >= 2 and np.ptp(xs) > 0:
            drift = float(np.sqrt(max(np.polyfit(xs, ys, 1)[0], 0.0)))
        own2 = e**2 - (drift * np.where(np.isfinite(tt), tt, 0.0)) ** 2
    dd, ee2 = d[ok], own2[ok]
    edges = np.quantile(dd, np.linspace(0.0, 1.0, 11))
    which = np.clip(np.searchsorted(edges, dd, side="right") - 1, 0, 9)
    x, y, w = [], [], []
    for b in range(10):
        k = which == b
        if np.count_nonzero(k) >= 10:
            # the own part: the RMS less the reference's noise and the common part's share
            own = np.mean(ee2[k]) - ref2 - common**2 * np.mean(dd[k] ** 2)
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
        "tension_pair_correlation": pair_corr,
        "tension_drift": drift,
        "tension_pairs": tuple(tuple(int(i) for i in p) for p in pairs),
    }


def tension_white_from_errors(errors, *, reference_std: float = 0.0) -> float:
    """``tension_white`` [N]: the white part of the cables' own tension errors per sample,
    from held-out errors ``errors`` (a sequence of (n_k, channels) [N], one per session, rows
    one sample apart). For a white part of variance w^2 and a slow part whose correlation
    over one sample is rho, half the mean squared step is w^2 + (1 - rho) x its variance
    (about w^2: the slow part moves little in one sample); less the reference's white
    variance ``reference_std``^2 (each step holds two of its samples), the mean over the
    channels, its square root. Steps with a NaN are left out; ValueError with fewer than 100
    finite steps."""
    steps = [np.diff(np.asarray(e, dtype=float), axis=0) for e in errors]
    d = np.concatenate(steps) if steps else np.zeros((0, 1))
    ok = np.isfinite(d)
    if np.count_nonzero(ok) < 100:
        raise ValueError(f"{np.count_nonzero(ok)} finite error steps: need >= 100")
    half = 0.5 * np.nanmean(np.where(ok, d, np.nan) ** 2, axis=0)
    return float(np.sqrt(max(float(np.mean(half)) - float(reference_std) ** 2, 0.0)))


@functools.lru_cache(maxsize=8)
def tension_noise_of_calibration(unit_seed: int = 0, kind: str = "linear_hyst") -> dict:
    """:func:`tension_noise_from_errors` and :func:`tension_white_from_errors` of the
    bench's calibration of ``kind`` for drive unit ``unit_seed``
    (:func:`ccrobot.twin.sensors.calibration_fit`) on its held-out sessions (tared at their
    rest window, as the bench reads its gauges)."""
    _, sessions, fit = calibration_fit(unit_seed, kind)
    by_id = {s.session_id: s for s in sessions}
    errs, loads, since = [], [], []
    tare = ProtocolParams().tare_duration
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
        since.append(np.maximum(np.asarray(ses.time, dtype=float) - tare, 0.0))
    layout = ChannelLayout(len(sessions[0].tension_ref[0]) // 2)
    ref = ProtocolParams().reference_noise_rms
    fit = tension_noise_from_errors(
        np.concatenate(errs),
        np.concatenate(loads),
        reference_std=ref,
        pairs=layout.bracket_tension_index,
        elapsed=np.concatenate(since),
    )
    return fit | {"tension_white": tension_white_from_errors(errs, reference_std=ref)}
