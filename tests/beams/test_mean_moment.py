"""The mean bending moment (``ccrobot.beams.mean_bending_moment``) against an independent
reference: one superelastic notch beam under a combined tip moment, compression and shear,
integrated as a planar Reissner rod (bending by the section's M(kappa), linear shear and
extension) and shot on its base moment with scipy, against the fast beam (TBCM-H with the
secant stiffness at the mean moment, iterated to its fixed point as the solver does).

The loads are those of beam 1 of ``single`` at C1 = 9.5 N (the top of the documented range,
deep on the superelastic plateau): M = 12.3 mN m, F_z = -8.87 N, F_r = -1.85 N.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.beams import (
    SUPERELASTIC,
    VARIANT_H,
    beam_response,
    curvature_from_moment,
    mean_bending_moment,
    secant_stiffness,
    shear_parameter,
)

MM = 1e-3
E, NU, E_M, EPS_S = 47.05e9, 0.30, 0.08 * 47.05e9, 0.010  # the superelastic presets' law
B, W, H = 0.226 * MM, 0.6 * MM, (0.7 + 2 * 0.21) * MM  # segment A: depth, thickness, h + 2 dL
LAW = (E, E_M, EPS_S, B, W, SUPERELASTIC)
EI0 = E * B * W**3 / 12
EA = E * B * W
KGA = 10 * (1 + NU) / (12 + 11 * NU) * E / (2 * (1 + NU)) * B * W  # Cowper's shear coefficient
_kappa = curvature_from_moment.py_func


def elastica_tip(Fr, Fz, M):
    """Tip (r, z, theta) [m, m, rad] of the clamped beam under the dead tip force (Fr, Fz) [N]
    and tip moment M [N m] (bending frame), by shooting on the base moment."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def rhs(_s, y):
        r, z, th, m = y
        n_ax = Fr * math.sin(th) + Fz * math.cos(th)  # along the section's tangent
        n_sh = Fr * math.cos(th) - Fz * math.sin(th)  # across it
        eps, gam = n_ax / EA, n_sh / KGA
        dr = (1 + eps) * math.sin(th) + gam * math.cos(th)
        dz = (1 + eps) * math.cos(th) - gam * math.sin(th)
        return [dr, dz, _kappa(m, *LAW), -dz * Fr + dr * Fz]  # m(s) = M + (P_tip - P(s)) x F

    def end(m0):
        sol = solve_ivp(rhs, (0.0, H), [0.0, 0.0, 0.0, m0], rtol=1e-11, atol=1e-14, method="DOP853")
        return sol.y[:, -1]

    m0 = brentq(
        lambda m0: end(m0)[3] - M, M - 0.5 * abs(M) - 1e-6, M + 0.5 * abs(M) + 1e-6, xtol=1e-15
    )
    return end(m0)[:3]


def fast_tip(Fr, Fz, M, mean=mean_bending_moment.py_func):
    """The fast beam's fixed point: secant stiffness at ``mean`` of the loads and the state."""
    phi = 12 * shear_parameter(W, H, NU)
    state = np.array([0.0, H, 0.0])
    for _ in range(200):
        EI = secant_stiffness.py_func(mean(Fr, Fz, M, *state), *LAW)
        y, th, xa, ok = beam_response.py_func(
            Fr * H * H / EI,
            Fz * H * H / EI,
            M * H / EI,
            W * W / (12 * H * H) * EI / EI0,
            phi,
            VARIANT_H,
        )
        assert ok
        new = np.array([y * H, H * (1 + xa), th])
        if np.max(np.abs(new - state)) < 1e-15:
            break
        state = new
    return new


BEAM1 = (-1.85, -8.87, 12.3e-3)  # (F_r [N], F_z [N], M [N m]) of single's beam 1, C1 = 9.5 N


def test_pure_moment_is_exact():
    """A pure moment bends the beam into an arc of the law's curvature: theta = kappa(M) h."""
    for M in (2e-3, 8e-3, 12.3e-3):
        th = fast_tip(0.0, 0.0, M)[2]
        assert th == pytest.approx(_kappa(M, *LAW) * H, rel=1e-9)
        assert elastica_tip(0.0, 0.0, M)[2] == pytest.approx(_kappa(M, *LAW) * H, rel=1e-9)


@pytest.mark.parametrize(
    ("loads", "tol_pct"),
    [
        (BEAM1, 1.0),  # beam 1 at the top of the range (13.9 deg): measured 0.27 %
        ((0.0, -8.87, 12.3e-3), 1.0),  # moment and compression (19.8 deg): measured 0.40 %
        ((-1.85, 0.0, 12.3e-3), 1.0),  # moment and shear (10.9 deg): measured 0.72 %
        ((0.0, -6.0, 8.0e-3), 1.0),  # mid-range, near the onset (3.1 deg): measured 0.04 %
        ((0.0, 4.0, 12.3e-3), 1.0),  # moment and tension (13.5 deg): measured 0.15 %
    ],
)
def test_tip_against_the_superelastic_elastica(loads, tol_pct):
    """Tip rotation of the fast beam within 1 % of the rod's (measured 0.04-0.72 %), tip
    position within 10 um (measured 0.1-7.2 um; the beam is 1.12 mm long)."""
    ref = elastica_tip(*loads)
    tip = fast_tip(*loads)
    assert abs(tip[2] / ref[2] - 1) * 100 < tol_pct  # [%]
    assert np.hypot(*(tip[:2] - ref[:2])) < 10e-6  # [m]


def test_the_compressions_arm_is_needed():
    """Without the compression's moment over the beam's lateral offset (the mean moment taken
    as M + F_r z / 2, i.e. the arm r - r_mean = 0), beam 1 rotates 17.8 % too little; with
    the chord's arm r / 2 (the end moments' average), 4.9 %; with the deflected centreline's
    r / 2 + z theta / 12, 0.27 % too much."""
    th_ref = elastica_tip(*BEAM1)[2]

    def err(mean):
        return abs(fast_tip(*BEAM1, mean=mean)[2] / th_ref - 1) * 100  # [%]

    no_arm = err(lambda Fr, Fz, M, r, z, th: M + 0.5 * z * Fr)
    chord = err(lambda Fr, Fz, M, r, z, th: M + 0.5 * z * Fr - 0.5 * r * Fz)
    ours = err(mean_bending_moment.py_func)
    assert ours < 0.5 < 4.0 < chord < no_arm  # [%]
