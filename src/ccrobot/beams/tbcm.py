"""Timoshenko beam-constraint model (TBCM) of one notch beam, in Awtar's normalisation.

Loads at the tip of a beam of length h clamped at its base, in the base frame:
p = F_z h^2 / EI (tension positive), f = F_r h^2 / EI, m = M h / EI. Response: y (tip
transverse displacement / h), theta (tip rotation), x (axial elongation / h):

    [f; m] = (G + p P + p^2 Q) [y; theta]
    x = p e - 1/2 xi^T U xi - p xi^T V xi,     e = w^2 / (12 h^2)

(model.md section 3). Variants: ``H`` (Haringx/Reissner-consistent shear, default), ``E``
(Engesser), ``BCM`` (Awtar's beam-constraint model, Phi = 0) and ``EB`` (linear
Euler-Bernoulli: G with Phi = 0, no load-stiffening, no kinematic shortening).

All functions are scalar numba kernels (``cache=True``), callable from Python; ``.py_func``
gives the plain-Python version.
"""

from __future__ import annotations

from numba import njit

VARIANT_H = 0
VARIANT_E = 1
VARIANT_BCM = 2
VARIANT_EB = 3

VARIANTS = {"tbcm": VARIANT_H, "tbcm_h": VARIANT_H, "tbcm_e": VARIANT_E, "bcm": VARIANT_BCM,
            "eb": VARIANT_EB}


def shear_parameter(w: float, h: float, nu: float) -> float:
    """Shear influence coefficient k_s = k1 (1 + nu) w^2 / (6 h^2), k1 = (12 + 11 nu) /
    (10 + 10 nu) (paper Eq. ks; equals EI / (kappa G A h^2) with Cowper's kappa)."""
    k1 = (12.0 + 11.0 * nu) / (10.0 + 10.0 * nu)
    return k1 * (1.0 + nu) * w * w / (6.0 * h * h)


@njit(cache=True, error_model="numpy")
def beam_coefficients(phi, variant):
    """Coefficient matrices of the beam model for shear number Phi = 12 k_s.

    Returns
    -------
    tuple of 15 float
        (G11, G12, G22, P11, P12, P22, Q11, Q12, Q22, U11, U12, U22, V11, V12, V22); each
        matrix is symmetric.
    """
    if variant == VARIANT_BCM or variant == VARIANT_EB:
        phi = 0.0
    d = 1.0 + phi
    g11 = 12.0 / d
    g12 = -6.0 / d
    g22 = (4.0 + phi) / d
    if variant == VARIANT_EB:
        return (g11, g12, g22, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    p11 = (6.0 / 5.0 + 2.0 * phi) / d**2
    p12 = (-1.0 / 10.0 + phi * phi / 2.0) / d**2
    p22 = (2.0 / 15.0 + phi / 6.0 - phi * phi / 6.0) / d**2
    q11 = -(1.0 / 700.0 + 3.0 * phi / 140.0 + phi**2 / 20.0 + phi**3 / 12.0) / d**3
    q12 = -q11 / 2.0
    q22 = -(11.0 / 6300.0 + 83.0 * phi / 5040.0 + 3.0 * phi**2 / 80.0 + 31.0 * phi**3 / 720.0
            + phi**4 / 144.0) / d**3
    if variant == VARIANT_E:
        a = (phi / d) ** 2
        c = phi * phi * (2.0 + 5.0 * phi) / (60.0 * d**3)
        # v = [1, -1/2]: v v^T = [[1, -1/2], [-1/2, 1/4]]
        p11 += a
        p12 -= 0.5 * a
        p22 += 0.25 * a
        q11 += c
        q12 -= 0.5 * c
        q22 += 0.25 * c
    return (g11, g12, g22, p11, p12, p22, q11, q12, q22, p11, p12, p22, q11, q12, q22)


@njit(cache=True, error_model="numpy")
def beam_response(f, p, m, e, phi, variant):
    """Normalised tip response of one beam to normalised tip loads.

    Parameters
    ----------
    f, p, m : float
        Transverse force, axial force (tension positive) and moment, normalised by EI / h^2,
        EI / h^2 and EI / h.
    e : float
        Axial compliance number w^2 / (12 h^2).
    phi : float
        Shear number Phi = 12 k_s (ignored by BCM and EB).
    variant : int
        ``VARIANT_H``, ``VARIANT_E``, ``VARIANT_BCM`` or ``VARIANT_EB``.

    Returns
    -------
    y, theta, x : float
        Tip transverse displacement / h, tip rotation [rad], axial elongation / h.
    ok : bool
        False when the load-stiffness matrix is not positive definite (the beam buckled under
        compression): the response is then meaningless.

    Examples
    --------
    >>> y, th, x, ok = beam_response(0.0, 0.0, 0.1, 0.0, 0.0, VARIANT_BCM)  # pure moment
    >>> round(y, 12), round(th, 12)   # y = m / 2, theta = m (small-load limit)
    (0.05, 0.1)
    """
    return response_from_coefficients(beam_coefficients(phi, variant), f, p, m, e)


@njit(cache=True, error_model="numpy")
def response_from_coefficients(c, f, p, m, e):
    """:func:`beam_response` with the beam's coefficients ``c`` (the 15-tuple of
    :func:`beam_coefficients`) given: they depend on the shear number and the variant only,
    so the static kernel computes them once per solve rather than in every iteration."""
    k11 = c[0] + p * c[3] + p * p * c[6]
    k12 = c[1] + p * c[4] + p * p * c[7]
    k22 = c[2] + p * c[5] + p * p * c[8]
    det = k11 * k22 - k12 * k12
    ok = det > 0.0 and k11 > 0.0
    if not ok:
        return 0.0, 0.0, 0.0, False
    y = (k22 * f - k12 * m) / det
    theta = (k11 * m - k12 * f) / det
    xu = c[9] * y * y + 2.0 * c[10] * y * theta + c[11] * theta * theta
    xv = c[12] * y * y + 2.0 * c[13] * y * theta + c[14] * theta * theta
    x = p * e - 0.5 * xu - p * xv
    return y, theta, x, True
