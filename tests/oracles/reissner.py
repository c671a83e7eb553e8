"""Geometrically exact planar Reissner (Simo-Reissner) cantilever: a test oracle.

A straight beam of length h is clamped at its base and loaded at its tip by a dead force
(F_r transverse, F_z axial, tension positive, both in the base frame) and a moment M. The
beam axis is z, the bending plane x-z, and rotations are about +y (z turns toward x), as in
model.md section 1 for an odd beam.

Conventions (arc length s in [0, h] of the undeformed beam):

- section angle theta(s): the section director d3 = (sin theta, cos theta) (x, z); the shear
  director d1 = (cos theta, -sin theta).
- internal force n(s): force that the distal part exerts on the proximal part; with a dead
  tip load and no distributed load it is the tip force (F_r, F_z) everywhere. Its section
  components are N = n . d3 (axial) and V = n . d1 (shear), so the shear force is the one in
  the plane of the section (Haringx / Reissner).
- strains: eps = N / EA, gamma = V / kGA, curvature kappa = theta' = kappa(M_int) with
  M_int / EI for the linear law or a user-supplied moment-curvature law.
- kinematics: r' = (1 + eps) d3 + gamma d1, that is
  x' = (1 + eps) sin theta + gamma cos theta, z' = (1 + eps) cos theta - gamma sin theta.
- moment balance of the distal part: M_int' = -(r' x n)_y = -(z' F_r - x' F_z).

Boundary conditions: x = z = theta = 0 at s = 0 and M_int(h) = M. The internal force being
known, the single unknown is the base moment M_int(0): it is found by shooting
(``scipy.integrate.solve_ivp``, DOP853, rtol 1e-11) with a secant root finder; large
transverse loads are ramped up in steps so that the root stays on the branch connected to
the straight beam (the stable one below the buckling load).

The core works in Awtar's normalisation (model.md section 3): s / h, lengths / h, forces
times h^2 / EI, moments times h / EI. Then kGA h^2 / EI = 1 / k_s and EA h^2 / EI = 1 / e.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

RTOL = 1e-11
ATOL = 1e-13  # normalised units (lengths / h, moments h / EI)


@dataclass(frozen=True)
class TipResponse:
    """Normalised tip response of the cantilever.

    Attributes
    ----------
    y : float
        Tip transverse displacement / h.
    theta : float
        Tip section rotation [rad].
    x : float
        Axial elongation / h (the tip sits at z = h (1 + x)).
    base_moment : float
        Internal moment at the base, times h / EI.
    """

    y: float
    theta: float
    x: float
    base_moment: float


def _integrate(m0, f, p, k_s, e, kappa_of_m):
    from scipy.integrate import solve_ivp

    def rhs(_s, q):
        _x, _z, th, mi = q
        sn, cs = math.sin(th), math.cos(th)
        eps = (f * sn + p * cs) * e  # N / EA
        gam = (f * cs - p * sn) * k_s  # V / kGA
        dx = (1.0 + eps) * sn + gam * cs
        dz = (1.0 + eps) * cs - gam * sn
        return (dx, dz, kappa_of_m(mi), -(dz * f - dx * p))

    sol = solve_ivp(
        rhs,
        (0.0, 1.0),
        (0.0, 0.0, 0.0, m0),
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol


def solve_normalized(
    f: float,
    p: float,
    m: float,
    k_s: float = 0.0,
    e: float = 0.0,
    kappa_of_m: Callable[[float], float] | None = None,
) -> TipResponse:
    """Tip response of the Reissner cantilever to normalised tip loads.

    Parameters
    ----------
    f, p, m : float
        Transverse force F_r h^2 / EI, axial force F_z h^2 / EI (tension positive) and
        moment M h / EI, dead loads in the base frame.
    k_s : float
        Shear compliance number EI / (kGA h^2); 0 is shear-rigid.
    e : float
        Axial compliance number EI / (EA h^2) (w^2 / (12 h^2) for a rectangle); 0 is
        inextensible.
    kappa_of_m : callable, optional
        Normalised moment-curvature law, kappa h as a function of M_int h / EI; default the
        linear law kappa h = M_int h / EI.

    Raises
    ------
    RuntimeError
        If the integration or the shooting does not converge (an oracle never guesses).
    """
    law = kappa_of_m if kappa_of_m is not None else (lambda mi: mi)

    # Large loads are ramped up (natural-parameter continuation, steps of 0.5 in |f| + |m|)
    # so that the shooting stays on the branch connected to the straight beam; the linear
    # base moment m + f starts the first step.
    steps = max(1, math.ceil((abs(f) + abs(m)) / 0.5))
    m0 = None
    for k in range(1, steps + 1):
        t = k / steps
        m0 = _shoot(t * f, t * p, t * m, k_s, e, law, guess=t * (m + f) if m0 is None else m0)
    q = _integrate(m0, f, p, k_s, e, law).y[:, -1]
    return TipResponse(y=float(q[0]), theta=float(q[2]), x=float(q[1] - 1.0), base_moment=float(m0))


def _shoot(f, p, m, k_s, e, law, guess):
    """Base moment M_int(0) h / EI for which M_int(h) = M (secant method)."""
    from scipy.optimize import root_scalar

    def residual(m0):
        return _integrate(m0, f, p, k_s, e, law).y[3, -1] - m

    step = 1e-3 * max(1.0, abs(guess))
    res = root_scalar(residual, x0=guess, x1=guess + step, method="secant", xtol=1e-14, rtol=1e-14)
    if not res.converged or abs(residual(res.root)) > 1e-11 * max(1.0, abs(m)):
        raise RuntimeError(f"shooting did not converge: {res.flag}")
    return res.root


def solve_cantilever(
    h: float,
    EI: float,
    kGA: float,
    EA: float,
    F_r: float,
    F_z: float,
    M: float,
    curvature_from_moment: Callable[[float], float] | None = None,
) -> tuple[float, float, float]:
    """Tip displacement and rotation of the Reissner cantilever, in SI.

    Parameters
    ----------
    h : float
        Beam length [m].
    EI, kGA, EA : float
        Bending [N m^2], shear [N] and axial [N] stiffness; ``math.inf`` makes the beam
        shear-rigid or inextensible.
    F_r, F_z, M : float
        Tip force, transverse and axial (tension positive) [N], and tip moment about +y
        [N m], dead loads in the base frame.
    curvature_from_moment : callable, optional
        Moment-curvature law kappa [1/m] of M_int [N m]; default M_int / EI.

    Returns
    -------
    u_r, u_z, theta : float
        Tip transverse displacement [m], tip axial displacement [m] (elongation positive),
        tip section rotation [rad].
    """
    law = None
    if curvature_from_moment is not None:

        def law(mi):
            return curvature_from_moment(mi * EI / h) * h

    tip = solve_normalized(
        F_r * h * h / EI,
        F_z * h * h / EI,
        M * h / EI,
        k_s=EI / (kGA * h * h),
        e=EI / (EA * h * h),
        kappa_of_m=law,
    )
    return tip.y * h, tip.x * h, tip.theta


def elastica_tip_force(theta_tip: float) -> tuple[float, float, float]:
    """Closed-form inextensible, shear-rigid elastica under a transverse dead tip force.

    EI theta'' = -F cos theta integrates once to (theta')^2 / 2 = f (sin theta_L - sin theta)
    (s / h, f = F h^2 / EI), so sqrt(2 f) = int_0^theta_L dtheta / sqrt(sin theta_L -
    sin theta); the substitution sin theta = sin theta_L - t^2 removes the end singularity.
    The base moment sqrt(2 f sin theta_L) equals f z_L, which gives z_L; y_L follows from
    y_L = int sin theta ds.

    Returns
    -------
    f, y, z : float
        Normalised force giving tip rotation ``theta_tip`` (0 < theta_tip < pi/2) and the
        tip position / h.
    """
    from scipy.integrate import quad

    sl = math.sin(theta_tip)

    def dth(t):  # d theta / dt times 1 / sqrt(sin theta_L - sin theta) = 2 / cos theta
        return 2.0 / math.sqrt(1.0 - (sl - t * t) ** 2)

    integral = quad(dth, 0.0, math.sqrt(sl), epsabs=0.0, epsrel=1e-13)[0]
    f = 0.5 * integral**2
    y = quad(lambda t: (sl - t * t) * dth(t), 0.0, math.sqrt(sl), epsabs=0.0, epsrel=1e-13)[0]
    y /= math.sqrt(2.0 * f)
    z = math.sqrt(2.0 * sl / f)
    return f, y, z


__all__ = ["TipResponse", "elastica_tip_force", "solve_cantilever", "solve_normalized"]
