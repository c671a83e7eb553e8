"""The location step: score candidate contact locations with the static model.

Every candidate location is one load case of one batch :meth:`ccrobot.Solver.solve` call
(``Contact`` with per-case ``s``). Two scores:

* :func:`weighted_scores` (the default method): for each candidate s, the backbone point
  r(s) of the solved shape gives the contact wrench model w = A(s) F, A = [I; [r]x]; the
  force is profiled out by generalised least squares against the measured contact wrench
  (F/T minus the cables' wrench, covariance from the sensor noise and the model error),
  plus the noise-weighted residuals of the eight cable length changes. The score is
  -2 log-likelihood (chi^2 plus log det of the covariance), so differences are Delta chi^2.
* :func:`paper_scores`: the paper's cost, ||M_s - M_th(s)||^2 / M_max^2 +
  sum_a (dL_a^model(s) - dL_a^measured)^2 / L_max^2, with the force held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ccrobot.estimation._kernels import gls_scores
from ccrobot.estimation.friction_cone import cone_posterior
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.statics import ModelArrays, StaticsResult

__all__ = [
    "Scores",
    "interval_from_profile",
    "paper_scores",
    "parabola",
    "surface_points",
    "weighted_scores",
    "weighted_scores_of_frames",
    "weighted_scores_reference",
]

_NO_PRIOR = np.zeros((3, 3))
_ZERO3 = np.zeros(3)


@dataclass(frozen=True, eq=False)
class Scores:
    """Scores of B candidates: cost (B,) (-2 log-likelihood; the paper's cost), chi2 (B,)
    (its chi^2 part; NaN for the paper's cost), force (B, 3) [N] (profiled or held), force
    covariance (B, 3, 3) [N^2] (NaN for the paper's cost), backbone point (B, 3) and
    section rotation (B, 3, 3) at each candidate, converged (B,) bool; gain (B, 3, 6) the
    GLS map from the contact wrench to the force (None: not a linear estimate)."""

    cost: np.ndarray
    chi2: np.ndarray
    force: np.ndarray
    force_cov: np.ndarray
    point: np.ndarray
    rotation: np.ndarray
    converged: np.ndarray
    gain: np.ndarray | None = None


def _skew(r: np.ndarray) -> np.ndarray:
    """(B, 3, 3) [r]x: [r]x F = r x F."""
    S = np.zeros((*r.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -r[..., 2], r[..., 1]
    S[..., 1, 0], S[..., 1, 2] = r[..., 2], -r[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -r[..., 1], r[..., 0]
    return S


#: below this fraction of the force guess across the tangent, a side candidate's point moves
#: toward the backbone in proportion (:func:`surface_points`)
_ACROSS_FULL = 0.5


def surface_points(point: np.ndarray, rot: np.ndarray, force_dir: np.ndarray, radius) -> np.ndarray:
    """(B, 3) the points the contact force acts on [m, base frame]: the backbone points
    ``point`` (B, 3) moved ``radius`` (B,) or a number [m] (the tube's outer radius on the
    side; 0: the backbone, as for the tip's end face, whose load acts on its centre) onto the
    surface the force pushes on, opposite the force's part across the tangent (``rot``
    (B, 3, 3), column 2 the unit tangent; ``force_dir`` (3,) the force guess's unit
    direction, zeros: none, the backbone points).

    A probe on the side pushes on the surface point r(s) - R p / |p| (p the force's part
    across the tangent t): its moment about the base differs from the backbone point's by
    -R (p / |p|) x (t . F) t, across the force, R (t . F) / |p| along t as a shift of the
    site would move it; the friction's tangential force makes that a systematic offset of
    the site (a sticking probe's force gains a component toward the tip as the tube bends
    away under it), not noise. Where the guess lies less than half across the tangent (a
    force a side contact could not hold inside its friction cone) the shift shrinks in
    proportion: R |p| / 0.5 at most, continuous down to a force along the tangent.

    >>> t = np.eye(3)[None]  # tangent along z
    >>> surface_points(np.zeros((1, 3)), t, np.array([1.0, 0.0, 0.0]), 1e-3)
    array([[-0.001,  0.   ,  0.   ]])
    """
    point = np.asarray(point, dtype=float)
    tan = np.asarray(rot, dtype=float)[..., :, 2]
    d = np.asarray(force_dir, dtype=float)
    across = d[None, :] - tan * (tan @ d)[:, None]
    size = np.sqrt(np.einsum("bi,bi->b", across, across))
    k = np.asarray(radius, dtype=float) / np.maximum(size, _ACROSS_FULL)
    return point - k[..., None] * across


def _checked_radius(radius, B: int):
    """``radius`` (None: 0) as a float array (B,) [m], finite and >= 0, else ValueError."""
    if radius is None:
        return None
    r = np.array(np.broadcast_to(np.asarray(radius, dtype=float), (B,)), dtype=float)
    if not np.all(np.isfinite(r) & (r >= 0.0)):
        raise ValueError(
            f"radius = {radius!r}: the surface offset of each candidate must be finite and >= 0 [m]"
        )
    return r


def weighted_scores_reference(
    model: ModelArrays,
    result: StaticsResult,
    s: np.ndarray,
    contact_wrench: np.ndarray,
    wrench_cov: np.ndarray,
    force_guess: np.ndarray,
    position_std: np.ndarray,
    length_meas: np.ndarray,
    length_std: np.ndarray,
    tangent_std: np.ndarray,
    force_range: float = 0.5,
    force_prior: np.ndarray | None = None,
    cone=None,
    radius=None,
) -> Scores:
    """Noise-weighted scores of the candidates ``s`` (B,) [m] of a batch ``result``.

    ``contact_wrench`` (6,) [N, N m] about the base origin; ``wrench_cov`` (6, 6) its
    covariance from the sensors; ``position_std`` (B,) [m] the model's backbone position
    error at each candidate (a moment error |F| x position_std across the force);
    ``length_meas`` / ``length_std`` (8,) [m] the measured cable length changes (NaN: slack,
    left out) and their standard deviations; ``tangent_std`` (B,) [N] the standard deviation of the force's
    component along the backbone tangent at each candidate: a frictionless contact on the
    tube's side pushes along the surface normal (t . F = 0, held to the shape's angle error
    x |F|); inf frees it (the tip's end face, where a load may have any direction), at
    the price of the Occam factor of that extra parameter over +-``force_range`` [N] (0:
    none). ``force_prior`` (3, 3) [1/N^2]: a precision on the force added to every
    candidate (a known load direction holds the force's components across it to zero).
    ``cone`` (B,) or a number [N] (default 0): the half-width of the friction cone's
    uniform prior on the tangential force (:mod:`ccrobot.estimation.friction_cone`), seen
    through ``tangent_std``, at the candidates where both are finite and > 0: the force is
    then the posterior mean, its covariance the posterior's and the tangential term of the
    cost -2 log p(m) - log(2 pi v) (m, v: the tangential force's mean and variance from the
    data alone; the free candidate's Occam factor is the same term for a cone of
    +-``force_range`` seen through nothing). ``radius`` (B,) or a number [m] (default None:
    0): each candidate's force acts on its :func:`surface_points` (the tube's surface
    opposite the force guess's part across the tangent, ``radius`` off the backbone; 0 on
    the backbone, the tip's end face).
    """
    Q = np.zeros((3, 3)) if force_prior is None else np.asarray(force_prior, float)
    point, rot = backbone_frames(model, result, s)
    B = point.shape[0]
    f2 = float(force_guess @ force_guess)
    fhat = force_guess / np.sqrt(f2) if f2 > 0 else np.zeros(3)
    radius = _checked_radius(radius, B)
    at = point if radius is None else surface_points(point, rot, fhat, radius)
    A = np.zeros((B, 6, 3))
    A[:, :3, :] = np.eye(3)
    A[:, 3:, :] = _skew(at)
    across = np.eye(3) - np.outer(fhat, fhat)
    cov = np.broadcast_to(wrench_cov, (B, 6, 6)).copy()
    cov[:, 3:, 3:] += (position_std**2 * f2)[:, None, None] * across
    P = np.linalg.inv(cov)
    AtP = np.einsum("bki,bkl->bil", A, P)  # (B, 3, 6)
    N = np.einsum("bil,blj->bij", AtP, A)  # (B, 3, 3)
    tan = rot[:, :, 2]
    wt = np.where(np.isfinite(tangent_std), 1.0 / np.square(tangent_std), 0.0)
    c = np.broadcast_to(0.0 if cone is None else np.asarray(cone, float), (B,))
    in_cone = (c > 0) & (wt > 0)
    wt = np.where(in_cone, 0.0, wt)  # the cone's candidates: the data's force first
    N = N + wt[:, None, None] * np.einsum("bi,bj->bij", tan, tan)  # the normal-contact prior
    N = N + Q
    Ninv = np.linalg.inv(N)
    F = np.einsum("bij,bjl,l->bi", Ninv, AtP, contact_wrench)
    r = contact_wrench - np.einsum("bki,bi->bk", A, F)
    chi = np.einsum("bk,bkl,bl->b", r, P, r) + wt * np.einsum("bi,bi->b", tan, F) ** 2
    chi = chi + np.einsum("bi,ij,bj->b", F, Q, F)
    _, logdet = np.linalg.slogdet(cov)
    for b in np.flatnonzero(in_cone):  # the friction cone's posterior (its own module)
        k = Ninv[b] @ tan[b]
        v = float(tan[b] @ k)
        m = float(tan[b] @ F[b])
        mean, var, nll2, _, chi_t = cone_posterior(m, v, float(c[b]), float(tangent_std[b]))
        F[b] = F[b] + k / v * (mean - m)
        Ninv[b] = Ninv[b] + (var - v) * np.outer(k, k) / v**2
        chi[b] += chi_t
        logdet[b] += nll2 - chi_t - math.log(2 * math.pi * v)
    # Occam factor of a free-direction (tip face) candidate: its extra parameter, the force
    # along the tangent, spread over an a-priori range +-force_range, pinned to sigma_post
    free = (wt == 0.0) & ~in_cone
    if np.any(free):
        sd_t = np.sqrt(np.maximum(np.einsum("bi,bij,bj->b", tan, Ninv, tan), 1e-18))
        logdet = logdet + np.where(
            free,
            2.0 * np.log(np.maximum(2.0 * force_range / (np.sqrt(2 * np.pi) * sd_t), 1.0)),
            0.0,
        )
    taut = np.isfinite(length_meas)  # NaN: a slack cable, left out
    dL = (np.asarray(result.cable_length_change).reshape(B, -1) - length_meas)[:, taut]
    chi = chi + np.sum((dL / length_std[taut]) ** 2, axis=1)
    ok = np.asarray(result.converged).reshape(B)
    return Scores(
        np.where(ok, chi + logdet, np.inf), np.where(ok, chi, np.inf), F, Ninv, point, rot, ok
    )


def paper_scores(
    result: StaticsResult,
    moment_meas: np.ndarray,
    length_meas: np.ndarray,
    force: np.ndarray,
    torque_range: float,
    length_range: float,
    model: ModelArrays,
    s: np.ndarray,
) -> Scores:
    """The paper's cost of each candidate (B,): the model's sensed moment (about the base
    origin, ``result.sensed_wrench`` turned to the base frame by the caller's convention:
    presets have the sensor at the base origin) against the measured one over the torque
    range, and the cable length changes against the encoders' over the encoder range."""
    B = np.size(s)
    M = np.asarray(result.sensed_wrench).reshape(B, 6)[:, 3:]
    dL = np.asarray(result.cable_length_change).reshape(B, -1)
    taut = np.isfinite(length_meas)  # NaN: a slack cable, left out
    cost = (
        np.sum((moment_meas - M) ** 2, axis=1) / torque_range**2
        + np.sum(((dL - length_meas)[:, taut]) ** 2, axis=1) / length_range**2
    )
    ok = np.asarray(result.converged).reshape(B)
    point, rot = backbone_frames(model, result, s)
    return Scores(
        np.where(ok, cost, np.inf),
        np.full(B, np.nan),
        np.broadcast_to(force, (B, 3)),
        np.full((B, 3, 3), np.nan),
        point,
        rot,
        ok,
    )


def _div(a: float, b: float) -> float:
    """a / b of two floats as numpy's float64 division gives it: +-inf or NaN for a zero
    divisor (no exception)."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def parabola(s: np.ndarray, cost: np.ndarray) -> tuple[float, float]:
    """Vertex and curvature a of the parabola a (x - x0)^2 + c through three points
    (x0 nan and a <= 0 when it is not convex). (On Python floats: numpy's float64
    arithmetic, operation for operation, at a tenth of its scalars' cost.)"""
    s0, s1, s2 = np.asarray(s, dtype=float).tolist()
    c0, c1, c2 = np.asarray(cost, dtype=float).tolist()
    d01, d12, d02 = s1 - s0, s2 - s1, s2 - s0
    a = _div(_div(c2 - c1, d12) - _div(c1 - c0, d01), d02)
    if not math.isfinite(a) or a <= 0:
        return float("nan"), a if math.isfinite(a) else 0.0
    b = _div(c1 - c0, d01) - a * (s0 + s1)
    return _div(-b, 2 * a), a


def interval_from_profile(
    s: np.ndarray, cost: np.ndarray, i: int, level: float
) -> tuple[float, float]:
    """The interval around grid point ``i`` where cost - cost[i] <= level, its ends
    interpolated linearly between grid points (clipped at the grid's ends). (On Python
    floats, as :func:`parabola`.)"""
    s = np.asarray(s, dtype=float).tolist()
    cost = np.asarray(cost, dtype=float).tolist()
    level = float(level)
    c0 = cost[i]
    lo = s[0]
    for j in range(i, 0, -1):
        if cost[j - 1] - c0 > level:
            t = _div(level - (cost[j] - c0), cost[j - 1] - cost[j])
            lo = s[j] + t * (s[j - 1] - s[j]) if math.isfinite(t) else s[j]
            break
    hi = s[-1]
    for j in range(i, len(s) - 1):
        if cost[j + 1] - c0 > level:
            t = _div(level - (cost[j] - c0), cost[j + 1] - cost[j])
            hi = s[j] + t * (s[j + 1] - s[j]) if math.isfinite(t) else s[j]
            break
    return lo, hi


def weighted_scores(
    model: ModelArrays,
    result: StaticsResult,
    s: np.ndarray,
    contact_wrench: np.ndarray,
    wrench_cov: np.ndarray,
    force_guess: np.ndarray,
    position_std: np.ndarray,
    length_meas: np.ndarray,
    length_std: np.ndarray,
    tangent_std: np.ndarray,
    force_range: float = 0.5,
    force_prior: np.ndarray | None = None,
    cone=None,
    radius=None,
) -> Scores:
    """:func:`weighted_scores_reference` with the per-candidate GLS compiled
    (:func:`ccrobot.estimation._kernels.gls_scores`): the same arguments and result."""
    point, rot = backbone_frames(model, result, s)
    B = point.shape[0]
    return weighted_scores_of_frames(
        point,
        rot,
        np.asarray(result.cable_length_change).reshape(B, -1),
        np.asarray(result.converged).reshape(B),
        contact_wrench,
        wrench_cov,
        force_guess,
        position_std,
        length_meas,
        length_std,
        tangent_std,
        force_range,
        force_prior,
        cone,
        radius,
    )


def _per_candidate(x, B: int) -> np.ndarray:
    """``x`` (a number or (B,)) as a writable C-contiguous float array (B,) (the kernel's
    one argument type): as given when it already is one, else a copy."""
    if (
        isinstance(x, np.ndarray)
        and x.shape == (B,)
        and x.dtype == np.float64
        and x.flags.c_contiguous
        and x.flags.writeable
    ):
        return x
    return np.array(np.broadcast_to(x, (B,)), dtype=float)


def weighted_scores_of_frames(
    point: np.ndarray,
    rot: np.ndarray,
    length_change: np.ndarray,
    converged: np.ndarray,
    contact_wrench: np.ndarray,
    wrench_cov: np.ndarray,
    force_guess: np.ndarray,
    position_std: np.ndarray,
    length_meas: np.ndarray,
    length_std: np.ndarray,
    tangent_std: np.ndarray,
    force_range: float = 0.5,
    force_prior: np.ndarray | None = None,
    cone=None,
    radius=None,
) -> Scores:
    """:func:`weighted_scores` of B candidates given by their solved frames instead of a
    batch result: backbone point (B, 3) [m] and section rotation (B, 3, 3) at each
    candidate, the model's cable length changes (B, 8) [m] and ``converged`` (B,) bool (a
    re-acquisition spread over updates scores the shapes it solved earlier against a new
    frame's wrench). ``radius``: as :func:`weighted_scores_reference`'s (the backbone
    points stay the scores' ``point``)."""
    B = point.shape[0]
    f2 = float(force_guess @ force_guess)
    fhat = force_guess / math.sqrt(f2) if f2 > 0 else _ZERO3
    radius = _checked_radius(radius, B)
    at = point if radius is None else np.ascontiguousarray(surface_points(point, rot, fhat, radius))
    cost = np.empty(B)
    chi2 = np.empty(B)
    force = np.empty((B, 3))
    fcov = np.empty((B, 3, 3))
    gain = np.empty((B, 3, 6))
    gls_scores(
        at,
        rot,
        np.asarray(contact_wrench, float),
        np.asarray(wrench_cov, float),
        _per_candidate(position_std, B),
        fhat,
        f2,
        _per_candidate(tangent_std, B),
        _per_candidate(0.0 if cone is None else cone, B),
        np.ascontiguousarray(length_change, dtype=float),
        np.asarray(length_meas, float),
        np.asarray(length_std, float),
        float(force_range),
        _NO_PRIOR if force_prior is None else np.asarray(force_prior, float),
        cost,
        chi2,
        force,
        fcov,
        gain,
    )
    ok = np.asarray(converged, dtype=bool)
    return Scores(
        np.where(ok, cost, np.inf), np.where(ok, chi2, np.inf), force, fcov, point, rot, ok, gain
    )
