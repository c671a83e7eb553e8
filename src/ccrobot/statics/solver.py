"""The forward model: :class:`Solver` (reusable, owns its compiled buffers) and :func:`solve`.

``Solver(robot).solve(tensions)`` takes cable tensions of shape ``(..., 8)`` (C1..C8, newtons)
and returns a :class:`~ccrobot.statics.StaticsResult` whose arrays have leading shape ``...``;
a single solve is the ``()`` case. All inputs and outputs are SI, in the robot base frame
unless stated. :func:`solve` is the one-call convenience wrapper: it takes its Solver from a
small cache keyed on the robot's value and the options (:func:`solver_for`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from ccrobot.beams.tbcm import VARIANTS
from ccrobot.robot.description import N_CABLES, Robot
from ccrobot.statics import _entry, _layout, _packing, _views
from ccrobot.statics._candidates import pack_candidates
from ccrobot.statics._parallel import solve_parallel
from ccrobot.statics.jacobian import Jacobian, jacobian
from ccrobot.statics.loads import (
    NO_EXTERNAL_SLOTS,
    Contact,
    check_flag,
    contact_radius,
    is_number,
    site_parts,
)
from ccrobot.statics.model import ModelArrays, model_arrays_from_robot
from ccrobot.statics.result import StaticsResult

#: Default stopping tolerance (model.md section 6): over the presets' working and large-
#: deflection ranges (2,000 seeded cases each, tests/statics/test_default_tolerance.py) the tip
#: then lies within 0.0017 um and 7.5e-8 rad, the base force within 2.7e-8 N, of the answer at
#: 1e-14: four to five decades below the simulated sensors' noise.
DEFAULT_TOL = 1e-8


#: Largest iteration budget (the options are a float64 array in the kernel: larger counts
#: would not survive the conversion; a solve that needs more does not converge anyway).
MAX_ITER = 10**6


def _check_options(beam: str, tol: float, max_iter: int, anderson: int, max_beam_angle: float
                   ) -> int:
    """The beam variant code; ValueError naming the option if one is out of range."""
    try:
        variant = VARIANTS[beam]
    except (KeyError, TypeError):
        raise ValueError(f"beam = {beam!r}: must be one of {', '.join(VARIANTS)}") from None
    if not is_number(tol) or not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r}: must be a number > 0")
    if isinstance(max_iter, bool | np.bool_) or not isinstance(max_iter, numbers.Integral) or (
            not 1 <= max_iter <= MAX_ITER):
        raise ValueError(f"max_iter = {max_iter!r}: must be an integer in [1, {MAX_ITER}]")
    if isinstance(anderson, bool) or not isinstance(anderson, int) or not 0 <= anderson <= 20:
        raise ValueError(f"anderson = {anderson!r}: must be an integer in [0, 20]")
    if isinstance(max_beam_angle, bool) or not isinstance(max_beam_angle, int | float) or not (
            0 < max_beam_angle <= math.pi):
        raise ValueError(f"max_beam_angle = {max_beam_angle!r}: must lie in (0, pi] rad")
    return variant


class Solver:
    """The static model of one robot with fixed options, ready to solve many load cases.

    Building a Solver flattens the robot into the kernel's buffers once
    (:class:`~ccrobot.statics.model.ModelArrays`, then the flat layout of
    :mod:`ccrobot.statics._layout`); every :meth:`solve` / :meth:`evaluate` reuses them.

    Parameters
    ----------
    robot : Robot
        From :func:`ccrobot.load_robot`.
    beam : {"tbcm", "tbcm_h", "tbcm_e", "bcm", "eb"}
        Beam model: TBCM (Haringx/Reissner-consistent shear, default), TBCM with Engesser
        shear, Awtar's BCM (no shear) or the linear Euler-Bernoulli beam.
    tol : float
        Stop when max |g(x) - x| < tol (theta in rad; r and z over the beam length); default
        ``DEFAULT_TOL`` = 1e-8 (model.md 6: the tip then moves <= 0.0017 um from the fully
        converged answer).
    max_iter : int
        Cap on fixed-point map evaluations per attempt (a direct attempt, then at most 96
        load steps when ``continuation`` is on, :mod:`ccrobot.numerics.continuation`);
        ``iterations`` reports them all.
    anderson : int
        Anderson acceleration depth (0: plain fixed-point iteration).
    max_beam_angle : float
        A beam rotation beyond this [rad] ends the attempt with status BEAM_ANGLE_LIMIT (the
        beam model is far outside its validity there).
    continuation : bool
        When the direct solve fails, apply the load in steps (scaled by lambda in (0, 1]),
        each warm-started from the previous equilibrium; the status is that of the full load
        (NO_EQUILIBRIUM_ON_LOAD_PATH, with ``load_fraction`` < 1, if it is not reached).
    full_output : bool
        False leaves out the memory-heavy outputs (``T_base_beam_base``, ``T_base_beam_tip``,
        ``cable_points``, ``span_tensions`` are then None): ~14 kB less per load case.
    memory_budget : float, optional
        Most bytes the buffers of one call may take (inputs and outputs, about 18 kB per
        load case on ``dual`` with full output); a larger batch is refused with a
        ValueError before anything is allocated. Default: half the memory available when
        the batch is solved.

    Examples
    --------
    >>> import numpy as np, ccrobot
    >>> solver = ccrobot.Solver(ccrobot.load_robot("single"))
    >>> s = np.linspace(0.005, 0.02, 4)                      # 4 candidate contact points [m]
    >>> res = solver.solve({"C1": 3.0}, contacts=ccrobot.Contact([0, 0, -0.05], s=s))
    >>> res.tip_position.shape, bool(res.converged.all())    # one call, one result each
    ((4, 3), True)
    """

    def __init__(self, robot: Robot, *, beam: str = "tbcm", tol: float = DEFAULT_TOL,
                 max_iter: int = 200, anderson: int = 3, max_beam_angle: float = 1.0,
                 continuation: bool = True, full_output: bool = True,
                 memory_budget: float | None = None) -> None:
        if not isinstance(robot, Robot):
            raise ValueError(f"robot = {robot!r}: must be a ccrobot.Robot")
        if memory_budget is not None and not (is_number(memory_budget) and memory_budget > 0):
            raise ValueError(f"memory_budget = {memory_budget!r}: must be None or a number of "
                             "bytes > 0")
        self.memory_budget = memory_budget
        variant = _check_options(beam, tol, max_iter, anderson, max_beam_angle)
        continuation = check_flag("continuation", continuation)
        full_output = check_flag("full_output", full_output)
        tol, max_iter = float(tol), int(max_iter)
        self.robot = robot
        self.beam = beam
        self.variant = variant
        self.tol = tol
        self.full_output = bool(full_output)
        self.model: ModelArrays = model_arrays_from_robot(robot)
        m = self.model
        self.n_beams = m.n_beams
        self._nc, self._J = m.node_ring.shape
        self._fmodel, self._imodel = _layout.pack_model(m)
        opts = np.empty(_layout.N_OPTS)
        opts[_layout.OPT_VARIANT] = variant
        opts[_layout.OPT_TOL] = tol
        opts[_layout.OPT_MAX_ITER] = max_iter
        opts[_layout.OPT_ANDERSON] = anderson
        opts[_layout.OPT_MAX_ANGLE] = max_beam_angle
        opts[_layout.OPT_CONTINUATION] = 1.0 if continuation else 0.0
        opts[_layout.OPT_FULL_OUTPUT] = 1.0 if full_output else 0.0
        self._opts = opts
        self.options = dict(beam=beam, tol=tol, max_iter=max_iter, anderson=anderson,
                            max_beam_angle=max_beam_angle, continuation=bool(continuation))
        # one loading case from straight with no external load and zero tensions
        self._no_memory = np.full((self._nc, self._J - 1), np.nan)
        self._template = _layout.pack_inputs(1, m.n_beams, self._J, np.zeros((1, self._nc)),
                                             _layout.FRICTION_LOADING, NO_EXTERNAL_SLOTS,
                                             self._no_memory, m.straight_state)
        self._out_size = _layout.output_buffer(1, m.n_beams, self._J, self._nc,
                                               self.full_output).size
        self._info = {"robot": robot.name, "beam": beam, "method": "fast", "tol": tol}
        self._strain_limit = robot.material.strain_limit
        self._slices: dict[tuple, tuple] = {}
        # offsets of the external-load blocks in a one-case input buffer
        starts = self._imodel[_layout.H_IN:_layout.H_OUT_FULL]
        self._ext_offsets = tuple(int(starts[k]) for k in (
            _layout.I_EXT_RING, _layout.I_EXT_LOCAL, _layout.I_EXT_FORCE, _layout.I_EXT_XI))
        self._x0_offset = int(starts[_layout.I_X0])

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"Solver({self.robot.name!r}, {opts}, full_output={self.full_output})"

    def solve(self, tensions: Any, *, contacts: Contact | Sequence[Contact] | None = None,
              tip_force: Any = None, unloading: Any = False, x0: Any = None,
              parallel: bool | None = None, previous: Any = None) -> StaticsResult:
        """Static shape under cable tensions (and optional contacts / tip load).

        Parameters
        ----------
        tensions : array_like, shape (..., 8), or dict
            Proximal tension T_{C_a,0} of cables C1..C8 at the base entry [N], >= 0; a dict
            like ``{"C1": 5.0}`` gives one load case (missing cables 0 N).
        contacts : Contact or sequence of Contact, optional
            External point force(s) (at most ``MAX_CONTACTS`` = 4); each loads only the beams
            proximal to its point. Force, ``s`` and ``theta`` may differ per load case:
            arrays broadcast against the tensions' batch shape, and the batch shape of the
            result is the broadcast of all of them (tensions (8,) with ``s`` (40,): 40 cases
            in one call).
        tip_force : array_like, shape (..., 3), optional
            Dead force at the tip frame origin, base frame [N] (e.g. a tip weight).
        unloading : bool or array_like of bool, shape (...)
            Friction direction: False for loading (cables being pulled in, tension decays
            distally, T0 exp(-mu S)); True for unloading (T0 exp(+mu S)).
        x0 : StaticsResult or array_like (..., N, 3), optional
            Warm start (a previous result or its ``state``); default straight.
        parallel : bool, optional
            Spread a batch over the cores (default: when the batch has more than 8 cases).
        previous : StaticsResult or array_like (..., 8, J - 1), optional
            Friction with memory (docs/model.md section 2): the previous result (or its
            ``span_tensions``) of a sequence of solves. Every cable span keeps its previous
            tension while it lies inside the friction cone of its proximal neighbour
            (T e^{-mu dphi} .. T e^{+mu dphi}) and slips to the nearer cone edge otherwise
            (:func:`ccrobot.cables.spans_with_memory`); ``unloading`` is then ignored, and a
            result defaults ``x0`` to its ``state``. A stroke solved as a sequence, each with
            ``previous`` = the last result, traces the drive's hysteresis loop. No load
            continuation is tried with memory: a failed solve is FRICTION_RUNAWAY (8).

        Returns
        -------
        StaticsResult
            Never raises for a load case that did not converge: check ``status`` /
            ``converged`` or call ``raise_for_status()``. ``status`` holds a
            :class:`~ccrobot.statics.Status` per case (0 converged, 1 max_iterations,
            2 non_finite, 3 diverged, 4 beam_angle_limit, 5 buckled,
            6 no_equilibrium_on_load_path, 8 friction_runaway, 9 rim_contact_failed; the
            table in :mod:`ccrobot.statics.status`) and ``load_fraction`` the load fraction
            continuation reached (< 1 exactly for 6).
        """
        tb, batch_shape, fin = self._inputs(tensions, contacts, tip_force, unloading, x0,
                                            previous)
        B = tb.shape[0]
        fout = np.empty(B * self._out_size)
        iout = np.empty((B, 2), dtype=np.int64)
        if parallel is None:
            parallel = B > 8
        elif parallel is not True and parallel is not False:
            parallel = check_flag("parallel", parallel)
        if parallel and B > 1:
            solve_parallel(fin, self._fmodel, self._imodel, self._opts, fout, iout)
        else:
            _entry.solve_range(0, B, fin, self._fmodel, self._imodel, self._opts, fout, iout)
        return self._result(fout, iout, batch_shape)

    def jacobian(self, tensions: Any, *, previous: Any = None, contacts: Any = None,
                 tip_force: Any = None, backbone: bool = False, contact_s: float | None = None,
                 **options: Any) -> Jacobian:
        """Jacobians of the tip pose (optionally the backbone points and the tip w.r.t. a
        contact force at ``contact_s``) w.r.t. the tensions at the solved state:
        :func:`ccrobot.statics.jacobian.jacobian` (its parameters, conventions, method)."""
        return jacobian(self, tensions, previous=previous, contacts=contacts,
                        tip_force=tip_force, backbone=backbone, contact_s=contact_s, **options)

    def evaluate(self, state: Any, tensions: Any, *,
                 contacts: Contact | Sequence[Contact] | None = None, tip_force: Any = None,
                 unloading: Any = False, previous: Any = None) -> StaticsResult:
        """Every output at the given ``state`` (..., N, 3) with its fixed-point residual
        max |g(x) - x| under the full load: one map evaluation, no iteration.

        ``status`` reports what the state is: CONVERGED where the residual is below ``tol``,
        BUCKLED where a beam is past buckling there, NON_FINITE where the map is not finite,
        MAX_ITERATIONS otherwise (an evaluation has no iteration budget: ``iterations`` is 0).
        Other arguments as in :meth:`solve`.
        """
        if state is None:
            raise ValueError("state = None: evaluate needs a state (..., N, 3)")
        tb, batch_shape, fin = self._inputs(tensions, contacts, tip_force, unloading, state,
                                            previous)
        B = tb.shape[0]
        fout = np.empty(B * self._out_size)
        iout = np.empty((B, 2), dtype=np.int64)
        _entry.evaluate_serial(fin, self._fmodel, self._imodel, self._opts, fout, iout)
        return self._result(fout, iout, batch_shape)

    def solve_candidates(self, tensions: np.ndarray, force: np.ndarray, s: np.ndarray, *,
                         theta: float = 0.0, radius: float | None = None,
                         x0: np.ndarray | None = None,
                         previous: np.ndarray | None = None) -> StaticsResult:
        """One contact ``force`` (3,) [N] tried at B candidate arc lengths ``s`` (B,) [m]
        under one set of ``tensions`` (8,) [N], serially: the same result as
        ``solve(tensions, contacts=Contact(force, s=s, theta=theta, radius=radius), x0=x0,
        previous=previous, parallel=False)`` (batch shape (B,)), packed straight into the
        kernel's input buffer (the lean path of an online estimator's candidate search).

        ``x0`` (N, 3) and ``previous`` (8, J - 1) (span tensions: friction with memory) are
        shared by all candidates; they are checked for shape only (values as the kernel's
        own outputs: finite state, span tensions >= 0 or NaN). Loading friction without
        ``previous``. ValueError for inputs of the wrong shape.
        """
        t = np.asarray(tensions, dtype=float)
        f = np.asarray(force, dtype=float)
        sb = np.asarray(s, dtype=float)
        if t.shape != (N_CABLES,) or f.shape != (3,) or sb.ndim != 1 or sb.size < 1:
            raise ValueError(f"solve_candidates: tensions {t.shape}, force {f.shape}, s "
                             f"{sb.shape}: must be (8,), (3,) and (B,) with B >= 1")
        n, J, nc = self.n_beams, self._J, self._nc
        if x0 is not None and np.shape(x0) != (n, 3):
            raise ValueError(f"solve_candidates: x0 has shape {np.shape(x0)}: must be "
                             f"{(n, 3)}")
        if previous is not None and np.shape(previous) != (nc, J - 1):
            raise ValueError(f"solve_candidates: previous has shape {np.shape(previous)}: "
                             f"must be {(nc, J - 1)}")
        B = sb.size
        _layout.check_batch_memory(B, n, J, nc, self.full_output, self.memory_budget)
        r, th, model = contact_radius(self.robot, radius), float(theta), self.model
        if previous is None:
            friction, T_prev = _layout.FRICTION_LOADING, self._no_memory
        else:
            friction, T_prev = _layout.FRICTION_MEMORY, previous
        x = self.model.straight_state if x0 is None else x0
        fin, bad = pack_candidates(
            t, friction, f, np.ascontiguousarray(sb), th, r, np.ascontiguousarray(T_prev, float),
            np.ascontiguousarray(x, float), model.ring_start, model.ring_length,
            model.ring_frame_twist, model.beam, float(model.length))  # fmt: skip
        if bad == -2:
            raise ValueError("solve_candidates: tensions must be finite and >= 0 N, force "
                             "finite")
        if bad >= 0:  # (the message of the scalar lookup)
            site_parts(model, float(sb[bad]), th, r)
        fout = np.empty(B * self._out_size)
        iout = np.empty((B, 2), dtype=np.int64)
        _entry.solve_range(0, B, fin, self._fmodel, self._imodel, self._opts, fout, iout)
        return self._result(fout, iout, (B,))

    def kernel_call(self, tensions: Any, *, contacts: Contact | Sequence[Contact] | None = None,
                    tip_force: Any = None, unloading: Any = False, x0: Any = None):
        """A zero-argument callable that runs the compiled kernel (serially) on buffers packed
        now, with no validation and no result object: the kernel-only part of
        :meth:`solve`, for measuring the per-call Python overhead (``ccrobot bench speed``)."""
        tb, _, fin = self._inputs(tensions, contacts, tip_force, unloading, x0)
        fout = np.empty(tb.shape[0] * self._out_size)
        iout = np.empty((tb.shape[0], 2), dtype=np.int64)
        args = (0, tb.shape[0], fin, self._fmodel, self._imodel, self._opts, fout, iout)
        run = _entry.solve_range

        def call() -> None:
            run(*args)

        return call

    # input packing (ccrobot.statics._packing), bound as methods
    _inputs = _packing.solve_inputs
    _single_inputs = _packing.single_inputs
    _initial_state = _packing.initial_state
    _previous_tensions = _packing.previous_tensions

    def _result(self, fout: np.ndarray, iout: np.ndarray, batch_shape: tuple) -> StaticsResult:
        slices = self._slices.get(batch_shape)
        if slices is None:  # the views' offsets and shapes, once per batch shape (64 kept)
            if len(self._slices) >= 64:
                self._slices.clear()
            slices = self._slices[batch_shape] = _views.block_slices(
                batch_shape, self.n_beams, self._J, self._nc, self.full_output)
        # the arrays are views of the buffers, built when first read (_views.BufferResult)
        return _views.result_from_buffers(fout, iout, batch_shape, slices, self._info.copy(),
                                          self._strain_limit)


@lru_cache(maxsize=16)
def solver_for(robot: Robot, beam: str = "tbcm", tol: float = DEFAULT_TOL, max_iter: int = 200,
               anderson: int = 3, max_beam_angle: float = 1.0, continuation: bool = True,
               full_output: bool = True) -> Solver:
    """The Solver that :func:`solve` uses: one per (robot value, options), the 16 most recent
    kept (``functools.lru_cache``; ``solver_for.cache_clear()`` empties it). Robots are frozen
    dataclasses, so equal descriptions share a Solver."""
    return Solver(robot, beam=beam, tol=tol, max_iter=max_iter, anderson=anderson,
                  max_beam_angle=max_beam_angle, continuation=continuation,
                  full_output=full_output)


def solve(
    robot: Robot,
    tensions: Any,
    *,
    contact: Contact | Sequence[Contact] | None = None,
    tip_force: Any = None,
    unloading: Any = False,
    beam: str = "tbcm",
    method: str = "fast",
    x0: Any = None,
    tol: float = DEFAULT_TOL,
    max_iter: int = 200,
    anderson: int = 3,
    max_beam_angle: float = 1.0,
    continuation: bool = True,
    full_output: bool = True,
    parallel: bool | None = None,
    previous: Any = None,
) -> StaticsResult:
    """Static shape of the robot under cable tensions (and an optional contact / tip load).

    Parameters
    ----------
    robot : Robot
        From :func:`ccrobot.load_robot`.
    tensions, contact, tip_force, unloading, x0, parallel, previous
        As in :meth:`Solver.solve` (``contact`` is its ``contacts``; ``previous`` a previous
        result: friction with memory).
    beam, tol, max_iter, anderson, max_beam_angle, continuation, full_output
        As in :class:`Solver`.
    method : {"fast", "loop"}
        "fast": the compiled group-parallel solver; "loop": the per-beam Python reference of
        the same algorithm (the paper's "NG", slow; for checks and timing comparisons).

    Returns
    -------
    StaticsResult
        Never raises for a load case that did not converge: check ``status`` /
        ``converged`` or call ``raise_for_status()``.

    Notes
    -----
    The Solver comes from :func:`solver_for` (cached on the robot's value and the options);
    for many calls with the same options, build a :class:`Solver` once and call it directly.

    Examples
    --------
    >>> import ccrobot
    >>> robot = ccrobot.load_robot("single-linear")
    >>> res = ccrobot.solve(robot, {"C1": 5.0})
    >>> bool(res.converged), res.tip_position[0] > 0   # C1 (at +x) bends the robot toward +x
    (True, np.True_)
    """
    if method not in ("fast", "loop"):
        raise ValueError(f"method = {method!r}: must be 'fast' or 'loop'")
    try:
        solver = solver_for(robot, beam, tol, max_iter, anderson, max_beam_angle,
                            check_flag("continuation", continuation),
                            check_flag("full_output", full_output))
    except TypeError:  # an unhashable option value: validate it (raises) or build directly
        solver = Solver(robot, beam=beam, tol=tol, max_iter=max_iter, anderson=anderson,
                        max_beam_angle=max_beam_angle, continuation=continuation,
                        full_output=full_output)
    if method == "loop":
        from ccrobot.statics.loop import solve_with_loop

        return solve_with_loop(solver, tensions, contacts=contact, tip_force=tip_force,
                               unloading=unloading, x0=x0, previous=previous)
    return solver.solve(tensions, contacts=contact, tip_force=tip_force, unloading=unloading,
                        x0=x0, parallel=parallel, previous=previous)
