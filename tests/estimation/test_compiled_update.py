"""The compiled pieces of the weighted update against the numpy they replace, bit for bit:
numpy's sum in numpy's order (``_kernels.numpy_sum``) and the side-or-face mixture
(``tipface.side_or_face`` against its numpy reference below)."""

from __future__ import annotations

import math

import numpy as np

from ccrobot.estimation._kernels import numpy_sum
from ccrobot.estimation._kernels import spread_covariance as _spread
from ccrobot.estimation.tipface import hypothesis_weights, mixture, side_or_face


def side_or_face_reference(s, sc, birge, tip_face, length, face_mass):
    """:func:`ccrobot.estimation.tipface.side_or_face` in numpy (the readable version the
    compiled one replaced)."""
    ok = sc.converged & np.isfinite(sc.cost)
    face = ok & (s >= tip_face)
    side = ok & ~face
    if not face.any() or np.count_nonzero(side) < 2:
        return None
    w, w_face = hypothesis_weights(s, sc.cost, ok, birge, tip_face, length, face_mass)
    ws = np.where(side, w, 0.0)
    total = ws.sum()
    if not total > 0:
        return None
    b = int(np.flatnonzero(side)[np.argmin(sc.cost[side])])
    C = np.empty((3, 3))
    _spread(ws / total, side, sc.force, sc.force_cov, b, C)
    f = int(np.flatnonzero(face)[np.argmin(sc.cost[face])])
    F, Fcov = mixture(w_face, (sc.force[b], C), (sc.force[f], sc.force_cov[f]))
    gain = (1.0 - w_face) * sc.gain[b] + w_face * sc.gain[f]
    return F, Fcov, w_face, gain


def test_numpy_sum_adds_in_numpys_order():
    """Every length a window or a grid gives (1-40, and 128: one pairwise block), values
    over ten decades, so that any other order of the additions shows."""
    rng = np.random.default_rng(3)
    for n in [*range(1, 41), 64, 128]:
        for _ in range(60):
            x = rng.normal(size=n) * 10.0 ** rng.integers(-5, 5, n)
            y = np.abs(rng.normal(size=n))
            assert numpy_sum(x, n) == x.sum()
            assert numpy_sum(x, n // 2) == x[: n // 2].sum()
            assert numpy_sum(y, n) == y.sum()
    assert numpy_sum(np.zeros(0), 0) == 0.0


def _scores(rng, B, unconverged):
    from types import SimpleNamespace

    cost = rng.normal(0.0, 3.0, B)
    converged = rng.random(B) > unconverged
    cost[~converged] = np.inf
    gain = rng.normal(size=(B, 3, 6)) * 0.1
    A = rng.normal(0.0, 1e-2, (B, 3, 3))
    return SimpleNamespace(
        cost=cost,
        converged=converged,
        force=np.einsum("bij,j->bi", gain, rng.normal(size=6)),
        force_cov=np.einsum("bij,bkj->bik", A, A) + 1e-6 * np.eye(3),
        gain=gain,
    )


def test_side_or_face_equals_the_numpy_reference_bit_for_bit():
    """Windows (3, 4 with the end face, unordered like a window and its added end face),
    grids of 24 (pairwise sums), unconverged and coincident candidates, several end-face
    candidates; every case where there is no mixture (None) the same."""
    rng = np.random.default_rng(5)
    L = 40e-3  # m
    tip = L - 1e-6
    counts = {"mixture": 0, "none": 0}
    for _ in range(1500):
        kind = rng.integers(4)
        if kind == 0:  # a window at the tip and the end face added after it
            c = rng.uniform(L - 6e-3, L - 0.5e-3)
            h = rng.uniform(0.3e-3, 3e-3)
            s = np.array([c - h, c, min(c + h, L), L])
        elif kind == 1:  # the grid
            s = np.linspace(0.0, L, 24)
        elif kind == 2:  # a few candidates, some on the face, in any order
            s = rng.permutation(np.concatenate([rng.uniform(L - 8e-3, L, rng.integers(1, 8)),
                                                np.full(rng.integers(0, 3), L)]))  # fmt: skip
        else:  # coincident side candidates (a cell of zero length)
            s = np.array([L - 2e-3, L - 2e-3, L - 1e-3, L])
        sc = _scores(rng, s.size, unconverged=rng.choice([0.0, 0.2, 0.6]))
        birge = float(rng.choice([1.0, rng.uniform(1.0, 5.0)]))
        got = side_or_face(s, sc, birge, tip, L, 0.875e-3)
        ref = side_or_face_reference(s, sc, birge, tip, L, 0.875e-3)
        if ref is None:
            assert got is None
            counts["none"] += 1
            continue
        counts["mixture"] += 1
        F, C, w_face, G = got
        assert w_face == ref[2] and isinstance(w_face, float)
        np.testing.assert_array_equal(F, ref[0])
        np.testing.assert_array_equal(C, ref[1])
        np.testing.assert_array_equal(G, ref[3])
        assert 0.0 <= w_face <= 1.0 and math.isfinite(w_face)
    assert counts["mixture"] > 500 and counts["none"] > 100
