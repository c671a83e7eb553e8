"""The mean bending moment along a deflected beam under tip loads: the moment at which the
superelastic law gives a beam its secant stiffness (docs/model.md section 5).

A beam runs from its clamped base (the origin of its bending frame) to its tip at (r, z) with
tip rotation theta; the distal body loads its tip with the force (F_r, F_z) (bending-frame x
and z, tension positive) and the moment M about the tip point (y component). The section at
the centreline point (r_s, z_s) carries the moment of every distal load about itself,

    M(s) = M + (z - z_s) F_r - (r - r_s) F_z,

so M at the tip and M + z F_r - r F_z at the root. Its mean over the beam is that expression
at the centreline's mean point. On the cubic Hermite centreline of the beam (the deflected
shape of a beam under tip loads; end slopes 0 and theta, z linear in the arc fraction xi),
r_s = r (3 xi^2 - 2 xi^3) + z theta (xi^3 - xi^2) and z_s = xi z, the means are
r_mean = r / 2 - z theta / 12 and z_mean = z / 2, so

    M_mean = M + z F_r / 2 - (r / 2 + z theta / 12) F_z.

For a circular arc (a pure moment) r - r_mean = 2 r / 3 to second order in theta, which the
cubic reproduces (r = h theta / 2, z = h); the end moments' average (r - r_mean = r / 2) is
the moment along the chord and understates a compressive F_z's share by a quarter.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy")
def mean_bending_moment(Fr, Fz, M, r, z, theta):
    """Mean bending moment [N m] along a beam whose tip sits at (r, z) [m] with rotation
    ``theta`` [rad] in its bending frame, under the tip force (Fr, Fz) [N] (bending-frame x and
    z; tension positive) and tip moment M [N m] (y component, about the tip point).

    Examples
    --------
    >>> mean_bending_moment(0.0, 0.0, 1e-3, 0.0, 7e-4, 0.0)   # a pure moment: uniform
    0.001
    >>> round(mean_bending_moment(1.0, 0.0, 0.0, 0.0, 7e-4, 0.0), 12)   # M + F_r h / 2
    0.00035
    """
    return M + 0.5 * z * Fr - (0.5 * r + z * theta / 12.0) * Fz


__all__ = ["mean_bending_moment"]
