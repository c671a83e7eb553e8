"""The input buffer of one contact tried at B candidate arc lengths, packed in one compiled
loop (:meth:`ccrobot.statics.Solver.solve_candidates`, the online contact estimator's lean
path).

In Python the buffer took a contact site per candidate (:func:`~ccrobot.statics.loads.
site_parts`), four per-case arrays and eight block copies, about 40 us for a window of three
candidates, as much as a third of the kernel's own solve of them. Here one loop writes the
same float64 buffer (the block layout of :func:`ccrobot.statics._layout.pack_inputs`, the
same sites as ``site_parts`` by the same arithmetic), so the kernel solves the same inputs
bit for bit (``tests/statics/test_solve_candidates.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccrobot.statics._layout import N_EXTERNAL
from ccrobot.statics.model import B_ALPHA


@njit(cache=True, error_model="numpy")
def pack_candidates(
    tensions, mode, force, s, theta, r, T_prev, x0, ring_start, ring_length, twist, beam, length
):
    """(fin, bad): the block-layout input buffer (float64) of B = ``s.size`` load cases that
    share ``tensions`` (8,) [N], the friction ``mode`` (a ``FRICTION_*`` number), the span
    tensions ``T_prev`` (8, J - 1) and the start ``x0`` (N, 3), each with one contact of
    ``force`` (3,) [N] at arc length ``s[b]`` [m], material angle ``theta`` [rad], ``r`` [m]
    off the backbone; ``bad`` the first b whose s lies off the robot, or -2 for a tension
    not finite or below 0 or a force not finite (-1: none; else ``fin`` is not filled). ring_start, ring_length, twist (N + 1,), beam (N, columns) and
    ``length`` as in :class:`~ccrobot.statics.model.ModelArrays`."""
    B = s.shape[0]
    nc = tensions.shape[0]
    n = x0.shape[0]
    ne = N_EXTERNAL
    nt = T_prev.shape[0] * T_prev.shape[1]
    sizes = (nc, 1, ne, 3 * ne, 3 * ne, ne, nt, 3 * n)
    total = 0
    for size in sizes:
        total += size
    fin = np.zeros(B * total)
    for a in range(nc):
        if not (math.isfinite(tensions[a]) and tensions[a] >= 0.0):
            return fin, -2
    for i in range(3):
        if not math.isfinite(force[i]):
            return fin, -2
    for b in range(B):
        if not (0.0 <= s[b] <= length * (1 + 1e-12)):
            return fin, b
    o_t = 0
    o_mode = o_t + B * nc
    o_ring = o_mode + B
    o_local = o_ring + B * ne
    o_force = o_local + B * 3 * ne
    o_xi = o_force + B * 3 * ne
    o_prev = o_xi + B * ne
    o_x0 = o_prev + B * nt
    n_beams = beam.shape[0]
    tp = T_prev.reshape(nt)
    xf = x0.reshape(3 * n)
    for b in range(B):
        for a in range(nc):
            fin[o_t + b * nc + a] = tensions[a]
        fin[o_mode + b] = mode
        for e in range(ne):
            fin[o_ring + b * ne + e] = -1.0
        for i in range(3):
            fin[o_force + b * 3 * ne + i] = force[i]
        for i in range(nt):
            fin[o_prev + b * nt + i] = tp[i]
        for i in range(3 * n):
            fin[o_x0 + b * 3 * n + i] = xf[i]
        # the contact site (ccrobot.statics.loads.site_parts, the same arithmetic)
        sb = s[b]
        k = 0  # the last ring starting at or before s (bisect_right - 1)
        while k + 1 < ring_start.shape[0] and ring_start[k + 1] <= sb:
            k += 1
        end = ring_start[k] + ring_length[k]
        xi = 0.0
        z = 0.0
        if sb <= end or k >= n_beams:  # inside ring k (or past the tip within rounding)
            z = min(sb - ring_start[k], ring_length[k])
            phi = theta - twist[k]
        else:
            xi = (sb - end) / (ring_start[k + 1] - end)
            if xi >= 1.0:  # the beam's end: ring k + 1's base
                xi = 0.0
                phi = theta - twist[k + 1]
                k += 1
            else:
                phi = theta - twist[k + 1] - beam[k, B_ALPHA]
        fin[o_ring + b * ne] = float(k)
        fin[o_local + b * 3 * ne] = r * math.cos(phi)
        fin[o_local + b * 3 * ne + 1] = r * math.sin(phi)
        fin[o_local + b * 3 * ne + 2] = z
        fin[o_xi + b * ne] = xi
    return fin, -1
