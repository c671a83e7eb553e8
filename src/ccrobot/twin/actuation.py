"""Actuation space: capstan travel <-> cable tensions, with pretension and cable elasticity.

Four capstans; capstan k winds cable C_k in (upper post) and pays C_{k+4} out (lower post) by
the same length: cable displacement ``u = [t1, t2, t3, t4, -t1, -t2, -t3, -t4]`` for capstan
travel ``t`` (positive: C_k pulled in). Each cable is an elastic string from its capstan to the
robot's base entry (free length ``free_length``, axial stiffness ``EA``, plus a lumped drive
compliance: the compliant motor bracket, capstan and rope bedding-in), then runs through the
robot along the model's path, where each span stretches by its own tension.

Compatibility of cable a (taut): the pulled-in length equals the shortening of its path plus
the change of its stretch, measured from home (travel 0, every cable at the pretension
``T_pre``, robot straight)::

    u_a = -(l_a(T) - l_a(T_home)) + (e_a(T) - e_a(T_home)),
    e_a(T) = T_a0 (free_length / EA + compliance) + sum_j T_aj L_aj / EA

``l_a`` the path length in the robot, ``T_a0`` the proximal tension, ``T_aj``, ``L_aj`` the
robot spans. A cable with a commanded ``u_a`` below the value it needs at ``T_a = 0`` is slack
(tension 0). :func:`displacement_from_tensions` evaluates the right side (tensions -> cable
displacement); :func:`solve_actuation` inverts it (displacement -> tensions and shape) by a
projected Newton iteration whose Jacobian comes from the core model (finite differences), so
it works for any solver, the rod included.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ccrobot.baselines import solve_model
from ccrobot.robot.description import Robot
from ccrobot.statics import StaticsResult

Solver = Callable[..., StaticsResult]


@dataclass(frozen=True)
class Drive:
    """Capstan drive and cables (SI).

    Attributes
    ----------
    pretension : float
        Tension of every cable at home [N].
    cable_diameter : float
        Nominal cable diameter [m] (0.27 mm, a 7x7 steel rope).
    cable_modulus : float
        Effective Young's modulus of the rope on its nominal section [Pa] (a 7x7 rope is
        softer than solid steel: fill factor and lay; 100 GPa assumed).
    free_length : float
        Cable length from the capstan to the robot's base entry [m] (instrument shaft).
    compliance : float
        Lumped drive compliance per cable [m/N]: compliant motor bracket, capstan, rope
        bedding-in; chosen so that the tops of the paper's 3.2 mm strokes stay inside the
        presets' operating range: pulled cables at or below 9.5 N (segment A) and 4.3 N
        (segment B), the core model under the strain limit at the top tensions (docs/twin.md).
    """

    pretension: float = 0.3
    cable_diameter: float = 0.27e-3
    cable_modulus: float = 100e9
    free_length: float = 0.30
    compliance: float = 0.41e-3

    def __post_init__(self) -> None:
        for name in ("pretension", "cable_diameter", "cable_modulus", "free_length"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"Drive.{name} = {v!r}: must be a finite number > 0")
        if not (math.isfinite(self.compliance) and self.compliance >= 0):
            raise ValueError(f"Drive.compliance = {self.compliance!r}: must be >= 0 m/N")

    @property
    def EA(self) -> float:
        """Axial stiffness of a cable [N]."""
        return self.cable_modulus * math.pi / 4 * self.cable_diameter**2

    @property
    def proximal_compliance(self) -> float:
        """Capstan-to-base compliance of one cable [m/N]."""
        return self.free_length / self.EA + self.compliance


def cable_displacement_from_travel(travel: Any) -> np.ndarray:
    """Cable displacements (..., 8) [m] (positive: pulled in) from capstan travel (..., 4) [m]."""
    t = np.asarray(travel, dtype=float)
    if t.ndim == 0 or t.shape[-1] != 4 or not np.all(np.isfinite(t)):
        raise ValueError(f"capstan travel has shape {t.shape}: must be (..., 4) finite metres")
    return np.concatenate([t, -t], axis=-1)


def model_solver(name: str = "tbcm", **kw: Any) -> Solver:
    """A solver ``f(robot, tensions, x0=..., **load)`` for a model of the registry."""

    def f(robot: Robot, tensions: Any, **load: Any) -> StaticsResult:
        return solve_model(name, robot, tensions, **kw, **load)

    return f


def _span_stretch(result: StaticsResult, EA: float) -> np.ndarray:
    """sum_j T_j L_j / EA over the robot spans of each cable, (..., 8) [m]."""
    L = np.linalg.norm(np.diff(result.cable_points, axis=-2), axis=-1)
    return np.nansum(result.span_tensions * L, axis=-1) / EA


def stretch_from_result(result: StaticsResult, tensions: Any, drive: Drive) -> np.ndarray:
    """Total elastic elongation of each cable (..., 8) [m] for a solved state."""
    t = np.asarray(tensions, dtype=float)
    return t * drive.proximal_compliance + _span_stretch(result, drive.EA)


@dataclass(frozen=True)
class Home:
    """The reference state (travel 0, pretension, straight): path lengths and stretch [m]."""

    cable_lengths: np.ndarray
    stretch: np.ndarray


def home_state(robot: Robot, drive: Drive, solver: Solver | None = None, **load: Any) -> Home:
    """Home of ``robot``: every cable at ``drive.pretension``, no external load."""
    solver = solver or model_solver("tbcm")
    t = np.full(8, drive.pretension)
    res = solver(robot, t, **load)
    return Home(np.asarray(res.cable_lengths), stretch_from_result(res, t, drive))


def displacement_from_tensions(
    robot: Robot,
    tensions: Any,
    drive: Drive | None = None,
    *,
    solver: Solver | None = None,
    home: Home | None = None,
    result: StaticsResult | None = None,
    **load: Any,
) -> tuple[np.ndarray, StaticsResult]:
    """Cable displacements (..., 8) [m] that hold the robot at proximal ``tensions``.

    Parameters
    ----------
    robot : Robot
    tensions : array_like, shape (..., 8)
        Proximal tensions [N].
    drive : Drive, optional
    solver : callable, optional
        Static model (default the core TBCM); ``model_solver("crm_sm")`` or a truth's
        ``solve`` work the same.
    home : Home, optional
        Reference state (computed when omitted).
    result : StaticsResult, optional
        An already solved state at ``tensions`` (skips the solve).
    **load
        ``tip_force``, ``unloading``, ``contact``, ``x0`` for the solver.

    Returns
    -------
    u : ndarray, shape (..., 8)
        Cable displacement at the capstan, positive pulled in [m]. For a slack cable (0 N)
        it is the largest displacement at which the cable is still slack.
    result : StaticsResult
    """
    drive = drive or Drive()
    solver = solver or model_solver("tbcm")
    home = home or home_state(robot, drive, solver)
    t = np.asarray(tensions, dtype=float)
    res = result if result is not None else solver(robot, t, **load)
    u = (
        -(res.cable_lengths - home.cable_lengths)
        + stretch_from_result(res, t, drive)
        - home.stretch
    )
    return u, res


@dataclass(frozen=True, eq=False)
class ActuationResult:
    """Result of :func:`solve_actuation` (one case).

    Attributes
    ----------
    tensions : (8,) proximal tensions [N];  displacement : (8,) commanded cable displacement
    [m];  residual : (8,) commanded minus achieved displacement of taut cables [m];
    statics : the StaticsResult at ``tensions``;  converged : bool;  iterations : int
    (Newton steps);  slack : (8,) bool.
    """

    tensions: np.ndarray
    displacement: np.ndarray
    residual: np.ndarray
    statics: StaticsResult
    converged: bool
    iterations: int
    slack: np.ndarray


def _jacobian(robot, t, drive, home, load, res0, step=0.02):
    """d u / d T (8x8) [m/N] by forward differences of the core TBCM; None when the core does
    not converge there (with either friction direction). A preconditioner only: the paper's
    friction law in the commanded direction, also when the solver has memory (``previous``)."""
    kw = {k: v for k, v in load.items() if k not in ("x0", "previous")}
    for unl in (kw.get("unloading", False), False):
        kw["unloading"] = unl
        u0, r0 = displacement_from_tensions(robot, t, drive, home=home, **kw)
        tb = t[None, :] + step * np.eye(8)
        ub, rb = displacement_from_tensions(robot, tb, drive, home=home, x0=r0.state, **kw)
        if bool(r0.converged) and bool(np.all(rb.converged)):
            return (ub - u0[None, :]).T / step
    return None


def _straight_jacobian(robot, drive):
    """Rough du/dT for a cable alone: drive compliance plus a pure-moment bend of the robot."""
    r = robot.cables.pitch_radius
    k = sum(
        s.n_beams * s.beam_height / (robot.material.E * s.beam_depth * s.beam_thickness**3 / 12)
        for s in robot.segments
    )
    return np.eye(8) * (drive.proximal_compliance + r * r * k)


def solve_actuation(
    robot: Robot,
    displacement: Any,
    drive: Drive | None = None,
    *,
    solver: Solver | None = None,
    home: Home | None = None,
    t0: Any = None,
    x0: StaticsResult | None = None,
    tol: float = 1e-6,
    max_iter: int = 40,
    max_step: float = 1.0,
    **load: Any,
) -> ActuationResult:
    """Tensions and shape for commanded cable displacements (one case).

    Parameters
    ----------
    robot : Robot
    displacement : array_like, shape (8,)
        Cable displacement at each capstan, positive pulled in [m] (see
        :func:`cable_displacement_from_travel`).
    drive, solver, home
        As in :func:`displacement_from_tensions`.
    t0 : array_like, shape (8,), optional
        Starting tensions [N] (default the pretension); x0 a warm start for the solver.
    tol : float
        Stop when every taut cable's displacement error is below ``tol`` [m] (default 1 um,
        the encoder resolution) and no slack
        cable would be taut.
    max_iter : int
    max_step : float
        Largest tension change of one Newton step [N] (a trust region).
    **load
        ``tip_force``, ``unloading``, ``contact``, ``previous`` (friction with memory: the
        state at the previous instant) for the solver.

    Notes
    -----
    Projected Newton on the taut set: T <- max(0, T + J^-1 (u - u(T))), J = du/dT from the
    core TBCM on the same robot (recomputed when the taut set changes or a step reduces the
    error less than 3x); a step that increases the error is halved (backtracking). With
    another solver (the rod) J is an approximation and the iteration converges linearly.
    """
    drive = drive or Drive()
    solver = solver or model_solver("tbcm")
    home = home or home_state(robot, drive, solver)
    u_cmd = np.asarray(displacement, dtype=float)
    if u_cmd.shape != (8,) or not np.all(np.isfinite(u_cmd)):
        raise ValueError(f"displacement has shape {u_cmd.shape}: must be (8,) finite metres")
    t = np.full(8, drive.pretension) if t0 is None else np.array(t0, dtype=float)
    res, ws = x0, x0  # ws: last converged state (warm start)
    J = None
    taut_J = None
    converged = False
    r_prev = np.inf
    t_prev = None
    n_iter = 0
    for it in range(1, max_iter + 1):
        n_iter = it
        u, res = displacement_from_tensions(
            robot, t, drive, solver=solver, home=home, x0=ws, **load
        )
        if bool(res.converged):
            ws = res
        r = u_cmd - u
        taut = (t > 0) | (r > 0)
        if bool(res.converged) and np.all(np.abs(r[taut]) < tol) and np.all(r[~taut] <= tol):
            converged = True
            break
        r_norm = float(np.max(np.abs(np.where(taut, r, 0.0)))) if res.converged else np.inf
        if t_prev is not None and r_norm >= r_prev and np.max(np.abs(t - t_prev)) > 1e-6:
            t = t_prev + 0.5 * (t - t_prev)  # backtrack: the step made it worse
            continue
        if J is None or np.any(taut != taut_J) or r_norm > 0.3 * r_prev:
            J_new = _jacobian(robot, t, drive, home, load, ws)
            if J_new is not None or J is None:  # fallback: the drive and a straight robot
                J = J_new if J_new is not None else _straight_jacobian(robot, drive)
            taut_J = taut
        r_prev, t_prev = r_norm, t.copy()
        dt = np.zeros(8)
        idx = np.flatnonzero(taut)
        if idx.size:
            dt[idx] = np.linalg.solve(J[np.ix_(idx, idx)], r[idx])
        big = np.max(np.abs(dt))
        if big > max_step:  # trust region: Newton from a far start can flip the bend
            dt *= max_step / big
        t = np.maximum(t + dt, 0.0)
    slack = t <= 0
    r = np.where(slack, 0.0, u_cmd - u)
    return ActuationResult(t, u_cmd, r, res, converged, n_iter, slack)
