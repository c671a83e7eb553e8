"""Evidence for the beam models (ccrobot.beams): analytic references and a Reissner oracle.

Sections:

0. the oracle itself (tests/oracles/reissner.py) against closed-form solutions;
1. BCM coefficients (Awtar's numbers);
2. linear limit: the Timoshenko cantilever;
3. TBCM (variant H) against the geometrically exact Reissner cantilever for the robot's
   beams: the error levels of model.md section 3, the axial shortening, the beam-column
   (p) terms;
4. variant E against variant H;
5. the superelastic moment-curvature law;
6. loss of stability under compression (``ok``) against the exact column buckling loads.

Normalisation (model.md section 3): f = F_r h^2 / EI, p = F_z h^2 / EI (tension positive),
m = M h / EI; y = tip transverse displacement / h, theta = tip rotation [rad], x = axial
elongation / h; k_s = EI / (kGA h^2), Phi = 12 k_s, e = w^2 / (12 h^2) = EI / (EA h^2).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from ccrobot.beams import (
    LINEAR,
    SUPERELASTIC,
    VARIANT_BCM,
    VARIANT_E,
    VARIANT_EB,
    VARIANT_H,
    beam_coefficients,
    beam_response,
    curvature_from_moment,
    moment_from_curvature,
    secant_stiffness,
    shear_parameter,
)
from oracles.reissner import (
    elastica_tip_force,
    solve_cantilever,
    solve_normalized,
)

# The robot's beams (model.md section 1), SI.
H_BEAM = 0.7e-3  # beam height along the axis [m]
B_WEB = 0.7e-3  # section depth out of the bending plane [m]
E_MOD = 47.05e9  # Young's modulus [Pa]
NU = 0.3  # Poisson ratio [-]
W_BEAMS = {"A_w0.6": 0.6e-3, "B_w0.4": 0.4e-3}  # beam thickness in the bending direction [m]


def beam_numbers(w):
    """(k_s, Phi, e) of a robot beam of thickness ``w`` [m]."""
    k_s = shear_parameter(w, H_BEAM, NU)
    return k_s, 12.0 * k_s, w * w / (12.0 * H_BEAM * H_BEAM)


def tbcm(f, p, m, w, variant=VARIANT_H):
    """beam_response for a robot beam of thickness ``w``: (y, theta, x, ok)."""
    _, phi, e = beam_numbers(w)
    return beam_response(f, p, m, e, phi, variant)


def rel(a, b):
    """Relative error of ``a`` with respect to the reference ``b``."""
    return abs(a / b - 1.0)


# --------------------------------------------------------------------------------------
# 0. The oracle against closed-form solutions
# --------------------------------------------------------------------------------------


def test_oracle_small_force_is_euler_bernoulli():
    """Shear-rigid, inextensible, f -> 0: y = f / 3, theta = f / 2 (y, theta exact to O(f^3))."""
    f = 1e-6
    tip = solve_normalized(f, 0.0, 0.0)
    assert tip.y == pytest.approx(f / 3.0, rel=1e-9)  # [-]
    assert tip.theta == pytest.approx(f / 2.0, rel=1e-9)  # [-]
    assert tip.x == pytest.approx(-(f**2) / 15.0, rel=1e-6)  # BCM: -1/2 xi^T P xi


def test_oracle_small_force_adds_timoshenko_shear():
    """Shear-flexible: y = f / 3 + k_s f; theta = f / 2 unchanged (k_s chosen freely)."""
    f, k_s = 1e-6, 0.2
    tip = solve_normalized(f, 0.0, 0.0, k_s=k_s)
    assert tip.y == pytest.approx(f / 3.0 + k_s * f, rel=1e-9)  # [-]
    assert tip.theta == pytest.approx(f / 2.0, rel=1e-9)  # [-]


@pytest.mark.parametrize("m", [0.3, 1.0, 2.5])
def test_oracle_pure_moment_is_a_circular_arc(m):
    """Pure moment: N = V = 0, so no shear or stretch; arc of curvature m:
    theta = m, y = (1 - cos m) / m, 1 + x = sin m / m (exact, any k_s and e)."""
    tip = solve_normalized(0.0, 0.0, m, k_s=0.2, e=0.05)
    assert tip.theta == pytest.approx(m, abs=1e-12)  # [rad]
    assert tip.y == pytest.approx((1.0 - math.cos(m)) / m, abs=1e-12)  # [-]
    assert tip.x == pytest.approx(math.sin(m) / m - 1.0, abs=1e-12)  # [-]


def test_oracle_pure_axial_load_stretches_by_p_e():
    """Axial tip force only: uniform strain N / EA = p e, x = p e exactly."""
    tip = solve_normalized(0.0, 2.0, 0.0, k_s=0.2, e=0.05)
    assert tip.x == pytest.approx(0.1, abs=1e-12)  # [-]
    assert tip.y == 0.0 and tip.theta == 0.0


@pytest.mark.parametrize("theta_tip_deg", [20.0, 60.0, 85.0])
def test_oracle_large_deflection_matches_elastica_quadrature(theta_tip_deg):
    """Inextensible shear-rigid elastica under a transverse tip force: the closed-form
    quadrature (Bisshopp-Drucker) gives f, y and z for a given tip angle."""
    f, y, z = elastica_tip_force(math.radians(theta_tip_deg))
    tip = solve_normalized(f, 0.0, 0.0)
    assert tip.theta == pytest.approx(math.radians(theta_tip_deg), abs=1e-10)  # [rad]
    assert tip.y == pytest.approx(y, abs=1e-10)  # [-]
    assert 1.0 + tip.x == pytest.approx(z, abs=1e-10)  # [-]


def test_oracle_si_wrapper_matches_normalized():
    """solve_cantilever (SI) is the normalised solve scaled back."""
    w = 0.6e-3
    EI = E_MOD * B_WEB * w**3 / 12.0
    k_s, _, e = beam_numbers(w)
    kGA, EA = EI / (k_s * H_BEAM**2), E_MOD * B_WEB * w
    F_r, F_z, M = 50.0, -20.0, 0.01  # [N], [N], [N m]
    u_r, u_z, th = solve_cantilever(H_BEAM, EI, kGA, EA, F_r, F_z, M)
    tip = solve_normalized(
        F_r * H_BEAM**2 / EI, F_z * H_BEAM**2 / EI, M * H_BEAM / EI, k_s=k_s, e=e
    )
    assert u_r == pytest.approx(tip.y * H_BEAM, rel=1e-12)  # [m]
    assert u_z == pytest.approx(tip.x * H_BEAM, rel=1e-12)  # [m]
    assert th == pytest.approx(tip.theta, rel=1e-12)  # [rad]


# --------------------------------------------------------------------------------------
# 1. BCM numbers (Awtar)
# --------------------------------------------------------------------------------------

AWTAR = {
    "G11": (0, Fraction(12)),
    "G12": (1, Fraction(-6)),
    "G22": (2, Fraction(4)),
    "P11": (3, Fraction(6, 5)),
    "P12": (4, Fraction(-1, 10)),
    "P22": (5, Fraction(2, 15)),
    "Q11": (6, Fraction(-1, 700)),
    "Q12": (7, Fraction(1, 1400)),
    "Q22": (8, Fraction(-11, 6300)),
}


@pytest.mark.parametrize("phi", [0.0, 2.25])  # BCM ignores Phi
@pytest.mark.parametrize("name", list(AWTAR))
def test_bcm_coefficients_are_awtars(name, phi):
    index, value = AWTAR[name]
    c = beam_coefficients(phi, VARIANT_BCM)
    assert c[index] == float(value)  # exact: each entry is one correctly rounded division


@pytest.mark.parametrize("variant", [VARIANT_H, VARIANT_E, VARIANT_BCM])
def test_shortening_matrices_equal_load_matrices(variant):
    """U = P and V = Q (energy consistency, model.md section 3)."""
    c = beam_coefficients(2.25, variant)
    assert c[9:12] == c[3:6] and c[12:15] == c[6:9]


@pytest.mark.parametrize("variant", [VARIANT_H, VARIANT_E])
def test_tbcm_at_zero_shear_is_bcm(variant):
    assert beam_coefficients(0.0, variant) == pytest.approx(
        beam_coefficients(0.0, VARIANT_BCM), abs=1e-15
    )


def test_eb_variant_has_no_load_stiffening_or_shortening():
    c = beam_coefficients(2.0, VARIANT_EB)
    assert c[:3] == (12.0, -6.0, 4.0) and not any(c[3:])


# --------------------------------------------------------------------------------------
# 2. Linear limit: Timoshenko cantilever (p = 0)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("variant", [VARIANT_H, VARIANT_E])
@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
@pytest.mark.parametrize("f, m", [(1e-3, 0.0), (0.0, 1e-3), (1e-3, -2e-3), (-3e-4, 5e-4)])
def test_tbcm_at_p0_is_timoshenko_cantilever(variant, w, f, m):
    """y = f / 3 + m / 2 + k_s f, theta = f / 2 + m: shear never changes theta at p = 0."""
    k_s, _, _ = beam_numbers(w)
    y, th, _, ok = tbcm(f, 0.0, m, w, variant)
    assert ok
    assert y == pytest.approx(f / 3.0 + m / 2.0 + k_s * f, rel=1e-12)  # [-]
    assert th == pytest.approx(f / 2.0 + m, rel=1e-12)  # [rad]


@pytest.mark.parametrize("variant", [VARIANT_H, VARIANT_E, VARIANT_BCM])
def test_pure_axial_load_stretches_by_p_e(variant):
    w = 0.6e-3
    _, _, e = beam_numbers(w)
    for p in (-1.0, 0.5, 3.0):
        y, th, x, ok = tbcm(0.0, p, 0.0, w, variant)
        assert ok and y == 0.0 and th == 0.0
        assert x == pytest.approx(p * e, rel=1e-15)  # [-]


# --------------------------------------------------------------------------------------
# 3. TBCM (variant H) against the Reissner cantilever, robot beams
# --------------------------------------------------------------------------------------

LOAD_DIRECTIONS = {"force": (1.0, 0.0), "m=f": (1.0, 1.0), "moment": (0.0, 1.0)}


def load_for_tip_rotation(direction, theta_deg, k_s, e):
    """Load magnitude L (f = a L, m = b L) at which the oracle's tip rotation is theta_deg."""
    from scipy.optimize import brentq

    a, b = LOAD_DIRECTIONS[direction]
    target = math.radians(theta_deg)
    return brentq(
        lambda L: solve_normalized(a * L, 0.0, b * L, k_s=k_s, e=e).theta - target,
        1e-4,
        3.0,
        xtol=1e-13,
    )


# model.md section 3: "within 1 % up to about 8 deg (pure force), 12 deg (m = f), 20 deg
# (pure moment) per beam, and within 5 % up to about 17 / 27 / 44 deg". The angles are read
# as rounded to the degree: each level is checked at (stated angle - 0.5 deg) and at half of
# it (the errors grow monotonically with the load). Measured crossing angles of
# max(theta error, y error), w = 0.6 / 0.4 mm: force 1 %: 7.51 / 8.00 deg, 5 %: 16.46 /
# 17.63 deg; m = f 1 %: 12.00 / 12.44 deg, 5 %: 26.70 / 27.64 deg; moment (independent of
# w: theta is exact, y = m / 2 against (1 - cos m) / m) 1 %: 19.79 deg, 5 %: 43.73 deg.
# At the literal angles (ANGLE_ROUNDING = 0) the worst errors, w = 0.6 / 0.4 mm, are:
# force 8 deg 1.137 % (theta) / 1.0002 % (y); 17 deg 5.35 % / 4.64 %; m = f 12 deg 0.999 % /
# 0.930 %, 27 deg 5.11 % / 4.77 % (y); moment 20 deg 1.022 %, 44 deg 5.063 % (y).
ANGLE_ROUNDING = 0.5  # [deg] "about 8 deg" read as 8 deg rounded; 0 tests the literal angles
STATED_LEVELS = [
    ("force", 0.01, 8.0),
    ("m=f", 0.01, 12.0),
    ("moment", 0.01, 20.0),
    ("force", 0.05, 17.0),
    ("m=f", 0.05, 27.0),
    ("moment", 0.05, 44.0),
]
XFAIL_LEVELS = {
    ("A_w0.6", "force", 0.05): "measured: at 16.5 deg the tip-rotation error is 5.03 % "
    "(5 % is crossed at 16.46 deg, y error 5 % at 16.92 deg) for w = 0.6 mm",
}


def _level_cases():
    for beam, w in W_BEAMS.items():
        for direction, level, angle in STATED_LEVELS:
            reason = XFAIL_LEVELS.get((beam, direction, level))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            yield pytest.param(
                w,
                direction,
                level,
                angle,
                marks=marks,
                id=f"{beam}-{direction}-{level:.0%}-{angle:g}deg",
            )


@pytest.mark.parametrize("w, direction, level, angle", list(_level_cases()))
def test_tbcm_h_within_stated_error_of_reissner(w, direction, level, angle):
    """Relative error of the tip rotation and of the tip transverse displacement of TBCM-H
    against the extensible, shear-flexible Reissner cantilever (kGA = EI / (k_s h^2),
    EA = E b w) stays within ``level`` up to about ``angle`` of tip rotation (p = 0).

    Also the axial response: |x_TBCM - x_oracle| <= 1.5 % (1 % ranges) or 5 % (5 % ranges) of
    the tip transverse displacement; relative to x itself only for the pure moment (see
    test_shortening_omits_axial_strain_of_rotated_transverse_force for why)."""
    k_s, _, e = beam_numbers(w)
    a, b = LOAD_DIRECTIONS[direction]
    x_tol = 0.015 if level == 0.01 else 0.05  # [fraction of |y|]
    for theta_deg in (0.5 * (angle - ANGLE_ROUNDING), angle - ANGLE_ROUNDING):
        L = load_for_tip_rotation(direction, theta_deg, k_s, e)
        ref = solve_normalized(a * L, 0.0, b * L, k_s=k_s, e=e)
        y, th, x, ok = tbcm(a * L, 0.0, b * L, w)
        assert ok
        assert rel(th, ref.theta) <= level, f"theta at {theta_deg} deg"  # [-]
        assert rel(y, ref.y) <= level, f"y at {theta_deg} deg"  # [-]
        assert abs(x - ref.x) <= x_tol * abs(ref.y), f"x at {theta_deg} deg"  # [-]
        if direction == "moment":
            assert rel(x, ref.x) <= level, f"x at {theta_deg} deg"  # [-]


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
@pytest.mark.parametrize("f, m", [(1e-3, 0.0), (1e-3, 1e-3), (0.0, 1e-3)])
def test_shortening_omits_axial_strain_of_rotated_transverse_force(w, f, m):
    """Model limitation, measured: x = p e - 1/2 xi^T P xi - p xi^T Q xi takes the axial
    strain from the base-frame axial force only, but the section's axial force is
    N = F_z cos(theta) + F_r sin(theta). At p = 0 and small loads the oracle's extra
    elongation is e f int_0^1 theta ds = e f (f / 3 + m / 2), which at the robot beams is
    19 % (w = 0.6) / 11 % (w = 0.4) of x under a pure force and 9 % / 5 % under m = f
    (0 for a pure moment). With EA = inf the oracle agrees with TBCM-H (third check)."""
    k_s, _, e = beam_numbers(w)
    ref = solve_normalized(f, 0.0, m, k_s=k_s, e=e)
    _, _, x, _ = tbcm(f, 0.0, m, w)
    extra = e * f * (f / 3.0 + m / 2.0)
    assert ref.x - x == pytest.approx(extra, rel=2e-3, abs=1e-12)  # [-]
    rigid_axis = solve_normalized(f, 0.0, m, k_s=k_s, e=0.0)
    assert rel(x, rigid_axis.x) <= 1e-4  # [-]


def compliance(p, k_s, e, d=1e-6):
    """2 x 2 tip compliance d(y, theta) / d(f, m) of the oracle at axial load p (by a small
    transverse load d on the straight beam; first-order in d, error O(d^2))."""
    by_f = solve_normalized(d, p, 0.0, k_s=k_s, e=e)
    by_m = solve_normalized(0.0, p, d, k_s=k_s, e=e)
    return np.array([[by_f.y, by_m.y], [by_f.theta, by_m.theta]]) / d


def tbcm_compliance(p, w, variant, d=1e-6):
    ys = [tbcm(d, p, 0.0, w, variant), tbcm(0.0, p, d, w, variant)]
    return np.array([[ys[0][0], ys[1][0]], [ys[0][1], ys[1][1]]]) / d


P_MODERATE = [-1.5, -1.0, -0.5, 0.5, 1.0, 2.0]


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_beam_column_terms_match_reissner(w):
    """Compression softens and tension stiffens the beam like the oracle: every entry of the
    tip compliance of TBCM-H is within 1 % of the axially rigid (EA = inf) Reissner
    cantilever's for -1.5 <= p <= 2 (p = -1.5 is 82 % of the w = 0.6 mm buckling load).
    TBCM's stiffness has no axial compliance (e enters x only), hence EA = inf here.
    Measured worst entry: 0.84 % (w = 0.6, p = -1.5), 0.28 % (w = 0.4, p = -1.5)."""
    k_s, _, _ = beam_numbers(w)
    c0 = compliance(0.0, k_s, 0.0)
    for p in P_MODERATE:
        ref = compliance(p, k_s, 0.0)
        got = tbcm_compliance(p, w, VARIANT_H)
        assert np.all(np.abs(got / ref - 1.0) <= 0.01), p  # [-]
        assert np.all(np.sign(ref - c0) == -np.sign(p))  # compression softens


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_beam_column_error_from_neglected_extension_is_first_order_in_strain(w):
    """Model limitation, measured: against the extensible oracle (EA = E b w) the compliance
    error of TBCM-H is of the order of the axial strain e p (the beam's stretch by e p changes
    its bending length; model.md's P has no e terms). Bound: 3 |e p| for |p| <= 1; measured
    worst 2.2 |e p| (w = 0.6) and 2.4 |e p| (w = 0.4) at p = -1, i.e. 13 % / 6.4 %. At the
    robot's cable loads (tens of N against EI / h^2 = 1210 N / 358 N, |p| <~ 0.05) it is
    below about 0.4 %."""
    k_s, _, e = beam_numbers(w)
    for p in (-1.0, -0.5, 0.5, 1.0):
        ref = compliance(p, k_s, e)
        got = tbcm_compliance(p, w, VARIANT_H)
        assert np.all(np.abs(got / ref - 1.0) <= 3.0 * abs(e * p)), p  # [-]


# --------------------------------------------------------------------------------------
# 4. Variant E against variant H
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_variants_e_and_h_agree_at_p0(w):
    """Same G: y and theta agree for any transverse load at p = 0 (even large ones)."""
    for f, m in [(0.3, 0.0), (0.2, 0.5), (0.0, 0.7)]:
        yh, th_h, _, _ = tbcm(f, 0.0, m, w, VARIANT_H)
        ye, th_e, _, _ = tbcm(f, 0.0, m, w, VARIANT_E)
        assert ye == pytest.approx(yh, rel=1e-14)  # [-]
        assert th_e == pytest.approx(th_h, rel=1e-14)  # [rad]


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_reissner_supports_variant_h_under_axial_load(w):
    """Against the axially rigid Reissner cantilever (the geometrically exact rod whose shear
    force lies in the section plane), H is clearly closer than E: its worst compliance error
    is below a fifth of E's at every moderate p. Measured worst entries, H / E: w = 0.6 mm
    p = -1.5: 0.84 % / 53 %, p = 2: 0.32 % / 11.5 %; w = 0.4 mm p = -1.5: 0.28 % / 6.4 %,
    p = 2: 0.12 % / 2.3 %. (Against the extensible oracle neither is uniformly closer in
    tension, so no claim is made there.)"""
    k_s, _, _ = beam_numbers(w)
    for p in P_MODERATE:
        ref = compliance(p, k_s, 0.0)
        err_h = np.max(np.abs(tbcm_compliance(p, w, VARIANT_H) / ref - 1.0))
        err_e = np.max(np.abs(tbcm_compliance(p, w, VARIANT_E) / ref - 1.0))
        assert err_h < 0.2 * err_e, p


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_shortening_at_p0_supports_variant_h(w):
    """At p = 0 the two variants differ only in x (U = P_E vs P): the axially rigid oracle
    agrees with H to 1e-4 relative at small load; E is off by 1/2 (Phi / (1 + Phi))^2
    (y - theta / 2)^2 = Phi^2 f^2 / 288 under a pure force, measured 13.6 % (w = 0.6) /
    3.7 % (w = 0.4) of x."""
    k_s, _, _ = beam_numbers(w)
    f = 1e-3
    ref = solve_normalized(f, 0.0, 0.0, k_s=k_s, e=0.0)
    _, _, xh, _ = tbcm(f, 0.0, 0.0, w, VARIANT_H)
    _, _, xe, _ = tbcm(f, 0.0, 0.0, w, VARIANT_E)
    assert rel(xh, ref.x) <= 1e-4  # [-]
    assert rel(xe, ref.x) > 0.01  # [-]


# --------------------------------------------------------------------------------------
# 5. Superelastic moment-curvature law
# --------------------------------------------------------------------------------------

W_SE = 0.6e-3  # [m]
EPS_S = 0.01  # onset strain [-]
KAPPA_S = 2.0 * EPS_S / W_SE  # onset curvature [1/m]
EI_SE = E_MOD * B_WEB * W_SE**3 / 12.0  # [N m^2]
E_M_VALUES = {"Em_0.08GPa": 0.08e9, "Em_0.08E": 0.08 * E_MOD}  # the two readings of Table 1


def m_of_k(kappa, E_m, eps_s=EPS_S, model=SUPERELASTIC, E=E_MOD):
    return moment_from_curvature(kappa, E, E_m, eps_s, B_WEB, W_SE, model)


def k_of_m(moment, E_m, eps_s=EPS_S, model=SUPERELASTIC, E=E_MOD):
    return curvature_from_moment(moment, E, E_m, eps_s, B_WEB, W_SE, model)


def moment_by_quadrature(kappa, E_m, eps_s=EPS_S):
    """int sigma(kappa y) y b dy over the section, sigma the bilinear law (independent of
    the closed form in ccrobot.beams.material)."""
    from scipy.integrate import quad

    def sigma(eps):
        if abs(eps) <= eps_s:
            return E_MOD * eps
        return math.copysign(E_MOD * eps_s + E_m * (abs(eps) - eps_s), eps)

    y_s = eps_s / abs(kappa)  # fibre where the onset is reached [m]
    points = [y_s] if y_s < W_SE / 2.0 else None
    half = quad(
        lambda y: sigma(kappa * y) * y * B_WEB,
        0.0,
        W_SE / 2.0,
        points=points,
        epsabs=0.0,
        epsrel=1e-13,
    )[0]
    return 2.0 * half


@pytest.mark.parametrize("E_m", list(E_M_VALUES.values()), ids=list(E_M_VALUES))
@pytest.mark.parametrize("ratio", [0.3, 0.999, 1.001, 1.5, 3.0, 20.0, 100.0])
def test_moment_matches_section_quadrature(E_m, ratio):
    kappa = ratio * KAPPA_S
    expected = moment_by_quadrature(kappa, E_m)
    assert m_of_k(kappa, E_m) == pytest.approx(expected, rel=1e-11)  # [N m]
    assert m_of_k(-kappa, E_m) == pytest.approx(-expected, rel=1e-11)  # odd


@pytest.mark.parametrize("E_m", list(E_M_VALUES.values()), ids=list(E_M_VALUES))
def test_moment_and_slope_are_continuous_at_onset(E_m):
    """M and dM/dkappa (one-sided differences) are continuous at kappa_s = 2 eps_s / w."""
    d = 1e-7 * KAPPA_S
    m_s = m_of_k(KAPPA_S, E_m)
    assert m_s == pytest.approx(EI_SE * KAPPA_S, rel=1e-14)  # [N m]
    assert m_of_k(KAPPA_S * (1.0 + 1e-12), E_m) == pytest.approx(m_s, rel=1e-11)  # [N m]
    left = (m_s - m_of_k(KAPPA_S - d, E_m)) / d
    right = (m_of_k(KAPPA_S + d, E_m) - m_s) / d
    assert left == pytest.approx(EI_SE, rel=1e-6)  # [N m^2]
    assert right == pytest.approx(EI_SE, rel=1e-6)  # [N m^2], jump would be O(1)


@pytest.mark.parametrize("E_m", list(E_M_VALUES.values()), ids=list(E_M_VALUES))
def test_inverse_round_trip(E_m):
    for ratio in np.geomspace(1e-3, 200.0, 41):
        for kappa in (ratio * KAPPA_S, -ratio * KAPPA_S):
            moment = m_of_k(kappa, E_m)
            assert k_of_m(moment, E_m) == pytest.approx(kappa, rel=1e-12)  # [1/m]
            assert secant_stiffness(moment, E_MOD, E_m, EPS_S, B_WEB, W_SE, SUPERELASTIC) == (
                pytest.approx(moment / kappa, rel=1e-12)  # [N m^2]
            )


def test_linear_limits():
    """E_m = E, a huge onset strain, or the LINEAR model all give M = E I kappa."""
    for kappa in (0.5 * KAPPA_S, 5.0 * KAPPA_S, 50.0 * KAPPA_S):
        assert m_of_k(kappa, E_MOD) == pytest.approx(EI_SE * kappa, rel=1e-12)
        assert m_of_k(kappa, 3.764e9, eps_s=10.0) == pytest.approx(EI_SE * kappa, rel=1e-15)
        assert m_of_k(kappa, 3.764e9, model=LINEAR) == pytest.approx(EI_SE * kappa, rel=1e-15)
        moment = EI_SE * kappa
        assert k_of_m(moment, E_MOD) == pytest.approx(kappa, rel=1e-12)  # [1/m]
        assert k_of_m(moment, 3.764e9, model=LINEAR) == pytest.approx(kappa, rel=1e-15)
    assert secant_stiffness(0.0, E_MOD, 3.764e9, EPS_S, B_WEB, W_SE, SUPERELASTIC) == EI_SE


def test_law_is_strictly_increasing():
    """kappa1 < kappa2 => M(kappa1) < M(kappa2), and the inverse is increasing too (200
    hypothesis examples; hypothesis is imported in the test, not when the file is collected:
    every xdist worker collects every file)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=200, deadline=None)
    @given(
        # subnormal curvatures are left out: their moments underflow to 0 in float64
        # (hypothesis found a = 0, b = 5e-324, where M = EI kappa rounds to 0.0 on both sides)
        a=st.floats(-200.0, 200.0, allow_nan=False, allow_subnormal=False),
        b=st.floats(-200.0, 200.0, allow_nan=False, allow_subnormal=False),
        r=st.floats(1e-3, 0.9),
    )
    def law_is_strictly_increasing(a, b, r):
        if a == b:
            return
        k1, k2 = sorted((a * KAPPA_S, b * KAPPA_S))
        E_m = r * E_MOD
        m1, m2 = m_of_k(k1, E_m), m_of_k(k2, E_m)
        assert m1 < m2
        assert k_of_m(m1, E_m) <= k_of_m(m2, E_m)

    law_is_strictly_increasing()


@pytest.mark.parametrize("E_m", list(E_M_VALUES.values()), ids=list(E_M_VALUES))
@pytest.mark.parametrize("moment_ratio", [0.8, 1.2, 1.45])
def test_superelastic_pure_moment_arc(E_m, moment_ratio):
    """Pure tip moment beyond onset: the oracle with the nonlinear law bends the beam into an
    arc of curvature curvature_from_moment(M): theta = h kappa, y = (1 - cos theta) / kappa."""
    w = W_SE
    EI = EI_SE
    k_s, _, _ = beam_numbers(w)
    M = moment_ratio * EI * KAPPA_S  # [N m] (saturates at 1.5 EI kappa_s as E_m -> 0)
    kappa = k_of_m(M, E_m)
    u_r, u_z, th = solve_cantilever(
        H_BEAM,
        EI,
        EI / (k_s * H_BEAM**2),
        E_MOD * B_WEB * w,
        0.0,
        0.0,
        M,
        curvature_from_moment=lambda mi: k_of_m(mi, E_m),
    )
    assert th == pytest.approx(H_BEAM * kappa, rel=1e-10)  # [rad]
    assert u_r == pytest.approx((1.0 - math.cos(th)) / kappa, rel=1e-10)  # [m]
    assert H_BEAM + u_z == pytest.approx(math.sin(th) / kappa, rel=1e-10)  # [m]


# --------------------------------------------------------------------------------------
# 6. Buckling: ok = False beyond the first buckling load
# --------------------------------------------------------------------------------------
#
# A beam solved under given tip loads (f, p, m) has a free tip: the model implies the
# clamped-free column. The stiffness loses positive definiteness where det(K(p)) = 0,
# K = G + p P + p^2 Q (K11 = 0, the clamped-guided column, comes later). Exact values
# (linearised Reissner about the straight compressed state, derived here): with
# theta'' = m_int' and x' = (1 + eps) theta + gamma,
#   theta'' + |p| (1 + k_s |p| - e |p|) theta = 0,  theta(0) = 0,  theta'(1) = 0,
# so the clamped-free load solves |p| (1 + (k_s - e) |p|) = pi^2 / 4 (Haringx when e = 0,
# Euler pi^2 / 4 when k_s = e = 0); Engesser's is |p| = (pi^2 / 4) / (1 + k_s pi^2 / 4).
# Clamped-guided: pi^2 instead of pi^2 / 4. Measured (w = 0.6 / 0.4 mm):
#   BCM det zero    -2.46847            exact Euler    -2.46740  (+0.04 %)
#   H   det zero    -1.84088 / -2.10447  Haringx       -1.83593 / -2.10015 (+0.27 / +0.21 %)
#   E   det zero    -1.71346 / -2.06022  Engesser      -1.68739 / -2.04687 (+1.5 / +0.65 %)
#   H   K11 zero    -5.09205 / -6.47776  Haringx guided -5.0644 / -6.4286 (+0.55 / +0.77 %)
#   full Reissner (e included): -1.97530 / -2.19687; TBCM-H buckles 6.8 % / 4.2 % early
#   because its stiffness ignores the axial strain (a strain of 12 % / 6 %: far outside
#   the elastic range of these beams; the robot's cable loads give |p| <~ 0.05).


def det_zero(c):
    """First p < 0 where det(G + p P + p^2 Q) vanishes, found by a scan and brentq."""
    from scipy.optimize import brentq

    def det(p):
        k11 = c[0] + p * c[3] + p * p * c[6]
        k12 = c[1] + p * c[4] + p * p * c[7]
        k22 = c[2] + p * c[5] + p * p * c[8]
        return k11 * k22 - k12 * k12

    ps = np.arange(0.0, -12.0, -0.01)
    i = int(np.argmax([det(p) <= 0.0 for p in ps]))
    return brentq(det, ps[i - 1], ps[i], xtol=1e-14)


def haringx_free(k_s, e=0.0):
    """|p| of the clamped-free column: |p| (1 + (k_s - e) |p|) = pi^2 / 4."""
    c = k_s - e
    return math.pi**2 / 4.0 if c == 0.0 else (math.sqrt(1.0 + c * math.pi**2) - 1.0) / (2.0 * c)


BUCKLING_CASES = [
    pytest.param(VARIANT_BCM, lambda k_s: math.pi**2 / 4.0, 1e-3, id="BCM-euler"),
    pytest.param(VARIANT_H, haringx_free, 5e-3, id="H-haringx"),
    pytest.param(
        VARIANT_E,
        lambda k_s: (math.pi**2 / 4.0) / (1.0 + k_s * math.pi**2 / 4.0),
        2e-2,
        id="E-engesser",
    ),
]


@pytest.mark.parametrize("variant, exact, tol", BUCKLING_CASES)
@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_ok_false_beyond_clamped_free_buckling_load(w, variant, exact, tol):
    k_s, phi, e = beam_numbers(w)
    p_det = det_zero(beam_coefficients(phi, variant))
    p_exact = -exact(k_s)
    assert p_det == pytest.approx(p_exact, rel=tol)  # [-]
    assert tbcm(0.0, 0.99 * p_det, 0.0, w, variant)[3]
    for p in (1.01 * p_det, 1.01 * min(p_det, p_exact), 2.0 * p_det):
        y, th, x, ok = tbcm(1e-3, p, 1e-3, w, variant)
        assert not ok and (y, th, x) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_oracle_confirms_clamped_free_buckling_load(w):
    """The oracle's tip compliance diverges and changes sign across the exact load: Haringx
    for EA = inf, |p| (1 + (k_s - e) |p|) = pi^2 / 4 with EA = E b w."""
    k_s, _, e = beam_numbers(w)
    for ee in (0.0, e):
        p_c = -haringx_free(k_s, ee)
        inside = compliance(0.995 * p_c, k_s, ee, d=1e-8)[0, 0]
        outside = compliance(1.005 * p_c, k_s, ee, d=1e-8)[0, 0]
        assert inside > 50.0 and outside < -50.0  # [-]: ~ 1 / (1 - p / p_c) amplification


@pytest.mark.parametrize("w", list(W_BEAMS.values()), ids=list(W_BEAMS))
def test_k11_zero_is_clamped_guided_load(w):
    """K11 = 0 (tip rotation held, the clamped-guided column) lies near the exact load
    |p| (1 + k_s |p|) = pi^2 of the axially rigid column, well beyond the det zero."""
    from scipy.optimize import brentq

    k_s, phi, _ = beam_numbers(w)
    c = beam_coefficients(phi, VARIANT_H)
    p_k11 = brentq(lambda p: c[0] + p * c[3] + p * p * c[6], -3.0, -12.0)
    guided = (math.sqrt(1.0 + 4.0 * k_s * math.pi**2) - 1.0) / (2.0 * k_s)
    assert p_k11 == pytest.approx(-guided, rel=1e-2)  # [-]
    assert p_k11 < det_zero(c)
    c_bcm = beam_coefficients(0.0, VARIANT_BCM)
    p_bcm = brentq(lambda p: c_bcm[0] + p * c_bcm[3] + p * p * c_bcm[6], -3.0, -12.0)
    assert p_bcm == pytest.approx(-(math.pi**2), rel=2e-3)  # [-], measured -9.8837
