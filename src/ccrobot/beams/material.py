"""Material laws per beam: moment-curvature of a rectangular section.

The superelastic law is the bilinear loading curve of NiTi (model.md section 5),

    sigma(eps) = E eps                                  for |eps| <= eps_s
    sigma(eps) = sign(eps) (E eps_s + E_m (|eps| - eps_s))   beyond,

integrated exactly over a rectangle of depth ``b`` (out of the bending plane) and thickness
``w`` (in the bending direction) under a uniform curvature ``kappa`` (eps = kappa y). With
kappa_s = 2 eps_s / w and r = E_m / E, for |kappa| > kappa_s

    M(kappa) = 2 b E [ (1 - r) (eps_s w^2 / 8 - eps_s^3 / (6 kappa^2)) + r kappa w^3 / 24 ],

and M = E I kappa below, I = b w^3 / 12. M(kappa) is continuous with a continuous slope at
kappa_s, increasing and concave beyond it, so its inverse is found by Newton's method started
left of the root (monotone convergence, see :func:`curvature_from_moment`).

All functions are scalar numba kernels (``cache=True``), callable from Python too; their
``.py_func`` is the plain-Python version used by the reference loop solver.
"""

from __future__ import annotations

import math

from numba import njit

LINEAR = 0
SUPERELASTIC = 1


@njit(cache=True, error_model="numpy")
def moment_from_curvature(kappa, E, E_m, eps_s, b, w, model):
    """Bending moment [N m] of a b x w rectangle at uniform curvature ``kappa`` [1/m].

    Parameters
    ----------
    kappa : float
        Curvature [1/m] (sign kept: the law is odd).
    E, E_m : float
        Initial modulus and post-onset slope [Pa].
    eps_s : float
        Onset strain [-].
    b, w : float
        Section depth and thickness (bending direction) [m].
    model : int
        ``LINEAR`` (0) or ``SUPERELASTIC`` (1).

    Examples
    --------
    >>> round(moment_from_curvature(10.0, 50e9, 5e9, 0.01, 1e-3, 1e-3, 0), 6)  # E I kappa
    0.041667
    """
    EI = E * b * w**3 / 12.0
    k = abs(kappa)
    if model == LINEAR:
        return EI * kappa
    kappa_s = 2.0 * eps_s / w
    if k <= kappa_s:
        return EI * kappa
    r = E_m / E
    m = 2.0 * b * E * ((1.0 - r) * (eps_s * w * w / 8.0 - eps_s**3 / (6.0 * k * k))
                       + r * k * w**3 / 24.0)
    return m if kappa >= 0.0 else -m


@njit(cache=True, error_model="numpy")
def curvature_from_moment(moment, E, E_m, eps_s, b, w, model, guess=0.0):
    """Curvature [1/m] at which the section carries ``moment`` [N m]: inverse of
    :func:`moment_from_curvature` (odd, strictly increasing).

    Newton's method on M(kappa) - |moment| for kappa > kappa_s, started at
    k_lo = max(kappa_s, kappa_asymptote), where the asymptote r E I kappa + (1 - r) 1.5 E I
    kappa_s lies above M(kappa); M is concave there, so every Newton iterate stays left of the
    root and the sequence increases monotonically to it (relative step below 1e-15, at most
    100 steps). A ``guess`` (a curvature [1/m], sign ignored; e.g. the previous iterate's) with
    |guess| > k_lo starts the iteration there instead: from the right of the root one
    Newton step lands left of it (concavity), and every iterate is kept >= k_lo, so the same
    root is reached, in 1-4 steps instead of 3-7 (1 at the root itself); warm and cold
    differ by at most 1e-15 relative, the conditioning of the root (secant over tangent
    stiffness, up to E / E_m, times the rounding of M). 0, NaN or inf: the cold start.
    """
    EI = E * b * w**3 / 12.0
    m = abs(moment)
    if model == LINEAR:
        return moment / EI
    kappa_s = 2.0 * eps_s / w
    if m <= EI * kappa_s:
        return moment / EI
    r = E_m / E
    c0 = 2.0 * b * E * (1.0 - r) * eps_s * w * w / 8.0
    c1 = 2.0 * b * E * r * w**3 / 24.0
    c2 = 2.0 * b * E * (1.0 - r) * eps_s**3 / 6.0
    k_lo = max(kappa_s, (m - c0) / c1)
    k = abs(guess)
    if not (k_lo < k < math.inf):  # also for NaN
        k = k_lo
    for _ in range(100):
        f = c0 - c2 / (k * k) + c1 * k - m
        df = 2.0 * c2 / (k * k * k) + c1
        step = f / df
        k = max(k - step, k_lo)
        if abs(step) <= 1e-15 * k:
            break
    return k if moment >= 0.0 else -k


@njit(cache=True, error_model="numpy")
def secant_stiffness_and_curvature(moment, E, E_m, eps_s, b, w, model, guess=0.0):
    """(secant bending stiffness M / kappa [N m^2], curvature kappa [1/m]) of the section at
    ``moment`` [N m]; ``guess`` warm-starts the inverse law (:func:`curvature_from_moment`).
    E I and moment / (E I) for the linear law or below the onset."""
    EI = E * b * w**3 / 12.0
    if model == LINEAR or moment == 0.0:
        return EI, moment / EI
    kappa = curvature_from_moment(moment, E, E_m, eps_s, b, w, model, guess)
    return moment / kappa, kappa


@njit(cache=True, error_model="numpy")
def secant_stiffness(moment, E, E_m, eps_s, b, w, model):
    """Secant bending stiffness M / kappa [N m^2] of the section at ``moment`` [N m]
    (E I for the linear law or below the onset)."""
    # the guess given explicitly: an omitted default would compile the callee a second time
    return secant_stiffness_and_curvature(moment, E, E_m, eps_s, b, w, model, 0.0)[0]


def onset_moment(E: float, eps_s: float, b: float, w: float) -> float:
    """Moment at which the outer fibres reach the onset strain, E I 2 eps_s / w [N m]."""
    return E * b * w**3 / 12.0 * 2.0 * eps_s / w


__all__ = ["LINEAR", "SUPERELASTIC", "moment_from_curvature", "curvature_from_moment",
           "secant_stiffness", "secant_stiffness_and_curvature", "onset_moment"]
