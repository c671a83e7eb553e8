"""The box-constrained QP of the inverse's step against scipy's L-BFGS-B on random problems
(pinned bounds, active bounds, the unconstrained case)."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.control.boxqp import solve_box_qp


@pytest.mark.parametrize("seed", range(4))
def test_matches_lbfgsb_on_random_problems(seed):
    from scipy.optimize import Bounds, minimize

    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(50):
        A = rng.normal(size=(3, 8))
        H = A.T @ A + 1e-3 * np.eye(8)  # a Gauss-Newton matrix: rank 3 plus damping
        g = rng.normal(size=8) * 3
        lo = rng.uniform(-1, 0, 8)
        hi = lo + rng.uniform(0, 1, 8)
        k = rng.integers(8)
        hi[k] = lo[k]  # a pinned variable
        x = solve_box_qp(H, g, lo, hi)
        assert np.all(x >= lo) and np.all(x <= hi)

        def f(z, H=H, g=g):
            return 0.5 * z @ H @ z - g @ z

        def grad(z, H=H, g=g):
            return H @ z - g

        ref = minimize(
            f,
            np.clip(np.zeros(8), lo, hi),
            jac=grad,
            bounds=Bounds(lo, hi),
            method="L-BFGS-B",
            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 5000},
        )
        worst = max(worst, f(x) - ref.fun)
    assert worst <= 1e-9  # never above the reference's optimum (measured 4e-15)


def test_the_unconstrained_minimiser_when_feasible():
    H = np.diag([2.0, 4.0])
    x = solve_box_qp(H, np.array([1.0, 1.0]), np.full(2, -5.0), np.full(2, 5.0))
    np.testing.assert_allclose(x, [0.5, 0.25], atol=1e-15)
