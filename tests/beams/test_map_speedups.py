"""Evidence that the cheaper iteration map (issue 9, part 6) computes what the old one did.

Three savings, each against the formula it replaces:

1. the deflection angle by the half-angle rational atan (``ccrobot.cables.spans.
   angle_from_sin_cos``) against ``math.atan2`` on the same inputs, over the whole range
   0 .. pi, down to 1e-300 rad, and on near-parallel unit vectors (where a 1 - cos form would
   lose every digit);
2. cos / sin of the beam angles hoisted out of the frame chain: bit-identical to the inline
   ``math.cos`` / ``math.sin``, and the frames equal to the per-beam loop reference;
3. the material law's Newton iteration warm-started from a previous curvature: the same root
   as the cold start, from any guess.

And the whole map against the loop reference's map (``ccrobot.statics.loop.iteration_map``,
which keeps atan2, inline sines and the cold Newton) at equilibrium states of the presets'
working range, with the warm start both cold and hot.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import ccrobot
from ccrobot.beams.material import (
    SUPERELASTIC,
    curvature_from_moment,
    moment_from_curvature,
    secant_stiffness,
    secant_stiffness_and_curvature,
)
from ccrobot.bench.speed import workspace_tensions
from ccrobot.cables.spans import HALF_ANGLE_TAN_MAX, angle_from_sin_cos
from ccrobot.kinematics import beam_angle_cos_sin, ring_frames_from_state
from ccrobot.statics import _entry, _kernel, _layout, loop
from ccrobot.statics.model import model_arrays_from_robot

ULP1 = 2.220446049250313e-16  # spacing of doubles at 1.0

# -------------------------------------------------------------------------------------
# 1. the half-angle rational atan
# -------------------------------------------------------------------------------------

ANGLES = np.concatenate([np.linspace(0.0, math.pi, 100_001),
                         np.geomspace(1e-300, 1e-1, 10_001),
                         math.pi - np.geomspace(1e-12, 1e-1, 1_001)])


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_rational_atan_equals_atan2_over_0_to_pi(compiled):
    """Exhaustive sweep of sin / cos pairs: |err| <= 1 ulp of 1 (2.2e-16 rad) absolute and
    3e-16 relative (measured 2.22e-16 and 2.73e-16), down to 1e-300 rad."""
    fn = angle_from_sin_cos if compiled else angle_from_sin_cos.py_func
    worst_abs = 0.0
    worst_rel = 0.0
    for t in ANGLES:
        s, c = math.sin(t), math.cos(t)
        a, b = fn(s, c), math.atan2(s, c)
        worst_abs = max(worst_abs, abs(a - b))
        if b > 0.0:
            worst_rel = max(worst_rel, abs(a - b) / b)
    assert worst_abs <= ULP1  # [rad]
    assert worst_rel <= 3e-16  # [-]


def test_rational_atan_keeps_relative_accuracy_for_near_parallel_spans():
    """Near-parallel unit vectors as the kernel sees them (|v x d|, v . d), angles 1e-12 to
    1.26 rad: within 5e-16 absolute and relative of atan2 on the same inputs (measured
    4.4e-16, 2 ulp: the inputs' own rounding, s^2 + c^2 != 1). A form with 1 - cos (or
    acos) fails this by orders of magnitude below 1e-4 rad."""
    rng = np.random.default_rng(0)
    worst_abs = 0.0
    worst_rel = 0.0
    for _ in range(50_000):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        d = v + 10.0 ** rng.uniform(-12.0, 0.1) * rng.normal(size=3)
        d /= np.linalg.norm(d)
        cr = np.cross(v, d)
        s, c = math.sqrt(float(cr @ cr)), float(v @ d)
        a, b = angle_from_sin_cos(s, c), math.atan2(s, c)
        worst_abs = max(worst_abs, abs(a - b))
        worst_rel = max(worst_rel, abs(a - b) / b)
    assert worst_abs <= 5e-16  # [rad]
    assert worst_rel <= 5e-16  # [-]


def test_rational_atan_edges():
    """Zero, the branch point, beyond it (atan2), antiparallel, and NaN propagation."""
    assert angle_from_sin_cos(0.0, 1.0) == 0.0
    edge = 2.0 * math.atan(HALF_ANGLE_TAN_MAX)  # 1.167 rad
    for t in (np.nextafter(edge, 0.0), edge, np.nextafter(edge, 4.0), 2.0, 3.0):
        assert abs(angle_from_sin_cos(math.sin(t), math.cos(t)) - t) <= 2 * ULP1 * 2  # [rad]
    assert angle_from_sin_cos(0.0, -1.0) == math.pi
    assert math.isnan(angle_from_sin_cos(math.nan, 1.0))
    assert math.isnan(angle_from_sin_cos(0.1, math.nan))


def test_working_range_deflections_take_the_rational_branch():
    """Every node deflection of ``dual`` over its large-deflection range (segment A pairs up
    to 9.5 N) is below the branch point 1.167 rad, so atan2 is never called there."""
    robot = ccrobot.load_robot("dual")
    res = ccrobot.solve(robot, workspace_tensions(200, 3, limits=(9.5, 5.0)))
    assert res.converged.all()
    worst = 0.0
    for b in range(res.cable_points.shape[0]):
        for a in range(res.cable_points.shape[1]):
            p = res.cable_points[b, a]
            p = p[~np.isnan(p[:, 0])]
            u = np.diff(p, axis=0)
            u /= np.linalg.norm(u, axis=1)[:, None]
            u = np.vstack([[0.0, 0.0, 1.0], u])
            cosines = np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0)
            worst = max(worst, float(np.arccos(cosines).max()))
    assert 0.05 < worst < 2.0 * math.atan(HALF_ANGLE_TAN_MAX)  # [rad]


# -------------------------------------------------------------------------------------
# 2. the hoisted beam-angle sines
# -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dual_model():
    return model_arrays_from_robot(ccrobot.load_robot("dual"))


def test_hoisted_sines_are_bit_identical(dual_model):
    beam = np.ascontiguousarray(dual_model.beam)
    cs = np.empty((beam.shape[0], 2))
    beam_angle_cos_sin(beam, cs)
    for i in range(beam.shape[0]):
        assert cs[i, 0] == math.cos(beam[i, 0])
        assert cs[i, 1] == math.sin(beam[i, 0])


def test_frames_with_hoisted_sines_equal_the_loop_reference(dual_model):
    """Ring frames of the compiled chain against the 4x4 products of the loop reference at
    a deflected state: 1e-15 (rotation) and 3e-17 m (positions: 1e-15 of the 0.03 m tip;
    measured 1.0e-17, rounding accumulated over 24 products in another order)."""
    m = dual_model
    n = m.n_beams
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(-2e-5, 2e-5, n), m.beam[:, 1] * (1 + 1e-3 *
                         rng.uniform(-1, 1, n)), rng.uniform(-0.2, 0.2, n)])
    beam = np.ascontiguousarray(m.beam)
    cs = np.empty((n, 2))
    beam_angle_cos_sin(beam, cs)
    R_ring, p_ring = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
    R_b, p_b, R_B = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    P_tip = np.empty((n, 3))
    cs_theta = np.empty((n, 2))
    ring_frames_from_state(x, beam, np.ascontiguousarray(m.ring_pre), cs, R_ring, p_ring, R_b,
                           p_b, R_B, P_tip, cs_theta)
    # cos and sin of theta as the outputs reuse them: libm's, bit for bit
    np.testing.assert_array_equal(cs_theta, [(math.cos(t), math.sin(t)) for t in x[:, 2]])
    T_ring, _, P_ref = loop.ring_frames(m, x)
    for k in range(n + 1):
        np.testing.assert_allclose(R_ring[k], T_ring[k][:3, :3], rtol=0, atol=1e-15)  # [-]
        np.testing.assert_allclose(p_ring[k], T_ring[k][:3, 3], rtol=0, atol=3e-17)  # [m]
    np.testing.assert_allclose(P_tip, np.array(P_ref), rtol=0, atol=3e-17)  # [m]


# -------------------------------------------------------------------------------------
# 3. the warm-started material Newton
# -------------------------------------------------------------------------------------

E_MOD, E_M, EPS_S = 47.05e9, 3.764e9, 0.01  # [Pa], [Pa], [-]
B_WEB, W_SE = 0.7e-3, 0.6e-3  # [m]
M_S = E_MOD * B_WEB * W_SE**3 / 12.0 * 2.0 * EPS_S / W_SE  # onset moment [N m]
GUESS_FACTORS = [1e-3, 0.5, 0.9, 1.0 - 1e-9, 1.0, 1.0 + 1e-9, 1.1, 2.0, 10.0, 1e3]


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python"])
def test_warm_started_inverse_law_reaches_the_same_root(compiled):
    """From any guess (far left, far right, at the root, of either sign, 0, NaN, inf) the
    inverse law returns the cold start's curvature to 1.5e-15 relative (measured 6e-16
    compiled, 1.0e-15 in Python: the root's own conditioning, secant over tangent stiffness
    up to E / E_m = 12.5, times the rounding of M), and every result reproduces the moment
    to 1e-15 relative, as the cold one does."""
    fn = curvature_from_moment if compiled else curvature_from_moment.py_func
    args = (E_MOD, E_M, EPS_S, B_WEB, W_SE, SUPERELASTIC)
    worst = 0.0
    for ratio in np.geomspace(1.0001, 100.0, 300):
        for sign in (1.0, -1.0):
            moment = sign * ratio * M_S
            cold = fn(moment, *args)
            assert moment_from_curvature(cold, *args) == pytest.approx(moment, rel=1e-15)
            guesses = [g * cold for g in GUESS_FACTORS] + [-2.0 * cold, 0.0, math.nan,
                                                            math.inf]
            for g in guesses:
                warm = fn(moment, *args, g)
                assert math.isfinite(warm)
                assert moment_from_curvature(warm, *args) == pytest.approx(moment, rel=1e-15)
                worst = max(worst, abs(warm - cold) / abs(cold))
    assert worst <= 1.5e-15  # [-]


def test_secant_stiffness_and_curvature_agree_with_secant_stiffness():
    args = (E_MOD, E_M, EPS_S, B_WEB, W_SE, SUPERELASTIC)
    for moment in (0.0, 0.5 * M_S, -3.0 * M_S, 20.0 * M_S):
        EI, kappa = secant_stiffness_and_curvature(moment, *args)
        assert EI == secant_stiffness(moment, *args)
        # compiled separately, the two may round differently (2 ulp measured)
        assert kappa == pytest.approx(curvature_from_moment(moment, *args), rel=1e-15)


# -------------------------------------------------------------------------------------
# 4. the whole map against the loop reference's map
# -------------------------------------------------------------------------------------


@njit(cache=False)
def _kernel_maps(fin, fmodel, imodel, x, n_maps):
    """g(x) after ``n_maps`` evaluations at the same state (the material law warm after the
    first); the loads and state of batch element 0. The batch size, the element and the
    variant are int64 as in the solve path (``np.int64``, not the literals 1 and 0, which
    numba would compile the map for anew, specialised on them): the map called is the
    solver's own compiled map, loaded from the cache where the solve path compiled it."""
    one, zero = np.int64(1), np.int64(0)
    model = _entry.model_views(fmodel, imodel)
    loads, _ = _entry._element_inputs(fin, imodel, one, zero,
                                      np.empty(imodel[_layout.H_NEXT], dtype=np.int64))
    work = _kernel._work_arrays(model.beam.shape[0], model.node_ring.shape[0],
                                model.node_ring.shape[1], loads.ext_ring.shape[0], model.beam,
                                zero)
    for _ in range(n_maps):
        _kernel._iteration_map(x, loads, model, zero, work)
    return work.gx.copy()


@pytest.mark.parametrize("name", ["dual", "dual-linear"])
@pytest.mark.parametrize("n_maps", [1, 2], ids=["cold", "warm"])
def test_map_equals_loop_reference_map(name, n_maps):
    """g(x) of the compiled map (rational atan, hoisted sines, warm Newton) against the loop
    reference's map at 20 equilibria of the working range: within 5e-15 in theta [rad] and
    in r / h, z / h [-] (rounding of a different operation order, amplified by the
    superelastic law's conditioning). Measured 3.87e-15 on dual, 1.9e-17 on dual-linear;
    the map before these savings measured 3.90e-15 and 1.9e-17 in the same test."""
    robot = ccrobot.load_robot(name)
    solver = ccrobot.Solver(robot)
    model = model_arrays_from_robot(robot)
    h = model.beam[:, 1]
    worst = 0.0
    for t in workspace_tensions(20, 4):
        x = solver.solve(t).state
        _, _, fin = solver._inputs(t, None, None, False, None)
        g = _kernel_maps(fin, solver._fmodel, solver._imodel, x, n_maps)
        z = np.zeros((0, 3))
        ext = (np.zeros(0, dtype=np.int64), z, z, np.zeros(0))
        g_ref, _, _ = loop.iteration_map(model, x, t, (False, None), ext, 0)
        worst = max(worst, np.abs(g[:, 2] - g_ref[:, 2]).max(),
                    (np.abs(g[:, :2] - g_ref[:, :2]) / h[:, None]).max())
    assert worst <= 5e-15
