"""The online contact estimator: :class:`ContactEstimator` (docs/perception.md).

Inputs per :class:`ccrobot.frames.Frame`: cable tensions (8,) [N], encoder capstan travel
(4,) [m], the F/T wrench (6,) (sensor frame) and its saturation flags. Outputs a
:class:`~ccrobot.estimation.ContactEstimate` (robot base frame, SI). An update may use the
mean of the frames observed since the last one (:mod:`~ccrobot.estimation.decimation`).

Step 1 (both methods): the F/T bias is tared over the first rest window (``known_state``),
against the static model's sensed wrench at the rest tensions with the rest state's known
load (none, or a calibrated weight); then the contact wrench is w_c = F_s - W T (W: each
cable's unit wrench d_a at its entry, :func:`~ccrobot.estimation.geometry.cable_wrench_matrix`),
whose force part is the paper's F_c = F_s - sum_a T_a d_a.

Step 2, ``method="weighted"`` (default): candidate locations scored by
:func:`~ccrobot.estimation.locate.weighted_scores` (force profiled out by GLS on all six
wrench components, cable lengths weighted by their noise); tracking: three candidates around
the previous location in one batch solve, a parabola through their scores gives the location
and the curvature its interval; a coarse grid re-acquires when the track is lost (no convex
minimum near the previous location, or a score above ``lost_chi2``), a chunk per update
(:mod:`~ccrobot.estimation.search`; at most ``max_solves`` candidate solves per update, the
updates in between report SEARCHING). The 95 % interval is the
profile's Delta(-2 log L) <= 3.84, widened by the fit's reduced chi^2 when it exceeds 1.
``method="paper"``: the force held from step 1, the paper's range-normalised cost on a grid
refined by a fixed point on s_c (|Delta s| < ``paper_tol``); no interval, no threshold.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np

from ccrobot.estimation.axial_level import AxialLevel
from ccrobot.estimation.calling import MOMENT_CHI2, moment_test_chi2
from ccrobot.estimation.candidates import warm_update_kernels
from ccrobot.estimation.decimation import FrameBlocks
from ccrobot.estimation.force_only import ForceOnly
from ccrobot.estimation.geometry import cable_wrench_matrix, wrench_adjoint, wrench_to_base
from ccrobot.estimation.inputs import TENSION_RANGE, WRENCH_RANGE, FrameBlock, frame_inputs
from ccrobot.estimation.noise import NoiseModel
from ccrobot.estimation.paper import paper_estimate
from ccrobot.estimation.result import ContactEstimate, EstimateStatus
from ccrobot.estimation.retare import AxialRetare, LateralRetare, MomentRetare
from ccrobot.estimation.search import GridSearch
from ccrobot.estimation.tracking import WeightedTracking
from ccrobot.frames import Frame
from ccrobot.numerics.compile_clock import compiler_thread_time
from ccrobot.robot import Robot
from ccrobot.statics import Contact, Solver, cable_entry_directions

__all__ = ["METHODS", "TENSION_RANGE", "WRENCH_RANGE", "ContactEstimator"]

METHODS = ("weighted", "paper")
LOAD_SITES = (None, "tip")  # a load's known site (``load_site``): none, the tip's end face
_NAN3 = np.full(3, np.nan)


def _number(name: str, v, lo: float, hi: float) -> float:
    if (
        isinstance(v, bool)
        or not isinstance(v, int | float)
        or not (math.isfinite(v) and lo <= v <= hi)
    ):
        raise ValueError(f"ContactEstimator: {name} = {v!r}: must be a number in [{lo}, {hi}]")
    return float(v)


class ContactEstimator(FrameBlocks, WeightedTracking, ForceOnly):
    """Contact force, location (with a 95 % interval) and tip pose, frame by frame.

    Parameters
    ----------
    robot : Robot
        The robot the static model describes (a preset or an identified robot file).
    method : {"weighted", "paper"}
        The noise-weighted estimator (default) or the paper's two-step method.
    noise : NoiseModel, optional
        Sensor noise and model error (default: the simulated bench's sensors).
    rest_force : array_like (3,), optional
        Known load at the rest state used for the F/T tare [N, base frame] (e.g. the
        calibrated tip weight of the paper's experiment); default none.
    rest_s : float, optional
        Where that load acts [m] (default the tip, on the backbone).
    cable_compliance : float, optional
        Cable stretch between the capstan and the robot per newton [m/N] (drive compliance
        plus free length / EA); corrects the encoders' travel into the cable's path length
        change. Default: the robot file's ``cables.drive_compliance``; 0: the raw travel.
    tare_duration : float
        Length of the rest window averaged for the F/T tare [s].
    contact_chi2 : float
        No contact below this chi^2 of the contact force against its noise (3 components;
        16.3 is the 99.9 % point).
    release_chi2 : float
        Once a contact is called, it is held until the chi^2 falls below this (hysteresis
        in time; default the 95 % point 7.81, or ``contact_chi2`` when lower): the
        unloading tail of a press, where the force is a few sigma, stays a contact, while a
        frame of noise alone rarely crosses the higher ``contact_chi2`` to start one.
        ``release_chi2`` = ``contact_chi2``: no hysteresis.
    observable_width : float
        A location is observable when its 95 % interval is narrower than this [m].
    grid : int
        Candidates of the re-acquisition grid (and of every frame for the paper's method).
    search_chunk : int
        Grid candidates solved per update while the weighted method re-acquires a lost
        track (the points nearest it first, then those nearest the best so far): the
        search spans up to ceil(grid / search_chunk) updates, which report SEARCHING (the
        best candidate so far, no interval) until the grid's rule can decide
        (``search_chunk >= grid``: the whole grid in one update). The first update of a new
        contact may spend the whole ``max_solves`` on the grid.
    max_solves : int
        At most this many candidate solves per update of the weighted method (tracking
        windows, retries from straight and the search's chunk together): a window the
        budget cannot hold loses the track, a retry it cannot hold is skipped.
    lost_chi2 : float
        The track is lost when the best reduced score exceeds this.
    max_age : float
        A sample older than this at the frame time is stale [s].
    torque_range, length_range : float
        M_max [N m] and L_max [m] of the paper's cost.
    paper_tol : float
        e_limit of the paper's fixed point on s_c [m].
    slack_tension : float
        A cable below this tension is slack [N]: its encoder travel is left out of the
        cable-length terms (both methods).
    wrench_range : array_like (6,)
        The F/T sensor's range per axis [N, N N m] (default :data:`WRENCH_RANGE`): a reading
        beyond it is flagged SATURATED whatever the saturation flags say.
    time_budget : float
        An update that spends more than this CPU time of its thread [s] is flagged
        SOLVE_FAILED. CPU time, not the wall clock: a busy machine that delays an update does
        not flag it, so the same frames give the same estimates at any load. The time spent in
        numba's compiler is left out (:mod:`~ccrobot.numerics.compile_clock`): an update that
        first needs a kernel compiles it or loads it from the cache, and the estimates do not
        depend on which.
    moment_chi2 : float
        The weighted method also calls a contact when a contact somewhere on the grid
        explains the six-component step-1 wrench better than none by this Delta chi^2
        (:mod:`~ccrobot.estimation.calling`; default 22.9, the 99.9 % point over the 24
        grid points; 1e12: the force's test alone).
    load_direction : array_like (3,), optional
        A contact force of known direction (base frame; normalised here), e.g. a weight
        along gravity: its magnitude is estimated, the force across it held to
        ``load_direction_std`` x |F| (no normal-contact prior then). Default: any direction.
    load_direction_std : float
        Standard deviation of that direction [rad] (0: exact; the force covariance then
        carries it across the direction).
    load_site : {None, "tip"}
        ``"tip"``: the load is known to hang from the tip (a weight or a tool fixed to the
        end face's centre; the weighted method only): step 2 scores that one site, in any
        direction unless ``load_direction`` holds it, and the location is not estimated
        (s = L, interval [L, L]; :func:`~ccrobot.estimation.tipface.at_tip`). Default
        None: a contact anywhere on the surface.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        method: str = "weighted",
        noise: NoiseModel | None = None,
        rest_force=None,
        rest_s: float | None = None,
        cable_compliance: float | None = None,
        tare_duration: float = 0.3,
        contact_chi2: float = 16.3,
        release_chi2: float | None = None,
        observable_width: float = 6e-3,
        grid: int = 24,
        search_chunk: int = 8,
        max_solves: int = 24,
        lost_chi2: float = 25.0,
        max_age: float = 0.01,
        torque_range: float = 0.120,
        length_range: float = 3.2e-3,
        paper_tol: float = 0.1e-3,
        slack_tension: float = 0.1,
        wrench_range=WRENCH_RANGE,
        time_budget: float = 0.5,
        moment_chi2: float = MOMENT_CHI2,
        load_direction=None,
        load_direction_std: float = 0.0,
        load_site: str | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise ValueError(f"ContactEstimator: robot = {robot!r}: must be a ccrobot.Robot")
        if method not in METHODS:
            raise ValueError(
                f"ContactEstimator: method = {method!r}: must be one of {', '.join(METHODS)}"
            )
        if noise is not None and not isinstance(noise, NoiseModel):
            raise ValueError("ContactEstimator: noise must be a ccrobot.estimation.NoiseModel")
        self.robot, self.method = robot, method
        self.noise = noise or NoiseModel()
        if cable_compliance is None:
            cable_compliance = robot.cables.drive_compliance
        self.cable_compliance = _number("cable_compliance", cable_compliance, 0.0, 0.1)
        self.tare_duration = _number("tare_duration", tare_duration, 0.0, 60.0)
        self.contact_chi2 = _number("contact_chi2", contact_chi2, 0.0, 1e6)
        if release_chi2 is None:
            release_chi2 = min(7.81, self.contact_chi2)
        self.release_chi2 = _number("release_chi2", release_chi2, 0.0, self.contact_chi2)
        self.observable_width = _number("observable_width", observable_width, 0.0, 1.0)
        self.lost_chi2 = _number("lost_chi2", lost_chi2, 0.0, 1e9)
        self.max_age = _number("max_age", max_age, 0.0, 1e3)
        self.torque_range = _number("torque_range", torque_range, 1e-9, 1e3)
        self.length_range = _number("length_range", length_range, 1e-9, 1.0)
        self.paper_tol = _number("paper_tol", paper_tol, 1e-9, 0.1)
        self.slack_tension = _number("slack_tension", slack_tension, 0.0, 100.0)
        self.time_budget = _number("time_budget", time_budget, 1e-6, 3600.0)
        self.moment_chi2 = _number("moment_chi2", moment_chi2, 0.0, 1e12)
        wr = np.asarray(wrench_range, dtype=float)
        if wr.shape != (6,) or not np.all(np.isfinite(wr) & (wr > 0)):
            raise ValueError(
                f"ContactEstimator: wrench_range = {wrench_range!r}: must be 6 finite "
                "numbers > 0 (N, N, N, N m, N m, N m)"
            )
        self.wrench_range = wr
        self.load_direction_std = _number("load_direction_std", load_direction_std, 0.0, 1.0)
        if load_direction is None:
            self.load_direction = None
        else:
            d = np.asarray(load_direction, dtype=float)
            n = float(np.linalg.norm(d)) if d.shape == (3,) else math.nan
            if not (math.isfinite(n) and n > 1e-12):
                raise ValueError(
                    f"ContactEstimator: load_direction = {load_direction!r}: must be 3 "
                    "finite numbers, not all zero"
                )
            self.load_direction = d / n
        known = isinstance(load_site, str) and load_site in LOAD_SITES
        if not (load_site is None or (known and method == "weighted")):
            raise ValueError(
                f"ContactEstimator: load_site = {load_site!r} with method {method!r}: must "
                "be None or 'tip' (the weighted method's; the paper's method locates on its "
                "grid)"
            )
        self.load_site = load_site
        if isinstance(grid, bool) or not isinstance(grid, int) or not 4 <= grid <= 400:
            raise ValueError(f"ContactEstimator: grid = {grid!r}: must be an integer in [4, 400]")
        for name, v, lo in (("search_chunk", search_chunk, 1), ("max_solves", max_solves, 3)):
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= 1000:
                raise ValueError(
                    f"ContactEstimator: {name} = {v!r}: must be an integer in [{lo}, 1000]"
                )
        if search_chunk > max_solves:
            raise ValueError(
                f"ContactEstimator: search_chunk = {search_chunk} > max_solves = "
                f"{max_solves}: a chunk must fit in one update's budget"
            )
        self.search_chunk, self.max_solves = search_chunk, max_solves
        self.solver = Solver(robot, max_iter=60)
        self.model = self.solver.model
        L = self.model.length
        self.grid_s = np.linspace(0.0, L, grid)
        if rest_force is None:
            self.rest_force = None
        else:
            f = np.asarray(rest_force, dtype=float)
            if f.shape != (3,) or not np.all(np.isfinite(f)):
                raise ValueError(
                    f"ContactEstimator: rest_force = {rest_force!r}: must be 3 "
                    "finite numbers (newtons)"
                )
            self.rest_force = f if np.any(f) else None
        self.rest_s = L if rest_s is None else _number("rest_s", rest_s, 0.0, L)
        # a load this close to the tip may act on the tip's end face, in any direction
        self._tip_face = L - 1e-6
        T = self.model.T_base_sensor
        self._R_bs, self._p_bs = T[:3, :3].copy(), T[:3, 3].copy()
        self._Ad = wrench_adjoint(self._R_bs, self._p_bs)
        straight = self.solver.solve(np.zeros(8))
        self.W = cable_wrench_matrix(straight, cable_entry_directions(robot))
        # compile (or load) every kernel of an update now, not inside an update
        tip = self.solver.solve_candidates(np.zeros(8), np.zeros(3), np.array([L]))
        warm_update_kernels(self.model, tip)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the tare, the track and the warm start."""
        self._tare_w: list[np.ndarray] = []
        self._tare_T: list[np.ndarray] = []
        self._tare_u: list[np.ndarray] = []
        self._tare_t0: float | None = None
        self.tared = False
        self.bias = np.zeros(6)
        self.rest_tension = np.zeros(8)
        self._rest_travel = np.zeros(4)
        self._rest_length = np.zeros(8)
        self._t_tare = 0.0
        self._prev = None  # (state (N, 3), span tensions (8, J - 1)) warm start
        self._track: tuple[float, float] | None = None  # (s, sigma_s)
        self._force = None
        self._search = GridSearch(self.grid_s, self.search_chunk)  # re-acquisition
        self._gain = None  # (3, 6) GLS gain of the last located contact (force_only)
        self._force_precision = None  # (3, 3) inverse step-1 force covariance (force_only)
        self._left = self.max_solves  # candidate solves left to the running update
        self._peak = np.zeros(8)  # peak |T - T_rest| since the tare [N]
        self._grid_points = None  # (grid, 3) the grid's points on the last no-contact shape
        self._touch_theta = None  # (N,) the last no-contact shape's notch angles [rad]
        self._site_theta = 0.0  # material angle the candidates are solved at [rad]
        self.retare = LateralRetare()  # the F/T's lateral bias from no-contact frames
        self.moment_retare = MomentRetare()  # the moments' bias from no-contact frames
        self.axial_retare = AxialRetare()  # the axial force's bias from no-contact frames
        self.axial_level = AxialLevel()  # the axial tension error as no-contact frames show it
        self.reacquired: dict[str, int] = {}  # lost tracks by reason (diagnostics)
        self.search_updates = 0  # updates that solved re-acquisition candidates
        self._block = FrameBlock()  # the frames observed since the last update
        self.dropped_frames = 0  # observed frames left out of an update's mean (flagged)

    def set_tare(self, bias, rest_tension, rest_travel=None, time: float = 0.0) -> None:
        """Set the F/T bias (6,) [sensor frame], the rest tensions (8,) [N] and travel (4,)
        [m] directly (instead of the rest-window tare)."""
        self.bias = np.asarray(bias, dtype=float).copy()
        self.rest_tension = np.asarray(rest_tension, dtype=float).copy()
        self._rest_travel = (
            np.zeros(4) if rest_travel is None else np.asarray(rest_travel, dtype=float).copy()
        )
        res = self._rest_solve()
        self._rest_length = np.asarray(res.cable_length_change) if res is not None else 0.0
        self._t_tare = float(time)
        self.tared = True
        self._block.clear()

    def _rest_solve(self):
        c = (
            None
            if self.rest_force is None
            else Contact(self.rest_force, s=self.rest_s, theta=0.0, radius=0.0)
        )
        res = self.solver.solve(np.maximum(self.rest_tension, 0.0), contacts=c)
        return res if bool(res.converged) else None

    def _finish_tare(self, time: float) -> str:
        w = np.mean(self._tare_w, axis=0)
        self.rest_tension = np.mean(self._tare_T, axis=0)
        self._rest_travel = np.mean(self._tare_u, axis=0)
        self._tare_w, self._tare_T, self._tare_u, self._tare_t0 = [], [], [], None
        res = self._rest_solve()
        if res is None:
            return "rest-state solve did not converge"
        self.bias = w - np.asarray(res.sensed_wrench)
        self._rest_length = np.asarray(res.cable_length_change)
        self._t_tare = time
        self.tared = True
        self._prev = (np.asarray(res.state), np.asarray(res.span_tensions))
        return ""

    # ---------------------------------------------------------------- inputs
    def _inputs(self, frame: Frame):
        """(tension, travel, wrench) or an EstimateStatus with a detail
        (:func:`~ccrobot.estimation.inputs.frame_inputs`)."""
        return frame_inputs(frame, self.max_age, self.wrench_range)

    def _to_base(self, w: np.ndarray) -> np.ndarray:
        """A sensor-frame wrench about the sensor origin as a base-frame wrench about the
        base origin (:func:`~ccrobot.estimation.geometry.wrench_to_base`)."""
        return wrench_to_base(self._R_bs, self._p_bs, w)

    def _cov_to_base(self, C: np.ndarray) -> np.ndarray:
        return self._Ad @ C @ self._Ad.T

    # ---------------------------------------------------------------- the update
    def update(self, frame: Frame) -> ContactEstimate:
        """The estimate for one frame, or for the mean of the frames observed since the last
        update and this one (:meth:`observe`). Never raises for bad samples: a NaN,
        missing, saturated or stale input gives a flagged estimate (``valid`` False,
        ``status``)."""
        t0 = _time.thread_time() - compiler_thread_time()
        try:
            est = self._update(frame)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as e:
            return ContactEstimate.flagged(
                getattr(frame, "time", math.nan), EstimateStatus.BAD_INPUT, str(e)[:120]
            )
        took = _time.thread_time() - compiler_thread_time() - t0  # CPU outside the compiler
        if took > self.time_budget and est.valid:
            return ContactEstimate.flagged(
                est.time,
                EstimateStatus.SOLVE_FAILED,
                f"the update took {took:.3g} s of CPU: over the time budget {self.time_budget:g} s",
            )
        return est

    def _update(self, frame: Frame) -> ContactEstimate:
        time = frame.time
        got = self._inputs(frame)
        frames = 1  # frames in the input (the block observed since the last update)
        if self.tared and self._block.frames:
            got, time, frames = self._block_inputs(got, time)
        if isinstance(got[0], EstimateStatus):
            return ContactEstimate.flagged(time, got[0], got[1])
        T, u, w_raw = got
        if not self.tared:
            rest = frame.known_state is None or bool(frame.known_state)
            if rest:
                if self._tare_t0 is None:
                    self._tare_t0 = time
                self._tare_w.append(w_raw)
                self._tare_T.append(T)
                self._tare_u.append(np.where(np.isfinite(u), u, 0.0))
            if self._tare_w and (not rest or time - self._tare_t0 >= self.tare_duration):
                why = self._finish_tare(time)
                if why:
                    return ContactEstimate.flagged(time, EstimateStatus.UNTARED, why)
            if not self.tared:
                return ContactEstimate.flagged(time, EstimateStatus.UNTARED)
        # the cables' wrench from the readings as they are: a slack cable's reading a little
        # below zero is its gauge's error, shared with its bracket's other cable (the two
        # errors nearly cancel in the sum); clipping it at zero would bias the axial force by
        # the slack cables' errors. The static model takes the tensions clipped (a cable
        # cannot push).
        w = self._to_base(w_raw - self.bias)
        wc = w - self.W @ T
        T = np.maximum(T, 0.0)
        nz = self._noise_of(frames)
        dT = T - self.rest_tension
        self._peak = np.maximum(self._peak, np.abs(dT))
        since = time - self._t_tare
        t_std = nz.tension_std(T, self.rest_tension, self._peak, since)
        C_t = nz.tension_covariance(T, self.rest_tension, self._peak, since)
        cov = self._cov_to_base(nz.wrench_covariance(since)) + self.W @ C_t @ self.W.T
        lateral = wc[:2].copy()  # the step-1 lateral force before the re-tare
        moment = wc[3:].copy()  # and the moments
        axial = float(wc[2])  # and the axial force
        if self.method == "weighted":  # the moments re-tared (ccrobot.estimation.retare)
            wc, cov = self.moment_retare.retared(wc, cov, time, T, C_t, nz, self.W, self._t_tare)
        if self.method == "weighted" and self.retare.time is not None:
            # the lateral bias re-tared on no-contact frames (ccrobot.estimation.retare):
            # its variance replaces the drift's since the tare (isotropic F/T noise)
            now, tare = self.retare.lateral_variance(
                time, nz.ft_white()[0], nz.ft_drift_force, self._t_tare
            )
            wc[:2] -= self.retare.bias
            cov[0, 0] += now - tare
            cov[1, 1] += now - tare
        # cable path length change from the encoders (capstan k winds C_k in, C_k+4 out)
        du = u - self._rest_travel
        pulled = np.concatenate([du, -du])
        length = -pulled + self.cable_compliance * dT + self._rest_length
        length_std = nz.cable_length_std(self.cable_compliance, t_std, dT)
        # a slack cable's travel says nothing about its path: left out of the length terms
        # (as are all eight without encoders: NaN travel)
        slack = (T < self.slack_tension) | ~np.isfinite(length)
        length = np.where(slack, np.nan, length)
        F0 = wc[:3]
        P3 = np.linalg.inv(cov[:3, :3])
        self._force_precision = P3
        if self.method == "paper":
            return self._paper(time, T, w, length, F0, cov)
        # the axial force re-tared (ccrobot.estimation.retare) for step 2 and the axial
        # level; the contact call keeps the tare's (a call never feeds its own re-tare)
        wa, ca = wc, cov
        if self.method == "weighted":
            wa, ca = self.axial_retare.retared(wc, cov, time, T, C_t, nz, self.W, self._t_tare)
        if float(F0 @ P3 @ F0) < self._contact_level() and not self._moment_call(wc, cov):
            if not self._held():  # (a released contact's tail is not the bias)
                self.retare.add(time, lateral)
                self.moment_retare.add(time, moment, T)
                self.axial_retare.add(time, axial, T)
                self.axial_level.add(time, float(wa[2]), float(ca[2, 2]))
            return self._no_contact(time, T, F0, cov)
        wc, cov = wa, self.axial_level.scaled(ca)  # (step 2 only: the call keeps the model's)
        # the location and force with the re-tared moments' noise as the no-contact frames
        # measure it (MomentRetare.measured: the slow part the re-tare takes off is gone)
        cov = self.moment_retare.measured(cov, contact=True)  # (with the press's margin)
        return self._weighted(time, T, wc, cov, length, length_std)

    def _moment_call(self, wc, cov) -> bool:
        """A contact by the moments (:mod:`ccrobot.estimation.calling`): the matched test
        over the grid, on the last no-contact shape, above ``moment_chi2``, with the
        moments' noise as the no-contact frames show it, on one scale for the block
        (``MomentNoiseLevel.measured_common``)."""
        pts = self._grid_points
        if pts is None:
            return False
        cov = self.moment_retare.level.measured_common(cov)
        return moment_test_chi2(pts, wc, cov) >= self.moment_chi2

    def _held(self) -> bool:
        """The previous update called a contact (a track, or a search running)."""
        return self._track is not None or self._search.running

    def _contact_level(self) -> float:
        """The chi^2 of the step-1 force above which a frame is a contact (hysteresis:
        ``release_chi2`` while a contact is held)."""
        return self.release_chi2 if self._held() else self.contact_chi2

    def _paper(self, time, T, w, length, F0, cov) -> ContactEstimate:
        """The paper's method (:func:`ccrobot.estimation.paper.paper_estimate`)."""
        return paper_estimate(self, time, T, w, length, F0, cov)
