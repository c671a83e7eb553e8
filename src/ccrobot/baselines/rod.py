"""Cosserat rod model of the notched robot: the CRM and CRM(SM) baselines of the paper.

The backbone is a geometrically exact rod (Simo-Reissner: bending about both section axes,
torsion, shear and extension; or Kirchhoff: unshearable and inextensible) through the notch
pattern. Its section changes between the short notch beams (two webs of thickness w, depth b)
and the rings, which are treated as rigid transforms (the full tube section; see
``docs/baselines.md`` for why). The cables are the core's (:mod:`ccrobot.statics.model`):
nodes fixed in ring frames, capstan friction T0 exp(-/+ mu S_j) over the accumulated deflection
angles, and each node force T_j u_j - T_{j-1} u_{j-1} (the anchor's -T u) applied to its ring
with its lever arm from the ring's backbone point. Contacts and tip loads are dead loads.

Statics are a boundary-value problem: clamped at the base of beam 1 (ring 0 is part of the
base), free at the tip. It is solved by Newton shooting on the six base unknowns (internal
force and moment at the base of beam 1) with a forward-difference Jacobian; the cable loads
depend on the shape, so after every Newton step they are recomputed from the new shape (the
outer fixed point of the core's Algorithm 1 folded into the Newton iteration) and held in the
ring frames during the step. Convergence: the tip wrench (normalised by EI/h^2 and EI/h of
beam 1) and the change of the ring frames between the shape the loads came from and the shape
they produce (rotation-matrix entries, positions over h) are both below ``tol``.

Discretisation: ``steps_per_beam`` classical RK4 steps per notch beam (default 4); the
convergence study is in ``tests/baselines/test_rod.py`` and ``docs/baselines.md``.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache
from typing import Any

import numpy as np

from ccrobot.beams.material import LINEAR, SUPERELASTIC
from ccrobot.robot.description import N_CABLES, Robot
from ccrobot.statics import Contact, StaticsResult, model_arrays
from ccrobot.statics.loads import external_load_slots, validate_tensions
from ccrobot.statics.model import B_GAP, B_RIM

from . import _rod_kernel as K
from ._rod_batch import solve_batch
from ._rod_result import rod_result

THEORIES = ("reissner", "kirchhoff")
#: Newton steps on the base unknowns between two updates of the held cable loads.
NEWTON_STEPS_PER_UPDATE = 30
MATERIALS = ("robot", "linear")


def shear_coefficient(nu: float) -> float:
    """Cowper's shear coefficient of a rectangle, 10 (1 + nu) / (12 + 11 nu) [-]."""
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def rectangle_torsion_constant(a: float, c: float) -> float:
    """Saint-Venant torsion constant of an a x c rectangle [m^4] (Roark's approximation,
    within 4 % for every aspect ratio)."""
    a, c = max(a, c), min(a, c)
    return a * c**3 * (1.0 / 3.0 - 0.21 * c / a * (1.0 - c**4 / (12.0 * a**4)))


def section_stiffness(E: float, nu: float, b: float, w: float, web_radius: float) -> dict:
    """Rod section stiffnesses of one notch beam: two webs of thickness ``w`` (bending
    direction) and total depth ``b`` at distance ``web_radius`` from the backbone [m, Pa].

    Returns EA, kGA [N], EI_in (in-plane, linear), EI_out (out of plane), GJ [N m^2]. The webs'
    distance from the axis gives the out-of-plane and torsional stiffness (Steiner terms):
    EI_out = E (b w r^2 + w b^3 / 12), GJ = G (b w r^2 + J_rect).
    """
    G = E / (2.0 * (1.0 + nu))
    A = b * w
    return {
        "EA": E * A,
        "kGA": shear_coefficient(nu) * G * A,
        "EI_in": E * b * w**3 / 12.0,
        "EI_out": E * (A * web_radius**2 + w * b**3 / 12.0),
        "GJ": G * (A * web_radius**2 + rectangle_torsion_constant(b, w)),
    }


@dataclasses.dataclass(frozen=True, eq=False)
class RodModel:
    """Arrays of the rod kernels for one robot and one set of rod options.

    Attributes
    ----------
    beamp : (N, 13) float
        Per beam: alpha [rad], length h + 2 dL [m], dL [m], w, b [m], EA, kGA [N], EI_in,
        EI_out, GJ [N m^2], RK4 steps, rim radius [m], straight notch gap [m] (the core's
        ``B_RIM``, ``B_GAP``).
    material : (4,) float
        [law code, E [Pa], E_m [Pa], eps_onset] of the in-plane bending law.
    scale : (2,) float
        Force and moment scales EI/h^2 [N], EI/h [N m] of beam 1 (normalised unknowns).
    """

    beamp: np.ndarray
    material: np.ndarray
    scale: np.ndarray
    kirchhoff: bool
    steps_per_beam: int
    web_radius: float


def rod_model(
    robot: Robot,
    *,
    material: str = "robot",
    theory: str = "reissner",
    steps_per_beam: int = 4,
    web_radius: float | None = None,
) -> RodModel:
    """The rod arrays of ``robot`` (cached on the robot's value and the options, see
    :func:`_rod_model`).

    Parameters
    ----------
    material : {"robot", "linear"}
        "robot": the robot file's law (superelastic presets: CRM(SM)); "linear": linear elastic
        with the same E (CRM).
    theory : {"reissner", "kirchhoff"}
    steps_per_beam : int
        RK4 steps per notch beam, >= 1.
    web_radius : float, optional
        Distance of the two webs from the backbone [m]; default midway between the cable
        pitch circle and the tube surface.
    """
    if material not in MATERIALS:
        raise ValueError(f"material = {material!r}: must be one of {', '.join(MATERIALS)}")
    if theory not in THEORIES:
        raise ValueError(f"theory = {theory!r}: must be one of {', '.join(THEORIES)}")
    if (
        isinstance(steps_per_beam, bool)
        or not isinstance(steps_per_beam, int)
        or not 1 <= steps_per_beam <= 1000
    ):
        raise ValueError(f"steps_per_beam = {steps_per_beam!r}: must be an integer in [1, 1000]")
    if web_radius is None:
        web_radius = 0.5 * (robot.outer_diameter / 2 + robot.cables.pitch_radius)
    if not (math.isfinite(web_radius) and web_radius >= 0):
        raise ValueError(f"web_radius = {web_radius!r}: must be a number >= 0 (metres)")
    return _rod_model(robot, material, theory, steps_per_beam, float(web_radius))


@lru_cache(maxsize=16)
def _rod_model(
    robot: Robot, material: str, theory: str, steps_per_beam: int, web_radius: float
) -> RodModel:
    """RodModel of validated options; one per (robot value, options), 16 most recent kept
    (robots are frozen dataclasses: equal descriptions share one)."""
    model = model_arrays(robot)
    mat = robot.material
    n = model.n_beams
    beamp = np.zeros((n, K.N_RB))
    for i in range(n):
        w, b = model.beam[i, 2], model.beam[i, 3]
        st = section_stiffness(mat.E, mat.nu, b, w, web_radius)
        beamp[i] = (
            model.beam[i, 0],
            model.beam[i, 1],
            model.beam[i, 4],
            w,
            b,
            st["EA"],
            st["kGA"],
            st["EI_in"],
            st["EI_out"],
            st["GJ"],
            steps_per_beam,
            model.beam[i, B_RIM],
            model.beam[i, B_GAP],
        )
    if material == "linear" or mat.model == "linear":
        law = np.array([LINEAR, mat.E, 0.0, 0.0])
    else:
        law = np.array([SUPERELASTIC, mat.E, mat.E_m, mat.eps_onset])
    h, EI = beamp[0, K.RB_H], beamp[0, K.RB_EI_IN]
    return RodModel(
        beamp=beamp,
        material=law,
        scale=np.array([EI / h**2, EI / h]),
        kirchhoff=theory == "kirchhoff",
        steps_per_beam=steps_per_beam,
        web_radius=web_radius,
    )


def ring_node_lists(node_ring: np.ndarray, n_nodes: np.ndarray, n: int):
    """CSR lists of the cable nodes on each ring, ordered by (cable, node): ring k holds
    entries ring_ptr[k]:ring_ptr[k + 1] of (rn_a, rn_j)."""
    pairs = sorted(
        (int(node_ring[a, j]), a, j)
        for a in range(node_ring.shape[0])
        for j in range(int(n_nodes[a]))
    )
    ring_ptr = np.zeros(n + 2, dtype=np.int64)
    for k, _a, _j in pairs:
        ring_ptr[k + 1] += 1
    ring_ptr = np.cumsum(ring_ptr).astype(np.int64)
    rn_a = np.array([a for _k, a, _j in pairs], dtype=np.int64)
    rn_j = np.array([j for _k, _a, j in pairs], dtype=np.int64)
    return ring_ptr, rn_a, rn_j


def _straight_rings(ring_pre: np.ndarray, beamp: np.ndarray) -> np.ndarray:
    """(N + 1, 4, 4) ring frames of the undeformed robot."""
    n = beamp.shape[0]
    T = np.zeros((n + 1, 4, 4))
    T[0] = np.eye(4)
    for i in range(n):
        step = np.eye(4)
        step[2, 3] = beamp[i, K.RB_H] - 2.0 * beamp[i, K.RB_DL]
        T[i + 1] = T[i] @ ring_pre[i] @ step
    return T


def _start_rings(x0: Any, ring_pre, beamp, batch_shape, B) -> np.ndarray:
    """(B, N + 1, 4, 4) start shapes: straight, or the ring frames of a previous result."""
    n = beamp.shape[0]
    if x0 is None:
        return np.broadcast_to(_straight_rings(ring_pre, beamp), (B, n + 1, 4, 4)).copy()
    if not isinstance(x0, StaticsResult):
        raise ValueError("x0 must be a StaticsResult (of the rod or any core model) or None")
    tips = np.asarray(x0.T_base_beam_tip, dtype=float)
    if tips.shape[-3:] != (n, 4, 4):
        raise ValueError(f"x0 has {tips.shape[-3]} beams: this robot has {n}")
    try:
        tips = np.broadcast_to(tips, (*batch_shape, n, 4, 4)).reshape(B, n, 4, 4)
    except ValueError:
        raise ValueError(
            f"x0 has batch shape {tips.shape[:-3]}: must broadcast to {batch_shape}"
        ) from None
    if not np.all(np.isfinite(tips)):
        raise ValueError("x0 contains non-finite ring frames")
    T = np.empty((B, n + 1, 4, 4))
    T[:, 0] = np.eye(4)
    T[:, 1:] = tips
    return T


def _previous_tensions(previous: Any, model, batch_shape, B):
    """(memory (B,) bool, T_prev (B, nc, J)): the previous span tensions of ``previous`` (a
    StaticsResult or its ``span_tensions``), NaN-padded to the kernel's node axis."""
    nc, J = model.node_ring.shape
    T_prev = np.full((B, nc, J), np.nan)
    if previous is None:
        return np.zeros(B, dtype=bool), T_prev
    spans = previous.span_tensions if isinstance(previous, StaticsResult) else previous
    spans = np.asarray(spans, dtype=float)
    if spans.shape[-2:] != (nc, J - 1):
        raise ValueError(
            f"previous span tensions have shape {spans.shape}: must end in {(nc, J - 1)}"
        )
    try:
        spans = np.broadcast_to(spans, (*batch_shape, nc, J - 1)).reshape(B, nc, J - 1)
    except ValueError:
        raise ValueError(
            f"previous has batch shape {spans.shape[:-2]}: must broadcast to {batch_shape}"
        ) from None
    if np.any(spans < 0) or np.any(np.isinf(spans)):
        raise ValueError("previous span tensions must be finite and >= 0 N (NaN: no memory)")
    T_prev[:, :, : J - 1] = spans
    return np.ones(B, dtype=bool), T_prev


def _start_jacobians(x0: Any, batch_shape, B):
    """(J (B, 6, 6), usable (B,)): the shooting Jacobians of a previous rod result (its
    ``info["shooting_jacobian"]``, same batch shape), else none (computed on first use)."""
    J = np.zeros((B, 6, 6))
    ok = np.zeros(B, dtype=np.int64)
    prev = x0.info.get("shooting_jacobian") if isinstance(x0, StaticsResult) else None
    if prev is not None and np.shape(prev) == (*batch_shape, 6, 6):
        J[:] = np.asarray(prev, dtype=float).reshape(B, 6, 6)
        ok[:] = np.all(np.isfinite(J), axis=(1, 2))
        J[ok == 0] = 0.0
    return J, ok


def solve_rod(
    robot: Robot,
    tensions: Any,
    *,
    contact: Contact | tuple | None = None,
    tip_force: Any = None,
    unloading: Any = False,
    material: str = "robot",
    theory: str = "reissner",
    steps_per_beam: int = 4,
    web_radius: float | None = None,
    x0: Any = None,
    previous: Any = None,
    tol: float = 1e-9,
    max_iter: int = 100,
    anderson: int = 6,
    continuation: bool = True,
) -> StaticsResult:
    """Static shape of the robot by the Cosserat rod model (same inputs as
    :func:`ccrobot.solve`).

    Parameters
    ----------
    robot, tensions, contact, tip_force, unloading
        As in :func:`ccrobot.solve` (tensions (..., 8) [N] or a dict; contact and tip load
        dead forces in the base frame [N]; unloading flips the capstan friction).
    material : {"robot", "linear"}
        The robot file's law (CRM(SM) for the superelastic presets) or linear with the same E
        (CRM).
    theory : {"reissner", "kirchhoff"}
        Simo-Reissner (shear and extension) or Kirchhoff rod.
    steps_per_beam : int
        RK4 steps per notch beam.
    web_radius : float, optional
        Web distance from the backbone [m] (out-of-plane and torsional stiffness).
    x0 : StaticsResult, optional
        Warm start: the ring frames of a previous result (rod or core, same robot).
    previous : StaticsResult or array_like, optional
        Capstan friction with memory (:func:`ccrobot.cables.spans_with_memory`), as in
        :func:`ccrobot.solve`: the previous result (rod or core) or its ``span_tensions``
        (..., 8, J - 1) [N]; each span keeps its previous tension while it lies inside the
        friction cone of its proximal neighbour and slips to the cone's nearer edge otherwise
        (NaN: no memory for that span). ``unloading`` is then not used. None: the paper's law.
    tol : float
        Stop when the normalised tip wrench and the shape change of one Newton step are both
        below ``tol`` (see the module docstring).
    max_iter : int
        Outer iterations of the direct attempt; an attempt along the load path stops after
        ``min(max_iter, ROD_STEP_MAX_ITER)`` (60), and is cut back. With ``continuation``
        every attempt (the direct one too) stops, without the rims, after
        ``ROD_STEP_MAX_THROUGH`` (3; the direct one ``ROD_DIRECT_MAX_THROUGH``, 10)
        iterations with a notch through its neighbour by more than its open gap, and at a
        standstill of its residual (see
        :func:`ccrobot.baselines._rod_batch._solve_path`).
    anderson : int
        Anderson depth of the outer fixed point on the held cable loads (0: plain
        iteration). 6 (3 before, as the core) keeps the 50 deg cases of ``ccrobot compare``
        out of load continuation at tol 1e-6.
    continuation : bool
        Load stepping when the direct attempt fails.

    Returns
    -------
    StaticsResult
        ``state`` holds each beam tip's in-plane (r, z, theta) in its bending frame (the
        rod's out-of-plane deflection is in the frames only); ``iterations`` counts Newton
        steps (``info["shooting_passes"]``, ``info["jacobians"]``: shooting integrations and
        forward-difference Jacobians; ``info["shooting_jacobian"]`` (..., 6, 6) is reused when
        the result warm-starts the next solve); ``residual`` is the last convergence measure; ``status`` a
        :class:`~ccrobot.statics.Status` (0 converged, 1 max_iterations, 2 non_finite,
        3 diverged, 6 no_equilibrium_on_load_path with ``load_fraction`` < 1, 7
        shooting_failed); ``info["base_unknowns"]`` is
        (..., 6) internal force [N] and moment [N m] at the base of beam 1;
        ``info["rims_from"]`` the load fraction whose shape the solve with the rims on started
        from (1.0: the rims-free equilibrium at the full load; < 1: the last level of the
        rims-free load path with every notch open; NaN: the rims never came on). Every field is
        filled (none NaN except cable points / tensions past each cable's last node).

    Examples
    --------
    >>> import ccrobot
    >>> from ccrobot.baselines.rod import solve_rod
    >>> robot = ccrobot.load_robot("single-linear")
    >>> res = solve_rod(robot, {"C1": 5.0})
    >>> bool(res.converged), res.tip_position[0] > 0
    (True, np.True_)
    """
    t = validate_tensions(tensions)
    if not (isinstance(tol, int | float) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r}: must be a number > 0")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter = {max_iter!r}: must be an integer >= 1")
    if isinstance(anderson, bool) or not isinstance(anderson, int) or not 0 <= anderson <= 20:
        raise ValueError(f"anderson = {anderson!r}: must be an integer in [0, 20]")
    if (
        contact is not None
        and not isinstance(contact, Contact)
        and not (isinstance(contact, tuple | list) and all(isinstance(c, Contact) for c in contact))
    ):
        raise ValueError(
            f"contact = {contact!r}: must be a ccrobot.Contact, a sequence of them, or None"
        )
    rm = rod_model(
        robot,
        material=material,
        theory=theory,
        steps_per_beam=steps_per_beam,
        web_radius=web_radius,
    )
    model = model_arrays(robot)
    batch_shape = t.shape[:-1]
    B = math.prod(batch_shape)
    # every per-case array the kernel takes is a fresh, writeable, C-ordered copy: numba types
    # a read-only array differently (np.ascontiguousarray of a broadcast is read-only for one
    # case and a writeable copy otherwise), which would compile the kernel twice
    tb = np.array(t.reshape(B, N_CABLES), dtype=float, order="C")
    try:
        unl = np.broadcast_to(np.asarray(unloading, dtype=bool), batch_shape).reshape(B).copy()
    except ValueError:
        raise ValueError(
            f"unloading has shape {np.shape(unloading)}: must broadcast to {batch_shape}"
        ) from None
    # a contact on a notch beam sits at its true arc length (its fraction xi of the notch,
    # as in the core model); on a ring, fixed in that ring
    er, el, ef, ex = external_load_slots(robot, model, batch_shape, contact, tip_force)
    er = np.array(np.broadcast_to(er, (B, *er.shape[1:])), dtype=np.int64, order="C")
    el = np.array(np.broadcast_to(el, (B, *el.shape[1:])), dtype=float, order="C")
    ef = np.array(np.broadcast_to(ef, (B, *ef.shape[1:])), dtype=float, order="C")
    ex = np.array(np.broadcast_to(ex, (B, *ex.shape[1:])), dtype=float, order="C")
    n = model.n_beams
    memory, T_prev = _previous_tensions(previous, model, batch_shape, B)
    T0 = _start_rings(x0, model.ring_pre, rm.beamp, batch_shape, B)
    R_ring = np.ascontiguousarray(T0[:, :, :3, :3])
    p_ring = np.ascontiguousarray(T0[:, :, :3, 3])
    nc, J = model.node_ring.shape
    x = np.zeros((B, 6))
    kmax = np.zeros((B, n))
    nm_tip = np.zeros((B, n, 6))
    rim = np.zeros((B, n, 3))
    P_node = np.zeros((B, nc, J, 3))
    u_span = np.zeros((B, nc, J, 3))
    L_span = np.zeros((B, nc, J))
    T_span = np.zeros((B, nc, J))
    codes = np.zeros((B, 4), dtype=np.int64)
    J_b, J_ok = _start_jacobians(x0, batch_shape, B)
    resid = np.zeros(B)
    fraction = np.ones(B)
    rims_from = np.empty(B)
    ring_ptr, rn_a, rn_j = ring_node_lists(model.node_ring, model.n_nodes, n)
    solve_batch(
        (tb, unl, memory, T_prev, er, el, ef, ex),
        K.Rod(rm.scale, rm.beamp, rm.material, rm.kirchhoff, model.ring_pre),
        K.Routing(ring_ptr, rn_a, rn_j, model.node_ring, model.node_local, model.n_nodes, model.mu),
        (float(tol), max_iter, anderson, NEWTON_STEPS_PER_UPDATE, 0, 0),
        bool(continuation),
        (R_ring, p_ring, x, kmax, nm_tip, rim),
        (P_node, u_span, L_span, T_span),
        (J_b, J_ok),
        codes,
        resid,
        fraction,
        rims_from,
    )
    info = {
        "robot": robot.name,
        "model": "rod",
        "material": material,
        "theory": theory,
        "steps_per_beam": steps_per_beam,
        "tol": tol,
        "memory": previous is not None,
        "jacobians": codes[:, 2].reshape(batch_shape),
        "shooting_passes": codes[:, 3].reshape(batch_shape),
        "rims_from": rims_from.reshape(batch_shape),
        "shooting_jacobian": np.where(J_ok[:, None, None] > 0, J_b, np.nan).reshape(
            *batch_shape, 6, 6
        ),
    }
    return rod_result(
        robot,
        model,
        rm,
        batch_shape,
        tb,
        (er, el, ef, ex),
        (R_ring, p_ring, x, kmax, nm_tip, rim),
        (P_node, u_span, L_span, T_span),
        (codes, resid, fraction),
        info,
    )
