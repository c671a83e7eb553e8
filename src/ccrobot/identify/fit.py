"""The fit: robot parameters from tracked tip poses, by robust trust-region least squares.

Residuals, per frame, in units of the tracker's noise: tip position (3) / ``position_sigma``
and tip axis (z of the tip frame, 3) / ``angle_sigma``; plus one residual (x - prior) /
sigma per regularised parameter (per-beam thickness). Each evaluation is one
:func:`~ccrobot.identify.sequence.solve_strokes` of every frame of every session on the
robot with those parameters (friction with memory, batch sweeps, no per-frame Python loop);
the Jacobian is by forward differences, one batch solve per parameter, warm-started from
the evaluation it perturbs. For the optimiser's steps the friction memory is frozen at that
evaluation's (each frame solved once with its predecessor's span tensions: one kernel call
per column; ``frozen_memory_jacobian``); the identifiability test at the prior and the
covariance at the end use the exact Jacobian (each column a full chain), so the reported
standard errors carry the memory's sensitivity too. ``scipy.optimize.least_squares`` (``trf``: trust region
reflective, bounds) with a robust loss (``soft_l1``, scale 3 sigma).

Identifiability, before the fit, at the prior: the data columns of the Jacobian, each scaled
to unit norm; a parameter with no effect on the data (column norm below 1e-6 of the largest),
or the largest member of the weakest singular direction while the smallest scaled singular
value is below ``collinearity`` (default 0.01: parameters whose effects agree to about
1 - 0.01**2 / 2 in correlation), is held at its prior and reported, and the test repeats on
the rest. After the fit: singular values, standard errors sqrt(diag(s^2 (J^T J)^-1)) with
s^2 the residual variance per degree of freedom (so model error that the noise model does not
explain widens them), and correlations.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ccrobot.identify.data import FitData
from ccrobot.identify.params import Parameter, apply_parameters, parameters_from_names
from ccrobot.identify.sequence import solve_strokes
from ccrobot.robot.description import Robot
from ccrobot.statics import Solver

__all__ = ["DEFAULT_PARAMETERS", "IdentifyResult", "identify", "predict"]

#: Parameters fitted when none are named.
DEFAULT_PARAMETERS = ("root_length", "thickness_odd", "thickness_even", "E_m", "eps_onset")
POSITION_SIGMA = 0.10e-3  # m, the tracker's RMS per axis (ccrobot.twin.sensors.TrackerSpec)
ANGLE_SIGMA = np.radians(1.0)  # rad: the tip axis errs ~1 deg by model error alone (see identify())
SOLVER_TOL = 1e-10
#: A fitted value within this fraction of its range from a bound is "on its bound" (the
#: trust region keeps iterates strictly inside: they stop a few 1e-9 short of it).
_ON_BOUND = 1e-6


@dataclass(frozen=True, eq=False)
class IdentifyResult:
    """What :func:`identify` found.

    Attributes
    ----------
    robot, prior : Robot
        The identified robot (fitted parameters set, held ones at the prior) and the start.
    parameters : list of Parameter
        Every parameter asked for.
    x, x_prior : (p,) fit variables at the end and at the start.
    fitted : (p,) bool; ``held`` maps a held parameter's name to the reason.
    standard_error : (p,) of the fitted variables (NaN for held ones).
    correlation : (q, q) among the fitted variables.
    singular_values : (q,) of the fitted Jacobian columns, each scaled to unit norm.
    converged : bool; ``message`` the optimiser's or the reason it did not converge.
    residual_stats : dict of before/after statistics (mm, deg).
    """

    robot: Robot
    prior: Robot
    parameters: list
    x: np.ndarray
    x_prior: np.ndarray
    fitted: np.ndarray
    held: dict
    standard_error: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    converged: bool
    message: str
    n_frames: int
    n_evaluations: int
    seconds: float
    residual_stats: dict
    sessions: tuple
    options: dict = field(default_factory=dict)

    def summary(self) -> list[dict]:
        """One dict per parameter: name, key, prior and value (file units), standard error
        (file units), fitted or held (and why), and whether a fitted value ended on a bound."""
        out = []
        for k, p in enumerate(self.parameters):
            v0, unit = p.physical(self.prior, self.x_prior[k])
            v, _ = p.physical(self.prior, self.x[k])
            se = self.standard_error[k]
            se_phys = p.physical(self.prior, se)[0] if np.isfinite(se) else float("nan")
            out.append(
                {
                    "name": p.name,
                    "key": p.key,
                    "unit": unit,
                    "prior": v0,
                    "value": v,
                    "standard_error": se_phys,
                    "fitted": bool(self.fitted[k]),
                    "held_because": self.held.get(p.name, ""),
                    # a fitted value on its bound: the standard error does not describe it
                    "at_bound": bool(self.fitted[k])
                    and not (
                        p.lower + _ON_BOUND * (p.upper - p.lower)
                        < self.x[k]
                        < p.upper - _ON_BOUND * (p.upper - p.lower)
                    ),
                }
            )
        return out


class _Model:
    """Residuals of one data set on robots with given fit variables (warm-started)."""

    def __init__(
        self,
        prior: Robot,
        params: list[Parameter],
        data: FitData,
        *,
        position_sigma: float,
        angle_sigma: float,
        log=None,
    ):
        self.prior, self.params, self.data = prior, params, data
        self.ps, self.asg = position_sigma, angle_sigma
        self.x0_state = None
        self.spans = None
        self.evaluations = 0
        self.frame_solves = 0
        self.log = log
        self.last_failed = 0
        self.last_settled = True

    def solve(self, x, *, keep: bool) -> object:
        robot = apply_parameters(self.prior, self.params, x)
        solver = Solver(robot, tol=SOLVER_TOL)
        d = self.data
        sol = solve_strokes(
            solver,
            d.tensions,
            start=d.start,
            tip_force=d.tip_force,
            unloading=d.unloading,
            x0=self.x0_state,
            spans0=self.spans,
        )
        self.evaluations += 1
        self.frame_solves += sol.frame_solves
        if keep:
            ok = np.asarray(sol.status) == 0
            if self.x0_state is None or ok.all():
                self.x0_state, self.spans = sol.state, sol.span_tensions
            else:
                # a frame that did not solve keeps its last good state and span tensions: its
                # failed ones would be the next evaluation's warm start, and a trial step into
                # a region where frames fail would then fail every later evaluation too
                k = ok[:, None, None]
                self.x0_state = np.where(k, sol.state, self.x0_state)
                self.spans = np.where(k, sol.span_tensions, self.spans)
            self.last_failed = int(np.sum(~ok))
            self.last_settled = sol.settled
        return sol

    def solve_frozen(self, x) -> np.ndarray:
        """Tip poses (n, 4, 4) at ``x`` with every frame's friction memory frozen at the last
        kept solution's (its predecessor's span tensions): one batch solve, no sweeps. At the
        kept solution's own ``x`` this is that solution (a fixed point of the chain); nearby,
        it leaves out only the memory's own sensitivity to the parameters."""
        robot = apply_parameters(self.prior, self.params, x)
        d = self.data
        prev = np.empty_like(self.spans)
        prev[1:] = self.spans[:-1]
        prev[d.start] = np.nan  # the first frame of each stroke: the loading law, no memory
        res = Solver(robot, tol=SOLVER_TOL).solve(
            d.tensions, tip_force=d.tip_force, previous=prev, x0=self.x0_state
        )
        self.evaluations += 1
        self.frame_solves += d.n
        return np.asarray(res.tip_pose)

    def data_residuals(self, tip_pose: np.ndarray) -> np.ndarray:
        T = self.data.T_meas
        dp = (tip_pose[:, :3, 3] - T[:, :3, 3]) / self.ps
        dz = (tip_pose[:, :3, 2] - T[:, :3, 2]) / self.asg
        return np.concatenate([dp, dz], axis=1).ravel()

    def prior_residuals(self, x, idx) -> np.ndarray:
        rows = [
            (x[j] - p.prior) / p.prior_sigma
            for j, p in zip(idx, (self.params[i] for i in idx), strict=True)
            if p.prior_sigma is not None
        ]
        return np.array(rows, dtype=float)


def _start_values(start, names: list[str], x_prior: np.ndarray) -> np.ndarray:
    """The fit variables where the optimiser starts (``identify``'s ``start``)."""
    x = np.array(x_prior, dtype=float)
    if start is None:
        return x
    if not hasattr(start, "items"):
        raise ValueError(f"start = {start!r}: must map parameter names to values")
    for k, v in start.items():
        if k not in names:
            raise ValueError(f"start: unknown parameter {k!r}; fitted here: {names}")
        if isinstance(v, bool) or not isinstance(v, int | float | np.number) or not np.isfinite(v):
            raise ValueError(f"start[{k!r}] = {v!r}: must be a finite number")
        x[names.index(k)] = float(v)
    return x


def _full(x_free, free, x_all):
    x = np.array(x_all, dtype=float)
    x[free] = x_free
    return x


def _jacobian(model: _Model, x: np.ndarray, cols, base_tip: np.ndarray, frozen: bool) -> np.ndarray:
    """Forward-difference data Jacobian (m, len(cols)): one batch solve per column, stepping
    inward at an upper bound; ``frozen``: the friction memory of the kept solution held
    (:meth:`_Model.solve_frozen`), else every column a full chain (:func:`solve_strokes`)."""
    r0 = model.data_residuals(base_tip)
    J = np.empty((r0.size, len(cols)))
    for c, i in enumerate(cols):
        p = model.params[i]
        h = p.step if x[i] + p.step <= p.upper else -p.step
        xp = x.copy()
        xp[i] += h
        tip = model.solve_frozen(xp) if frozen else model.solve(xp, keep=False).tip_pose
        J[:, c] = (model.data_residuals(tip) - r0) / h
    return J


def _hold_collinear(J: np.ndarray, names: list[str], threshold: float) -> dict:
    """Names to hold (and why) so that the unit-scaled columns of ``J`` keep their smallest
    singular value at or above ``threshold``."""
    held = {}
    keep = list(range(J.shape[1]))
    norms = np.linalg.norm(J, axis=0)
    top = norms.max() if norms.size else 0.0
    for k in list(keep):
        if not norms[k] > 1e-6 * top:
            held[names[k]] = "no effect on the recorded tip poses (Jacobian column ~ 0)"
            keep.remove(k)
    while len(keep) > 1:
        Jn = J[:, keep] / norms[keep]
        _, s, vt = np.linalg.svd(Jn, full_matrices=False)
        if s[-1] >= threshold:
            break
        v = vt[-1]
        worst = keep[int(np.argmax(np.abs(v)))]
        partners = [
            names[keep[j]]
            for j in np.argsort(-np.abs(v))[:3]
            if keep[j] != worst and abs(v[j]) > 0.2
        ]
        held[names[worst]] = (
            f"not separable from {', '.join(partners) or 'the others'} "
            f"(scaled singular value {s[-1]:.2g} < {threshold})"
        )
        keep.remove(worst)
    return held


def _stats(tip: np.ndarray, T: np.ndarray) -> dict:
    dp = np.linalg.norm(tip[:, :3, 3] - T[:, :3, 3], axis=1) * 1e3
    c = np.clip(np.sum(tip[:, :3, 2] * T[:, :3, 2], axis=1), -1, 1)
    ang = np.degrees(np.arccos(c))
    return {
        "pos_mean_mm": float(dp.mean()),
        "pos_max_mm": float(dp.max()),
        "pos_rms_mm": float(np.sqrt(np.mean(dp**2))),
        "angle_mean_deg": float(ang.mean()),
        "angle_max_deg": float(ang.max()),
    }


def predict(robot: Robot, data: FitData):
    """Tip poses (n, 4, 4) and status (n,) of ``robot`` over ``data``'s frames (friction with
    memory, :func:`solve_strokes`)."""
    sol = solve_strokes(
        Solver(robot, tol=SOLVER_TOL),
        data.tensions,
        start=data.start,
        tip_force=data.tip_force,
        unloading=data.unloading,
    )
    return sol.tip_pose, sol.status


def solves_note(total: int, n_cost: int, n_free: int, max_evaluations: int) -> str:
    """Why a fit made more batch solves than its evaluation budget, in words.

    >>> solves_note(65, 13, 3, 40)
    '13 residual evaluations by the optimiser (its budget, max_evaluations = 40, counts only these) and 52 more: the prior, the identifiability check, the finite-difference Jacobians (a solve per fitted parameter, 3, each) and the covariance at the result'
    """
    return (
        f"{n_cost} residual evaluations by the optimiser (its budget, max_evaluations = "
        f"{max_evaluations}, counts only these) and {total - n_cost} more: the prior, the "
        f"identifiability check, the finite-difference Jacobians (a solve per fitted "
        f"parameter, {n_free}, each) and the covariance at the result"
    )


def identify(
    prior: Robot,
    data: FitData,
    parameters=DEFAULT_PARAMETERS,
    *,
    position_sigma: float = POSITION_SIGMA,
    angle_sigma: float = ANGLE_SIGMA,
    loss: str = "soft_l1",
    f_scale: float = 3.0,
    collinearity: float = 0.01,
    max_evaluations: int = 40,
    frozen_memory_jacobian: bool = True,
    start=None,
    log=None,
    progress=None,
) -> IdentifyResult:
    """Fit ``parameters`` (names, :func:`~ccrobot.identify.params.parameters_from_names`) of
    ``prior`` to ``data`` (:func:`~ccrobot.identify.data.fit_data_from_sessions`).

    ``start``: where the optimiser starts, a mapping from parameter names to fit-variable
    values (clipped into the bounds; names left out, and held parameters, start at the prior;
    ``options["start"]`` records where it did start); None: the prior.
    The prior still regularises, decides what is held (held parameters stay at it) and warm
    starts the first solve (:func:`~ccrobot.identify.multistart.identify_multistart`).
    ``log(line)`` gets the steps; ``progress(done, max_evaluations)`` after each residual
    evaluation (then ``log`` does not get a line per evaluation).

    Never raises for a fit that does not converge: ``converged`` is False and ``message``
    says why (the optimiser's budget spent, frames whose solve failed at the end, memory not
    settled); ValueError for bad parameters or options."""
    from scipy.optimize import least_squares

    for name, v in (
        ("position_sigma", position_sigma),
        ("angle_sigma", angle_sigma),
        ("f_scale", f_scale),
        ("collinearity", collinearity),
    ):
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r}: must be a number > 0")
    if not (isinstance(max_evaluations, int) and max_evaluations >= 2):
        raise ValueError(f"max_evaluations = {max_evaluations!r}: must be an integer >= 2")
    t0 = time.perf_counter()
    params = parameters_from_names(prior, parameters)
    names = [p.name for p in params]
    x_prior = np.array([p.prior for p in params])
    x_start = _start_values(start, names, x_prior)
    say = log or (lambda *_: None)
    model = _Model(prior, params, data, position_sigma=position_sigma, angle_sigma=angle_sigma)
    base = model.solve(x_prior, keep=True)
    before = _stats(base.tip_pose, data.T_meas)
    say(
        f"prior: {data.n} frames, mean tip error {before['pos_mean_mm']:.3f} mm; "
        f"identifiability of {len(params)} parameters"
    )
    unreg = [i for i, p in enumerate(params) if p.prior_sigma is None]
    J0 = _jacobian(model, x_prior, unreg, base.tip_pose, False)  # exact: the memory too
    held = _hold_collinear(J0, [names[i] for i in unreg], collinearity)
    for h, why in held.items():
        say(f"  held at prior: {h}: {why}")
    free = np.array([p.name not in held for p in params])
    x_start[~free] = x_prior[~free]  # a held parameter stays at its prior, wherever asked
    x_start = np.clip(x_start, [p.lower for p in params], [p.upper for p in params])
    idx = np.flatnonzero(free)
    n_res = data.n * 6 + sum(params[i].prior_sigma is not None for i in idx)
    if n_res <= len(idx):
        raise ValueError(
            f"{data.n} frames give {n_res} residuals for {len(idx)} parameters: too few frames"
        )
    cache: dict = {"n_cost": 0}

    def fun(xf):
        x = _full(xf, free, x_prior)
        sol = model.solve(x, keep=True)
        cache["x"], cache["tip"] = x.copy(), sol.tip_pose
        cache["n_cost"] += 1
        r = np.concatenate([model.data_residuals(sol.tip_pose), model.prior_residuals(x, idx)])
        if progress is not None:
            progress(min(cache["n_cost"], max_evaluations), max_evaluations)
        else:
            say(f"  evaluation {model.evaluations}: cost {0.5 * float(r @ r):.6g}")
        return r

    def jac(xf, frozen=frozen_memory_jacobian):
        x = _full(xf, free, x_prior)
        if "x" not in cache or not np.array_equal(cache["x"], x):
            fun(xf)
        Jd = _jacobian(model, x, idx, cache["tip"], frozen)
        reg = [j for j in range(len(idx)) if params[idx[j]].prior_sigma is not None]
        Jp = np.zeros((len(reg), len(idx)))
        for r_, j in enumerate(reg):
            Jp[r_, j] = 1.0 / params[idx[j]].prior_sigma
        return np.vstack([Jd, Jp])

    lo = np.array([params[i].lower for i in idx])
    hi = np.array([params[i].upper for i in idx])
    xs = x_start[idx]
    res = least_squares(
        fun,
        xs,
        jac=jac,
        bounds=(lo, hi),
        method="trf",
        loss=loss,
        f_scale=f_scale,
        x_scale="jac",
        max_nfev=max_evaluations,
        xtol=1e-6,
        ftol=1e-6,
        gtol=1e-8,
    )
    n_opt = cache["n_cost"]
    x = _full(res.x, free, x_prior)
    after = None
    # the covariance from the exact Jacobian (each column a full chain) at the solution
    r_end = fun(res.x)
    J = jac(res.x, frozen=False)
    dof = max(len(r_end) - len(idx), 1)
    s2 = float(r_end @ r_end) / dof
    se = np.full(len(params), np.nan)
    corr = np.eye(len(idx))
    sv = np.array([])
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        se[idx] = np.sqrt(np.clip(np.diag(cov), 0, None))
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        corr = cov / np.outer(d, d)
        sv = np.linalg.svd(J / np.linalg.norm(J, axis=0), compute_uv=False)
    except np.linalg.LinAlgError:
        pass
    after = _stats(cache["tip"], data.T_meas)
    failed = model.last_failed
    converged = bool(res.status > 0) and failed == 0 and model.last_settled
    if res.status <= 0:
        msg = f"the optimiser did not converge: {res.message}"
    elif failed:
        msg = f"{failed} of {data.n} frames did not solve on the identified robot"
    elif not model.last_settled:
        msg = "the friction memory did not settle on the identified robot"
    else:
        msg = str(res.message)
    robot = apply_parameters(prior, params, x)
    say(
        f"identified: mean tip error {before['pos_mean_mm']:.3f} -> "
        f"{after['pos_mean_mm']:.3f} mm, {model.evaluations} batch solves "
        f"({solves_note(model.evaluations, n_opt, len(idx), max_evaluations)}), "
        f"{time.perf_counter() - t0:.1f} s"
    )
    return IdentifyResult(
        robot=robot,
        prior=prior,
        parameters=params,
        x=x,
        x_prior=x_prior,
        fitted=free,
        held=held,
        standard_error=se,
        correlation=corr,
        singular_values=sv,
        converged=converged,
        message=msg,
        n_frames=data.n,
        n_evaluations=model.evaluations,
        seconds=time.perf_counter() - t0,
        residual_stats={
            "before": before,
            "after": after,
            "residual_sigma": float(np.sqrt(s2)),
            "cost": float(res.cost),  # the robust loss at the end (the fits' common yardstick)
            "frame_solves": model.frame_solves,
            "optimizer_status": int(res.status),
            "n_failed_frames": failed,
        },
        sessions=data.names,
        options={
            "loss": loss,
            "f_scale": f_scale,
            "position_sigma_mm": position_sigma * 1e3,
            "angle_sigma_deg": float(np.degrees(angle_sigma)),
            "collinearity": collinearity,
            "max_evaluations": max_evaluations,
            "frozen_memory_jacobian": frozen_memory_jacobian,
            "start": {n: float(v) for n, v in zip(names, x_start, strict=True)},
        },
    )
