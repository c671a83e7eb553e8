"""Evidence for the cable-span kernel (ccrobot.cables.cable_spans) on its own, on cable paths
whose deflection angles are known.

References: the deflection at a node is the angle between the incoming and the outgoing span,
atan2(|v x d|, v . d) (paper Eq. delta in its atan2 form, accurate near zero), the base entry
counted with the cable arriving along +z; the capstan law T_j = T0 exp(-/+ mu S_j) (model.md
section 2). The kernel's docstring claims full relative accuracy for near-parallel spans: the
paths below bend by 1e-8 .. 1e-2 rad per node, where acos(v . d) would lose half the digits.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.cables import cable_spans
from ccrobot.cables.spans import HALF_ANGLE_TAN_MAX, angle_from_sin_cos

MU = 0.23  # Table 1


def planar_path(bends, entry=0.0, span=0.7e-3, start=(1.3e-3, 0.0, 0.0)):
    """Node positions (n, 3) [m] of a cable in the x-z plane: span j points at angle
    entry + sum(bends[:j]) from +z, each ``span`` long."""
    phi = entry + np.concatenate([[0.0], np.cumsum(bends)])
    P = [np.asarray(start, dtype=float)]
    for p in phi:
        P.append(P[-1] + span * np.array([math.sin(p), 0.0, math.cos(p)]))
    return np.array(P)


def run_spans(P, T0=5.0, unloading=False, mu=MU):
    """cable_spans on one cable whose node j sits at P[j] in ring j (identity rotations):
    (S_span, T_span, L_span, u_span) of its spans."""
    n = P.shape[0]
    R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    node_ring = np.arange(n, dtype=np.int64)[None, :]
    node_local = np.zeros((1, n, 3))
    n_nodes = np.array([n], dtype=np.int64)
    P_node = np.empty((1, n, 3))
    u_span = np.empty((1, n - 1, 3))
    L_span = np.empty((1, n - 1))
    T_span = np.empty((1, n - 1))
    S_span = np.empty((1, n - 1))
    cable_spans(
        R,
        P.copy(),
        node_ring,
        node_local,
        n_nodes,
        np.array([T0]),
        unloading,
        mu,
        P_node,
        u_span,
        L_span,
        T_span,
        S_span,
        True,
    )
    np.testing.assert_array_equal(P_node[0], P)  # nodes at their ring origins
    return S_span[0], T_span[0], L_span[0], u_span[0]


def exact_deflections(P):
    """Reference: the angle at every node between incoming and outgoing span (incoming +z at
    the base entry), by numpy's atan2 of |v x d| and v . d, summed proximal to distal."""
    d = np.diff(P, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    v = np.vstack([[0.0, 0.0, 1.0], d[:-1]])
    ang = np.arctan2(np.linalg.norm(np.cross(v, d), axis=1), np.sum(v * d, axis=1))
    return np.cumsum(ang)


@pytest.mark.parametrize("bend", [1e-8, 1e-6, 1e-4, 1e-2])
def test_near_parallel_spans_keep_full_relative_accuracy(bend):
    """Ten nodes each bending the cable by ``bend``: S_j equals the exact sum (entry 0) to
    1e-9 relative. The reference itself carries the rounding of the node positions, about
    1e-16 m on 0.7 mm spans, i.e. ~2e-13 rad per node absolute; acos(v . d) would err by
    ~1e-16 / bend rad per node (1e-8 relative at bend 1e-4, 1 at bend 1e-8)."""
    P = planar_path(np.full(10, bend))
    S, _, _, _ = run_spans(P)
    ref = exact_deflections(P)
    err = np.abs(S - ref)
    assert np.all(err <= 1e-9 * ref + 2e-13 * np.arange(1, S.size + 1))  # [rad]
    # and against the geometry as constructed: S_j = j * bend, to the rounding of the nodes
    np.testing.assert_allclose(S, bend * np.arange(S.size), rtol=0, atol=2e-12)  # [rad]


def test_a_straight_cable_has_zero_deflection_and_keeps_its_tension():
    """Along +z everywhere: S_j = 0 exactly, every span carries T0 (no spurious friction)."""
    P = planar_path(np.zeros(12))
    S, T, L, u = run_spans(P)
    np.testing.assert_array_equal(S, 0.0)
    np.testing.assert_array_equal(T, 5.0)
    np.testing.assert_allclose(L, 0.7e-3, rtol=1e-12)  # [m]
    np.testing.assert_allclose(u, np.tile([0.0, 0.0, 1.0], (u.shape[0], 1)), atol=1e-15)


@pytest.mark.parametrize("entry", [0.3, -0.05, 1e-7])
def test_the_base_entry_deflection_is_counted(entry):
    """The cable arrives along +z: a first span at ``entry`` from +z deflects it by |entry|
    at the base entry, before any node of the robot (S_0 = |entry|)."""
    P = planar_path(np.array([0.02, 0.03]), entry=entry)
    S, _, _, _ = run_spans(P)
    assert S[0] == pytest.approx(abs(entry), rel=1e-9)  # [rad]
    np.testing.assert_allclose(S, exact_deflections(P), rtol=1e-12)


@pytest.mark.parametrize("unloading, sign", [(False, -1.0), (True, 1.0)])
def test_capstan_law_along_the_cable(unloading, sign):
    """Loading: T_j = T0 exp(-mu S_j), tension falls distally; unloading: exp(+mu S_j)."""
    P = planar_path(np.array([0.05, 0.1, 0.2, 0.1, 0.3, 0.05]), entry=0.1)
    S, T, _, _ = run_spans(P, T0=4.0, unloading=unloading)
    np.testing.assert_allclose(T, 4.0 * np.exp(sign * MU * exact_deflections(P)), rtol=1e-13)
    assert np.all(sign * np.diff(T) > 0)
    S0, T0_, _, _ = run_spans(P, T0=4.0, unloading=unloading, mu=0.0)
    np.testing.assert_array_equal(T0_, 4.0)  # frictionless: the drive tension everywhere
    np.testing.assert_array_equal(S0, S)


def test_span_directions_and_lengths_follow_the_nodes():
    P = planar_path(np.array([0.1, -0.2, 0.4]), entry=0.2, span=0.5e-3)
    _, _, L, u = run_spans(P)
    d = np.diff(P, axis=0)
    np.testing.assert_allclose(L, np.linalg.norm(d, axis=1), rtol=1e-14)  # [m]
    np.testing.assert_allclose(u, d / L[:, None], atol=1e-15)


# -------------------------------------------------------------------------------------
# the kernel's passes against the one-loop form they replace
# -------------------------------------------------------------------------------------


def one_loop_spans(R_ring, p_ring, node_ring, node_local, n_nodes, tensions, unloading, mu):
    """The cable-span kernel as one loop over the spans of each cable, in plain Python (the
    form the compiled kernel had before its work was split into loops of one kind each):
    (P_node, u_span, L_span, T_span, S_span), every span's tension."""
    nc, J = node_ring.shape
    P = np.full((nc, J, 3), np.nan)
    U = np.full((nc, J, 3), np.nan)
    L = np.full((nc, J), np.nan)
    T = np.full((nc, J), np.nan)
    S_out = np.full((nc, J), np.nan)
    sgn = 1.0 if unloading else -1.0
    angle = angle_from_sin_cos.py_func
    for a in range(nc):
        k = node_ring[a, 0]
        for c in range(3):
            P[a, 0, c] = (
                p_ring[k, c]
                + R_ring[k, c, 0] * node_local[a, 0, 0]
                + R_ring[k, c, 1] * node_local[a, 0, 1]
                + R_ring[k, c, 2] * node_local[a, 0, 2]
            )
        S, v = 0.0, (0.0, 0.0, 1.0)
        for j in range(n_nodes[a] - 1):
            k, k1 = node_ring[a, j], node_ring[a, j + 1]
            if k1 == k:
                ln = node_local[a, j + 1, 2] - node_local[a, j, 2]
                d = (R_ring[k, 0, 2], R_ring[k, 1, 2], R_ring[k, 2, 2])
                for c in range(3):
                    P[a, j + 1, c] = P[a, j, c] + ln * d[c]
            else:
                for c in range(3):
                    P[a, j + 1, c] = (
                        p_ring[k1, c]
                        + R_ring[k1, c, 0] * node_local[a, j + 1, 0]
                        + R_ring[k1, c, 1] * node_local[a, j + 1, 1]
                        + R_ring[k1, c, 2] * node_local[a, j + 1, 2]
                    )
                d = [P[a, j + 1, c] - P[a, j, c] for c in range(3)]
                ln = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                d = (d[0] / ln, d[1] / ln, d[2] / ln)
            c0 = v[1] * d[2] - v[2] * d[1]
            c1 = v[2] * d[0] - v[0] * d[2]
            c2 = v[0] * d[1] - v[1] * d[0]
            S += angle(
                math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), v[0] * d[0] + v[1] * d[1] + v[2] * d[2]
            )
            U[a, j] = d
            L[a, j] = ln
            S_out[a, j] = S
            T[a, j] = tensions[a] * math.exp(sgn * mu * S)
            v = d
    return P, U, L, T, S_out


@pytest.mark.parametrize("robot", ["dual-linear", "dual"])
def test_kernel_passes_equal_the_one_loop_form_bit_for_bit(robot):
    """cable_spans (nodes, sines and cosines, rational atan, running sum and tensions in
    loops of their own) gives the very bits of the one-loop form, at random states of the
    robot, loading and unloading, with deflections beyond the rational's range (its atan2
    fallback: theta up to 1.5 rad per beam) and with a NaN state (NaN propagates alike)."""
    from ccrobot.kinematics import beam_angle_cos_sin, ring_frames_from_state
    from ccrobot.robot import load_robot
    from ccrobot.statics.model import model_arrays_from_robot

    m = model_arrays_from_robot(load_robot(robot))
    n = m.beam.shape[0]
    nc, J = m.node_ring.shape
    rng = np.random.default_rng(7)
    cs = np.empty((n, 2))
    beam_angle_cos_sin(m.beam, cs)
    fallback_seen = False
    for trial in range(12):
        amp = 0.3 if trial < 6 else 1.5
        x = np.column_stack(
            [
                rng.uniform(-0.3, 0.3, n) * m.beam[:, 1],
                m.beam[:, 1] * (1.0 + rng.uniform(-0.02, 0.0, n)),
                rng.uniform(-amp, amp, n),
            ]
        )
        if trial == 11:
            x[5, 2] = np.nan
        R_ring, p_ring = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
        R_b, p_b, R_B, P_tip = (
            np.empty((n, 3, 3)),
            np.empty((n, 3)),
            np.empty((n, 3, 3)),
            np.empty((n, 3)),
        )
        ring_frames_from_state(
            x, m.beam, m.ring_pre, cs, R_ring, p_ring, R_b, p_b, R_B, P_tip, np.empty((n, 2))
        )
        tensions = rng.uniform(0.0, 9.5, nc)
        unloading = bool(trial % 2)
        got = [np.full((nc, J, 3), np.nan), np.full((nc, J, 3), np.nan)] + [
            np.full((nc, J), np.nan) for _ in range(3)
        ]
        P_node, u_span, L_span, T_span, S_span = got
        cable_spans(
            R_ring,
            p_ring,
            m.node_ring,
            m.node_local,
            m.n_nodes,
            tensions,
            unloading,
            m.mu,
            P_node,
            u_span,
            L_span,
            T_span,
            S_span,
            True,
        )
        ref = one_loop_spans(
            R_ring, p_ring, m.node_ring, m.node_local, m.n_nodes, tensions, unloading, m.mu
        )
        for a in range(nc):
            nn = m.n_nodes[a]
            np.testing.assert_array_equal(P_node[a, :nn], ref[0][a, :nn])
            for g, r in zip(got[1:], ref[1:], strict=True):
                np.testing.assert_array_equal(g[a, : nn - 1], r[a, : nn - 1])
        d = np.diff(np.concatenate([np.zeros((nc, 1)), np.nan_to_num(ref[4])], axis=1), axis=1)
        fallback_seen |= bool(np.any(d > 2.0 * math.atan(HALF_ANGLE_TAN_MAX)))
        if trial == 11:
            assert np.isnan(ref[4]).any() and np.isnan(S_span).any()
    assert fallback_seen  # the atan2 branch was exercised
