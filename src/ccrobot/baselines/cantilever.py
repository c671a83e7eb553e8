"""A straight clamped rod under a dead tip wrench, by the rod baseline's shooting kernel: the
closed-form checks of :mod:`ccrobot.baselines.rod` (pure-moment arc, Timoshenko cantilever,
PyElastica cross-check) run through :func:`solve_cantilever`."""

from __future__ import annotations

import dataclasses

import numpy as np

from ccrobot.beams.material import LINEAR
from ccrobot.statics import Status

from . import _rod_kernel as K
from .rod import THEORIES, _straight_rings, section_stiffness

__all__ = ["CantileverResult", "solve_cantilever"]


@dataclasses.dataclass(frozen=True)
class CantileverResult:
    """Tip of a clamped rod under a dead tip wrench (:func:`solve_cantilever`).

    Attributes
    ----------
    tip_position : (3,) [m]; tip_rotation : (3, 3); base_moment : (3,) [N m];
    status : Status (CONVERGED, MAX_ITERATIONS or NON_FINITE); iterations : int;
    residual : float
    """

    tip_position: np.ndarray
    tip_rotation: np.ndarray
    base_moment: np.ndarray
    status: Status
    iterations: int
    residual: float


def solve_cantilever(
    length: float,
    *,
    E: float,
    nu: float,
    b: float,
    w: float,
    tip_force=(0.0, 0.0, 0.0),
    tip_moment=(0.0, 0.0, 0.0),
    steps: int = 16,
    theory: str = "reissner",
    law: tuple = (LINEAR, 0.0, 0.0),
    web_radius: float = 0.0,
    tol: float = 1e-12,
    max_iter: int = 50,
    stiffness: dict | None = None,
) -> CantileverResult:
    """A straight rod of one section (b x w rectangle, w along x) clamped at the base, under a
    dead tip force [N] and a dead tip couple [N m] in the base frame, solved by the same
    shooting kernel (:func:`ccrobot.baselines._rod_shoot.shoot`) as :func:`solve_rod`: one
    beam, zero-length rings, no cables. For the closed-form checks.

    ``law`` is (code, E_m [Pa], eps_onset) of the x-z bending law (LINEAR or SUPERELASTIC);
    ``stiffness`` overrides the section (keys EA, kGA, EI_in, EI_out, GJ; e.g. to match
    another code's rod). The couple is held in the ring frame during a Newton step and re-expressed from the new
    shape after it, which makes it dead at convergence.
    """
    if theory not in THEORIES:
        raise ValueError(f"theory = {theory!r}: must be one of {', '.join(THEORIES)}")
    st = section_stiffness(E, nu, b, w, web_radius)
    if stiffness is not None:
        st.update(stiffness)
        E = 12.0 * st["EI_in"] / (b * w**3)  # the bending law works from E, b, w
    beamp = np.array(
        [
            [
                0.0,
                length,
                0.0,
                w,
                b,
                st["EA"],
                st["kGA"],
                st["EI_in"],
                st["EI_out"],
                st["GJ"],
                steps,
                0.0,
                np.inf,
            ]
        ],  # no rims: a cantilever, not a notch
        dtype=float,
    )
    mat = np.array([law[0], E, law[1], law[2]], dtype=float)
    ring_pre = np.broadcast_to(np.eye(4), (2, 4, 4)).copy()
    scale = np.array([st["EI_in"] / length**2, st["EI_in"] / length])
    F = np.asarray(tip_force, dtype=float)
    M = np.asarray(tip_moment, dtype=float)
    T = _straight_rings(ring_pre, beamp)
    R_ring, p_ring = T[:, :3, :3].copy(), T[:, :3, 3].copy()
    FL, ML = np.zeros((2, 3)), np.zeros((2, 3))
    er, el, ef = np.array([1], dtype=np.int64), np.zeros((1, 3)), F.reshape(1, 3).copy()
    kmax, nm, rim = np.zeros(1), np.zeros((1, 6)), np.zeros((1, 3))
    work = [np.empty(15) for _ in range(8)]
    r, rt = np.empty(6), np.empty(6)

    cab = (
        np.zeros(3, dtype=np.int64),
        np.zeros(0, dtype=np.int64),
        np.zeros(0, dtype=np.int64),
        np.zeros((0, 1), dtype=np.int64),
        np.zeros((0, 1, 3)),
        np.zeros(0, dtype=np.int64),
        np.zeros((0, 1)),
        np.zeros((0, 1, 3)),
        np.zeros((0, 1, 3)),
        np.zeros((1, 2, 3)),
        False,
    )

    rod = K.Rod(scale, beamp, mat, theory == "kirchhoff", ring_pre)
    ext = (er, el, ef, np.zeros(er.shape[0]))
    rk = tuple(work)

    def run(x, R, p, out):
        K.shoot(x, rod, FL, ML, ext, cab, R, p, kmax, nm, rim, rk, out)

    x = np.concatenate([F / scale[0], M / scale[1]])
    status, res, n_it = Status.MAX_ITERATIONS, np.inf, 0
    for _ in range(max_iter):
        n_it += 1
        ML[1] = R_ring[1].T @ M
        Rt, pt = R_ring.copy(), p_ring.copy()
        run(x, Rt, pt, r)
        res = max(float(np.max(np.abs(r))), float(np.max(np.abs(Rt - R_ring))))
        R_ring, p_ring = Rt, pt
        if not np.isfinite(res):
            status = Status.NON_FINITE
            break
        if res < tol:
            status = Status.CONVERGED
            break
        J = np.empty((6, 6))
        for c in range(6):
            xt = x.copy()
            step = 1e-7 * max(1.0, abs(x[c]))
            xt[c] += step
            run(xt, Rt.copy(), pt.copy(), rt)
            J[:, c] = (rt - r) / step
        x = x - np.linalg.solve(J, r)
        Rt, pt = R_ring.copy(), p_ring.copy()
        run(x, Rt, pt, r)
        R_ring, p_ring = Rt, pt
    return CantileverResult(
        tip_position=p_ring[1].copy(),
        tip_rotation=R_ring[1].copy(),
        base_moment=x[3:] * scale[1],
        status=status,
        iterations=n_it,
        residual=res,
    )
