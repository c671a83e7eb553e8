"""Shared helpers of the statics tests: named tension vectors, frames, symmetry maps.

Conventions: SI inside (m, rad, N, N m); a beam's index ``i`` below is 0-based (beam i + 1 of
model.md), its tip is ring i + 1. Ring k's frame is ``T_base_beam_tip[k - 1]`` (ring 0: the
base frame). A beam's tip load point (about which its cut moment is taken) is the origin of
its tip ring moved by the segment's root length dL along the ring's axis
(:func:`beam_tip_point`; the ring origin where dL = 0, as in the linear presets).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

import ccrobot

L_SINGLE = 20.1e-3  # undeformed length of the single-segment robot [m] (model.md section 1)
L_DUAL = 40.3e-3  # undeformed length of the dual-segment robot [m]
PITCH = 1.6e-3  # beam pitch: ring length + beam height [m]
CABLE_RADIUS = 1.3e-3  # cable pitch-circle radius [m]

# tensions index permutations of the symmetries (0-based cable index a -> image)
MIRROR_X = [4, 3, 2, 1, 0, 7, 6, 5]  # phi -> pi - phi: C1<->C5, C2<->C4, C6<->C8
MIRROR_Y = [0, 7, 6, 5, 4, 3, 2, 1]  # phi -> -phi: C2<->C8, C3<->C7, C4<->C6
ROTATE_180 = [4, 5, 6, 7, 0, 1, 2, 3]  # phi -> phi + pi


def with_mu(robot, mu):
    """``robot`` with cable friction coefficient ``mu``."""
    return dataclasses.replace(robot, cables=dataclasses.replace(robot.cables, mu=mu))


def tensions(**named):
    """(8,) tension vector from keyword names, e.g. tensions(C1=5.0) [N]."""
    t = np.zeros(8)
    for name, value in named.items():
        t[int(name[1:]) - 1] = value
    return t


def ring_frame(res, k):
    """4x4 pose of ring k in the base frame (single-case result)."""
    return np.eye(4) if k == 0 else res.T_base_beam_tip[k - 1]


def beam_tip_point(robot, res, i):
    """(3,) tip load point of beam i (0-based) in the base frame [m]: ring i + 1's origin plus
    dL times its z axis (the beam of length h + 2 dL ends dL inside its tip ring, model.md 6)."""
    dL = [seg.root_length for seg in robot.segments for _ in range(seg.n_beams)][i]
    T = ring_frame(res, i + 1)
    return T[:3, 3] + dL * T[:3, 2]


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def bending_frames(robot, res):
    """(N, 3, 3) bending frames R_B = R_beam_base rz(alpha): alpha = 0 for the odd beams of a
    segment (1-based), pi/2 for the even ones (model.md section 1)."""
    alphas = [
        0.0 if j % 2 == 0 else math.pi / 2 for seg in robot.segments for j in range(seg.n_beams)
    ]
    return np.array([res.T_base_beam_base[i, :3, :3] @ rot_z(a) for i, a in enumerate(alphas)])


def tip_bending_angle(res):
    """Angle between the tip frame's z axis and the base z axis [rad]."""
    return np.arccos(np.clip(res.tip_pose[..., 2, 2], -1.0, 1.0))


def deflection_sums(points):
    """Capstan angle sums S_j (j = 0..n-2) of one cable polyline ``points`` (n, 3) [m]:
    deflection atan2(|u x v|, u . v) at every node proximal to span j, the base entry
    (incoming direction +z) included; and the unit span directions (n - 1, 3)."""
    d = np.diff(points, axis=0)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    incoming = np.vstack([[0.0, 0.0, 1.0], u[:-1]])
    angle = np.arctan2(
        np.linalg.norm(np.cross(incoming, u), axis=1), np.einsum("ij,ij->i", incoming, u)
    )
    return np.cumsum(angle), u


def cable_node_loads(res, model):
    """Forces the cables exert on the structure, recomputed from ``cable_points`` and
    ``span_tensions``: list of (ring, point [m], force [N]) for every node except the base
    entries (those belong to the base).

    Span j (tension T_j, unit direction u_j from node j to j + 1) pulls node j toward node
    j + 1 (+T_j u_j) and node j + 1 toward node j (-T_j u_j); so an interior node carries
    T_j u_j - T_{j-1} u_{j-1} and the anchor -T_last u_last.
    """
    out = []
    for a in range(model.node_ring.shape[0]):
        n = model.n_nodes[a]
        P = res.cable_points[a, :n]
        T = res.span_tensions[a, : n - 1]
        d = np.diff(P, axis=0)
        pull = T[:, None] * d / np.linalg.norm(d, axis=1, keepdims=True)
        F = np.zeros((n, 3))
        F[:-1] += pull
        F[1:] -= pull
        for j in range(1, n):
            out.append((int(model.node_ring[a, j]), P[j], F[j]))
    return out


def wrench_about(loads, origin):
    """Sum of (ring, point, force) loads as [F, M about ``origin``] (6,)."""
    W = np.zeros(6)
    for _, point, force in loads:
        W[:3] += force
        W[3:] += np.cross(point - origin, force)
    return W


def contact_point(res, model, k, local):
    """Base-frame position of a point given in ring k's frame [m]."""
    return (ring_frame(res, k) @ np.r_[local, 1.0])[:3]


GENERIC = np.array([2.0, 0.7, 1.1, 0.2, 0.4, 1.3, 0.3, 0.9])  # no symmetry of its own [N]


def evaluate_at(robot, state, t, **kw):
    """Outputs at a given state: one map evaluation, no update (max_iter = 1 returns the
    starting iterate with every output evaluated there)."""
    return ccrobot.solve(robot, t, x0=state, max_iter=1, continuation=False, **kw)


RESULT_ARRAYS = (
    "state",
    "T_base_beam_base",
    "T_base_beam_tip",
    "tip_pose",
    "cable_points",
    "span_tensions",
    "cable_lengths",
    "cable_length_change",
    "base_wrench",
    "peak_strain",
    "beam_loads",
    "status",
    "iterations",
    "residual",
    "load_fraction",
)


def assert_results_equal(a, b):
    for name in RESULT_ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
