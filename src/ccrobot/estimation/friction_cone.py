"""The friction-cone prior of a side contact's tangential force (docs/perception.md, step 2).

A contact on the tube's side transmits a tangential force of at most mu times its normal
force (Coulomb): along the backbone tangent t, |t . F| <= mu F_n, and since
F_n^2 + (t . F)^2 <= |F|^2, |t . F| <= c = mu |F| / sqrt(1 + mu^2). The prior of the
tangential component tau = t . F is uniform over [-c, c] (nothing says where in the cone a
contact sits: sticking anywhere inside it, slipping on its edge), seen through the shape's
angle error, a Gaussian of standard deviation g: U[-c, c] convolved with N(0, g^2).

The wrench and the cable lengths, with tau free, give tau's likelihood N(m, v) (the GLS
force's tangential component m and its variance v). Prior times likelihood: with
s^2 = v + g^2, the uniform part's posterior is N(m, s^2) truncated to [-c, c], and

    E[tau]   = (v E[u] + g^2 m) / s^2
    Var[tau] = v g^2 / s^2 + (v / s^2)^2 Var[u]
    p(m)     = (Phi((c - m) / s) - Phi((-c - m) / s)) / (2 c)   (the marginal likelihood)

with E[u], Var[u] the truncated normal's moments. c -> 0 is the Gaussian prior N(0, g^2)
(E[tau] = m g^2 / s^2, p(m) = N(m; 0, s^2)); a wide c leaves tau to the data at the price
of the Occam factor 2 c / sqrt(2 pi v). The tip's end face takes c = |F|: a load of any
direction, isotropic, has its component along an axis uniform over +-|F| (Archimedes'
hat-box theorem), so side and end face are compared by the same marginal likelihood.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["cone_posterior"]

_SQRT2 = math.sqrt(2.0)
_LOG2PI = math.log(2.0 * math.pi)


@njit(cache=True)
def cone_posterior(m: float, v: float, c: float, g: float):
    """Posterior of a tangential force component under the friction-cone prior.

    Parameters
    ----------
    m, v : float
        Mean [N] and variance [N^2] of its likelihood (the data alone, tau free; v > 0).
    c : float
        Half-width of the cone's uniform prior [N] (>= 0; 0: the Gaussian prior alone).
    g : float
        Standard deviation of the Gaussian the uniform is seen through [N] (the shape's
        angle error x |F|; >= 0, and > 0 when c = 0).

    Returns
    -------
    mean, var : float
        Posterior mean [N] and variance [N^2] of tau.
    nll2 : float
        -2 log of the marginal likelihood p(m) [-2 log(1/N)].
    slope : float
        d mean / d m [-] (the posterior mean's sensitivity to the data).
    chi2 : float
        The prior's share of the fit's chi^2: (distance of m outside [-c, c])^2 / s^2 [-]
        (m^2 / s^2 for the Gaussian prior).

    Notes
    -----
    Beyond 37 s outside the cone (the truncated normal's mass underflows) the mean is the
    cone's edge less the Mills ratio's asymptote s^2 / (|m| - c), the variance s^4 /
    (|m| - c)^2, and p(m) its asymptotic tail.
    """
    s2 = v + g * g
    s = math.sqrt(s2)
    if c <= 1e-6 * s:  # the Gaussian prior (the cone narrower than the data can tell)
        return (
            m * g * g / s2,
            v * g * g / s2,
            m * m / s2 + _LOG2PI + math.log(s2),
            g * g / s2,
            m * m / s2,
        )
    sign = 1.0 if m >= 0.0 else -1.0
    x = abs(m)
    a = (-c - x) / s  # the cone's ends in units of s about the data
    b = (c - x) / s
    out = max(x - c, 0.0)
    if b > -37.0:
        # Phi(b) - Phi(a) from erfc (accurate in the tails, where m lies beyond the edge)
        Z = 0.5 * (math.erfc(-b / _SQRT2) - math.erfc(-a / _SQRT2))
        pa = math.exp(-0.5 * a * a) / math.sqrt(2.0 * math.pi)
        pb = math.exp(-0.5 * b * b) / math.sqrt(2.0 * math.pi)
        r = (pa - pb) / Z
        mean_u = x + s * r
        var_u = max(s2 * (1.0 + (a * pa - b * pb) / Z - r * r), 0.0)
        nll2 = 2.0 * math.log(2.0 * c) - 2.0 * math.log(Z)
    else:  # far outside the cone: the truncated normal's tail asymptotes
        d = x - c
        mean_u = c - s2 / d
        var_u = s2 * s2 / (d * d)
        nll2 = 2.0 * math.log(2.0 * c) + b * b + _LOG2PI + 2.0 * math.log(-b)
    mean = (v * mean_u + g * g * x) / s2
    var = v * g * g / s2 + (v / s2) ** 2 * var_u
    slope = (v * var_u / s2 + g * g) / s2
    return sign * mean, var, nll2, slope, out * out / s2
