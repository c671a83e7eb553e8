"""Compiled per-candidate loops of the weighted score (:mod:`ccrobot.estimation.locate`).

The candidates are 3 (tracking) to a few dozen (the re-acquisition grid): at that size numpy's
per-call overhead (~50 small array operations, ~1 ms) outweighs the arithmetic, so the
generalised least squares of each candidate (a 6 x 6 covariance, 3 force unknowns) runs as
one compiled loop. ``tests/estimation/test_locate.py`` checks it against the numpy reference
(:func:`ccrobot.estimation.locate.weighted_scores_reference`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccrobot.estimation.friction_cone import cone_posterior


@njit(cache=True, error_model="numpy")
def gls_scores(
    point,
    rot,
    wc,
    cov0,
    pos_std,
    fhat,
    f2,
    tan_std,
    cone,
    length_change,
    length_meas,
    length_std,
    free_range,
    prior,
    cost,
    chi2,
    force,
    force_cov,
    gain,
):
    """For each candidate b: the GLS force (3,) with its covariance (3, 3), its gain (3, 6)
    (force = gain @ wc: the linear map the force-only path reuses) and the score
    chi^2 + log det(cov) (+ the Occam term of a free-direction candidate) in ``cost``, the
    chi^2 alone in ``chi2``.

    point (B, 3) backbone points [m]; rot (B, 3, 3) section rotations (column 2: the unit
    tangent); wc (6,) contact wrench; cov0 (6, 6) sensor covariance; pos_std (B,) backbone
    position error [m]; fhat (3,) unit force guess, f2 its squared norm [N^2]; tan_std (B,)
    [N] the tangent prior's standard deviation (inf: free); cone (B,) [N] the half-width
    of the friction cone's uniform prior on the tangential force, seen through tan_std
    (:func:`~ccrobot.estimation.friction_cone.cone_posterior`; 0: the Gaussian prior of
    tan_std alone; its force is then the posterior mean, its gain the secant map
    gain @ wc = force, and the tangential term of its cost the marginal likelihood's,
    -2 log p(m) - log(2 pi v)); length_change (B, 8) the model's
    cable length changes [m], length_meas (8,) the measured ones [m] (NaN: left out) and
    length_std (8,) [m]; free_range: the a-priori force range of a free candidate [N];
    prior (3, 3) a precision on the force [1/N^2] added to every candidate (zeros: none; a
    known load direction: the directions across it).
    """
    B = point.shape[0]
    C = np.empty((6, 6))
    A = np.zeros((6, 3))
    tan = np.empty(3)
    for b in range(B):
        for i in range(6):
            for j in range(6):
                C[i, j] = cov0[i, j]
        v = pos_std[b] ** 2 * f2
        for i in range(3):
            tan[i] = rot[b, i, 2]
            for j in range(3):
                C[3 + i, 3 + j] += v * ((1.0 if i == j else 0.0) - fhat[i] * fhat[j])
        wt = 1.0 / (tan_std[b] * tan_std[b]) if math.isfinite(tan_std[b]) else 0.0
        in_cone = cone[b] > 0.0 and wt > 0.0
        if in_cone:
            wt = 0.0  # the tangential force from the cone's posterior below
        P = np.linalg.inv(C)
        sign, logdet = np.linalg.slogdet(C)
        r0, r1, r2 = point[b, 0], point[b, 1], point[b, 2]
        for i in range(3):
            for j in range(3):
                A[i, j] = 1.0 if i == j else 0.0
        A[3, 0], A[3, 1], A[3, 2] = 0.0, -r2, r1
        A[4, 0], A[4, 1], A[4, 2] = r2, 0.0, -r0
        A[5, 0], A[5, 1], A[5, 2] = -r1, r0, 0.0
        AtP = A.T @ P
        N = AtP @ A
        for i in range(3):
            for j in range(3):
                N[i, j] += wt * tan[i] * tan[j] + prior[i, j]
        Ni = np.linalg.inv(N)
        G = Ni @ AtP
        F = G @ wc
        res = wc - A @ F
        chi = res @ (P @ res)
        tf = tan[0] * F[0] + tan[1] * F[1] + tan[2] * F[2]
        chi += wt * tf * tf + F @ (prior @ F)
        tangential = 0.0  # the cone prior's term of the cost (beside its chi^2)
        if in_cone:
            k = Ni @ tan
            vt = tan @ k
            mean, var, nll2, slope, chi_t = cone_posterior(tf, vt, cone[b], tan_std[b])
            rho = mean / tf if abs(tf) > 1e-9 * math.sqrt(vt) else slope
            kt = k / vt
            tG = tan @ G
            for i in range(3):  # (in place: the arrays keep their layout)
                F[i] += kt[i] * (mean - tf)
                for j in range(3):
                    Ni[i, j] += (var - vt) * kt[i] * kt[j]
                for j in range(6):
                    G[i, j] += (rho - 1.0) * kt[i] * tG[j]
            chi += chi_t
            tangential = nll2 - chi_t - math.log(2.0 * math.pi * vt)
        for a in range(length_change.shape[1]):
            if math.isfinite(length_meas[a]):
                q = (length_change[b, a] - length_meas[a]) / length_std[a]
                chi += q * q
        chi2[b] = chi
        score = chi + logdet + tangential
        if wt == 0.0 and not in_cone:
            sd = math.sqrt(max(tan @ (Ni @ tan), 1e-18))
            occ = 2.0 * free_range / (math.sqrt(2.0 * math.pi) * sd)
            if occ > 1.0:
                score += 2.0 * math.log(occ)
        cost[b] = score
        for i in range(3):
            force[b, i] = F[i]
            for j in range(3):
                force_cov[b, i, j] = Ni[i, j]
            for j in range(6):
                gain[b, i, j] = G[i, j]


@njit(cache=True, error_model="numpy")
def frames_along(ring_start, ring_length, n_beams, length, s, tips, bases, point, rot):
    """Backbone point (B, 3) and section rotation (B, 3, 3) at arc lengths ``s`` (B,) of B
    solved shapes (``tips``/``bases`` (B, N, 4, 4): each beam's tip and base face); the rules
    of :func:`ccrobot.estimation.geometry.backbone_frames`."""
    for b in range(s.shape[0]):
        sb = min(max(s[b], 0.0), length)
        k = 0
        while k < n_beams and ring_start[k + 1] <= sb:
            k += 1
        end = ring_start[k] + ring_length[k]
        on_beam = sb > end and k < n_beams
        Rk = np.eye(3)
        pk = np.zeros(3)
        if k > 0:
            Rk = tips[b, k - 1, :3, :3].copy()
            pk = tips[b, k - 1, :3, 3].copy()
        if not on_beam:
            off = min(sb - ring_start[k], ring_length[k])
            for i in range(3):
                point[b, i] = pk[i] + Rk[i, 2] * off
                for j in range(3):
                    rot[b, i, j] = Rk[i, j]
            continue
        f = (sb - end) / (ring_start[k + 1] - end)
        z = np.empty(3)
        for i in range(3):
            point[b, i] = bases[b, k, i, 3] + (tips[b, k, i, 3] - bases[b, k, i, 3]) * f
            z[i] = bases[b, k, i, 2] * (1.0 - f) + tips[b, k, i, 2] * f
        z /= math.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
        x = Rk[:, 0] - z * (Rk[0, 0] * z[0] + Rk[1, 0] * z[1] + Rk[2, 0] * z[2])
        x /= math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        y = np.array(
            [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
        )
        for i in range(3):
            rot[b, i, 0] = x[i]
            rot[b, i, 1] = y[i]
            rot[b, i, 2] = z[i]


@njit(cache=True, error_model="numpy")
def spread_covariance(w, ok, force, force_cov, i, out):
    """``out`` (3, 3) = the symmetric part of force_cov[i] + sum_b w[b] dF_b dF_b' with
    dF_b = force[b] - force[i] where ``ok[b]`` (else 0): candidate i's force covariance
    plus the spread of the candidates' forces about it, weighted ``w`` (B,)
    (:func:`ccrobot.estimation.candidates.force_over_candidates`; the products and the sum
    over b in numpy's einsum order, so the same numbers bit for bit)."""
    d = np.zeros((w.shape[0], 3))
    for b in range(w.shape[0]):
        if ok[b]:
            for k in range(3):
                d[b, k] = force[b, k] - force[i, k]
    C = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            acc = 0.0
            for b in range(w.shape[0]):
                acc += w[b] * d[b, r] * d[b, c]
            C[r, c] = force_cov[i, r, c] + acc
    for r in range(3):
        for c in range(3):
            out[r, c] = 0.5 * (C[r, c] + C[c, r])


# ---------------------------------------------------------------- numpy's sums, in order
# The kernels below replace numpy expressions of the update and give their numbers bit for
# bit, so they add in numpy's order: ``ndarray.sum`` (a pairwise sum: eight accumulators
# from eight elements on). ``tests/estimation/test_compiled_update.py`` holds it to numpy's
# own on this numpy.


@njit(cache=True, error_model="numpy")
def numpy_sum(a, n):
    """``a[:n].sum()`` (float64) in numpy's pairwise order (n <= 128, the one block)."""
    if n < 8:
        r = 0.0
        for i in range(n):
            r += a[i]
        return r
    r0, r1, r2, r3, r4, r5, r6, r7 = a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7]
    i = 8
    while i < n - n % 8:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def face_masses(s, cost, converged, tip_face, length, face_mass, birge, mass, arg):
    """The first half of :func:`ccrobot.estimation.tipface.side_or_face` over B candidates
    ``s`` (B,) [m] (``cost``, ``converged`` (B,)): each usable candidate's prior ``mass``
    (B,) [m] (:func:`~ccrobot.estimation.tipface.side_cells` for the side, the end face's
    ``face_mass`` shared by its candidates, 0 for the rest) and ``arg`` (B,), the exponent of
    its likelihood tempered by ``birge``, -(cost - best) / (2 birge); False where the mixture
    has no case (no end face, fewer than two side candidates, no mass). The caller takes
    numpy's exp of ``arg`` (numba's exp differs from numpy's in the last bit) for
    :func:`face_mixture`."""
    B = s.shape[0]
    side = np.empty(B, dtype=np.int64)
    n_side = 0
    n_face = 0
    for b in range(B):
        mass[b] = 0.0
        if converged[b] and math.isfinite(cost[b]):
            if s[b] >= tip_face:
                n_face += 1
            else:
                side[n_side] = b
                n_side += 1
    if n_face == 0 or n_side < 2:
        return False
    for i in range(1, n_side):  # (the side by arc length, stable: insertion)
        k = side[i]
        j = i - 1
        while j >= 0 and s[side[j]] > s[k]:
            side[j + 1] = side[j]
            j -= 1
        side[j + 1] = k
    for i in range(n_side):  # (side_cells: half-way to the neighbours, the ends bounding)
        a = side[i]
        if i == 0:
            mid = 0.5 * (s[side[1]] + s[a])
            x = 2.0 * s[a] - mid
            lo = 0.0 if 0.0 > x else x
        else:
            lo = 0.5 * (s[a] + s[side[i - 1]])
        if i == n_side - 1:
            mid = 0.5 * (s[a] + s[side[i - 1]])
            x = 2.0 * s[a] - mid
            hi = length if length < x else x
        else:
            hi = 0.5 * (s[side[i + 1]] + s[a])
        mass[a] = hi - lo
    share = face_mass / n_face
    best = math.inf
    for b in range(B):
        if converged[b] and math.isfinite(cost[b]) and s[b] >= tip_face:
            mass[b] = share
        if mass[b] > 0.0 and cost[b] < best:
            best = cost[b]
    if best == math.inf:  # (no mass: nothing to weigh)
        return False
    for b in range(B):
        ok = converged[b] and math.isfinite(cost[b])
        arg[b] = -0.5 * ((cost[b] if ok else best) - best) / birge
    return True


@njit(cache=True, error_model="numpy")
def face_mixture(e, mass, s, cost, converged, tip_face, force, force_cov, gain, F, C, G):
    """The second half of :func:`ccrobot.estimation.tipface.side_or_face`: from ``e`` (B,)
    = exp(arg) and ``mass`` of :func:`face_masses`, the mixture's force ``F`` (3,) [N],
    covariance ``C`` (3, 3) [N^2] and gain ``G`` (3, 6) of the candidates' ``force`` (B, 3),
    ``force_cov`` (B, 3, 3) and ``gain`` (B, 3, 6); the end face's posterior share, or -1
    where the side's weights do not sum above 0 (no mixture)."""
    B = s.shape[0]
    w = np.empty(B)
    wf = np.empty(B)
    ws = np.empty(B)
    side = np.zeros(B, dtype=np.bool_)
    # int64 from the start: a literal 0 or -1 here was typed as such in numba's first pass
    # over the calls below, which compiled numpy_sum and spread_covariance a second time
    n_face = np.int64(0)
    b_side, b_face = np.int64(-1), np.int64(-1)
    for b in range(B):
        w[b] = (e[b] if mass[b] > 0.0 else 0.0) * mass[b]
    total = numpy_sum(w, B)
    for b in range(B):
        w[b] = w[b] / total
        ok = converged[b] and math.isfinite(cost[b])
        if ok and s[b] >= tip_face:
            wf[n_face] = w[b]
            n_face += 1
            if b_face < 0 or cost[b] < cost[b_face]:
                b_face = b
        elif ok:
            side[b] = True
            if b_side < 0 or cost[b] < cost[b_side]:
                b_side = b
        ws[b] = w[b] if side[b] else 0.0
    w_face = numpy_sum(wf, n_face)
    side_total = numpy_sum(ws, B)
    if not side_total > 0:
        return -1.0
    for b in range(B):
        ws[b] = ws[b] / side_total
    Cs = np.empty((3, 3))
    spread_covariance(ws, side, force, force_cov, b_side, Cs)
    v = 1.0 - w_face
    vw = w_face * v
    d = np.empty(3)
    for i in range(3):
        d[i] = force[b_face, i] - force[b_side, i]
        F[i] = v * force[b_side, i] + w_face * force[b_face, i]
        for j in range(6):
            G[i, j] = v * gain[b_side, i, j] + w_face * gain[b_face, i, j]
    M = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            M[i, j] = v * Cs[i, j] + w_face * force_cov[b_face, i, j] + vw * (d[i] * d[j])
    for i in range(3):
        for j in range(3):
            C[i, j] = 0.5 * (M[i, j] + M[j, i])
    return w_face
