"""The weighted method's tracking (docs/perception.md, step 2): the candidates of a window
around the previous location solved in one batch, scored, a parabola through the scores for
the location and its 95 % interval, and the window moved or widened until it holds a minimum.
:class:`~ccrobot.estimation.ContactEstimator` inherits it (:class:`WeightedTracking`); the
state it reads (solver, model, noise, track, previous solution) is the estimator's."""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np

from ccrobot.estimation.calling import points_of_shape
from ccrobot.estimation.candidates import CandidateCache, Shapes, force_over_candidates
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.locate import (
    interval_from_profile,
    parabola,
    weighted_scores_of_frames,
)
from ccrobot.estimation.located_force import force_at_location
from ccrobot.estimation.priors import candidate_priors, tip_position_std, tip_weights
from ccrobot.estimation.result import ContactEstimate, EstimateStatus
from ccrobot.estimation.search import CHI2_95, GridReacquisition
from ccrobot.estimation.tipface import (
    FACE_LEVEL,
    at_tip,
    end_face_mass,
    side_or_face,
    with_face,
)

__all__ = ["CHI2_95", "WeightedTracking"]


class WeightedTracking(GridReacquisition):
    """Step 2 of the weighted method and the batch solves it uses (a mixin of
    :class:`~ccrobot.estimation.ContactEstimator`).

    ``reuse_candidates`` (default True): a window takes the candidates an earlier window of
    the same update solved from the update's :class:`~ccrobot.estimation.candidates.
    CandidateCache` (False: every window solved whole, the plain path).

    ``one_sided_tip`` (default False): a track at the tip whose last window holds a minimum
    with the tip itself inside the interval's level ends there with the one-sided interval
    [lo, L] (the robot's end cut is the bound) instead of re-acquiring on the grid (False:
    the grid, as for any window that did not hold its interval). It cuts the lost tracks of
    a tip load by three quarters but moves the estimates (docs/perception.md, "Update
    rate"), hence off.

    ``surface_point`` (default False): a side candidate's force acts on the tube's surface
    (:func:`~ccrobot.estimation.locate.surface_points`), its friction's moment in the wrench
    model, the position prior without the friction's lever (False: the backbone point, the
    lever R min(cone, turn) / sqrt(3) in the prior, ``turn`` since the touch-down). It takes
    out the distal bias of a sticking probe, but a site error then moves the axial force by
    |F| ds / R (docs/perception.md, "The friction's turn since the touch-down"), hence off."""

    reuse_candidates = True
    one_sided_tip = False
    surface_point = False
    load_site = None  # (the estimator's: "tip", a load known to hang there)

    @functools.cached_property
    def _beam_mid(self) -> np.ndarray:
        """The notches' (beams') mid arc lengths (N,) [m]: their bend angles' levers."""
        m = self.model
        return 0.5 * (m.ring_start[:-1] + m.ring_length[:-1] + m.ring_start[1:])

    @functools.cached_property
    def _face_mass(self) -> float:
        """Prior mass of the tip's end face [m of side] (:func:`tipface.end_face_mass`)."""
        return end_face_mass(self.solver.robot.outer_diameter)

    @functools.cached_property
    def _tip_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """The notches' bend weights at the tip (:func:`~ccrobot.estimation.priors.tip_weights`)."""
        return tip_weights(float(self.solver.robot.length), self._beam_mid)

    def _face_reach(self, noise) -> float:
        """:func:`~ccrobot.estimation.tipface.face_reach` of the last shape kept (its notch
        angles), the same number: the tube's radius plus three sigma of the tip's position
        error (:func:`~ccrobot.estimation.priors.tip_position_std`)."""
        robot = self.solver.robot
        R = 0.5 * float(robot.outer_diameter)
        sigma = tip_position_std(noise, self._prev[0][:, 2], float(robot.length),
                                 self._tip_weights, R)  # fmt: skip
        return R + 3.0 * sigma

    @property
    def _candidates(self) -> CandidateCache:
        cache = self.__dict__.get("_candidate_cache")
        if cache is None:
            cache = self.__dict__["_candidate_cache"] = CandidateCache()
        return cache

    def _solve(self, T, s, force, theta):
        """The candidates ``s`` in one serial batch (the Solver's lean
        :meth:`~ccrobot.statics.Solver.solve_candidates`, equal to ``solve`` with a
        ``Contact`` per candidate), warm-started from the last solution; where that leaves
        a candidate unconverged, a retry from straight is kept if more converge (only while
        the update's budget of candidate solves, ``self._left``, holds it)."""
        solve = self.solver.solve_candidates
        s = np.atleast_1d(s)
        self._left -= s.size
        if self._prev is None:
            return solve(T, force, s, theta=theta)
        res = solve(T, force, s, theta=theta, x0=self._prev[0], previous=self._prev[1])
        ok = res.status == 0
        if not ok.all() and self._left >= s.size:
            self._left -= s.size
            retry = solve(T, force, s, theta=theta)
            if np.count_nonzero(retry.status == 0) > np.count_nonzero(ok):
                res = retry
        return res

    def _keep(self, res, i: int) -> None:
        st = np.asarray(res.state)
        sp = np.asarray(res.span_tensions)
        if st.ndim == 3:
            st, sp = st[i], sp[i]
        self._prev = (st.copy(), sp.copy())

    def _tip(self, res, i: int) -> np.ndarray:
        tp = np.asarray(res.tip_pose)
        return tp[i] if tp.ndim == 3 else tp

    def _no_contact(self, time, T, F0, cov) -> ContactEstimate:
        self._track, self._force, self._gain = None, None, None
        self._search.reset()
        kw = {} if self._prev is None else {"x0": self._prev[0], "previous": self._prev[1]}
        res = self.solver.solve(T, **kw)
        if not bool(res.converged):
            res = self.solver.solve(T)
        ok = bool(res.converged)
        if ok:
            self._keep(res, 0)
            self._touch_theta = self._prev[0][:, 2].copy()  # (a contact's touch-down shape)
            self._grid_points = points_of_shape(self.model, res, self.grid_s)  # (calling)
        self._site_theta = 0.0  # (a new contact's material angle: unknown)
        std = np.sqrt(np.diag(cov)[:3])
        if not ok:
            return ContactEstimate.flagged(time, EstimateStatus.SOLVE_FAILED, "no-contact shape")
        return ContactEstimate(
            time,
            np.zeros(3),
            std,
            contact=False,
            residual_force=F0,
            force_cov=cov[:3, :3],
            T_base_tip=self._tip(res, 0),
            status=int(EstimateStatus.NO_CONTACT),
            valid=True,
        )

    def _ring_at(self, s: float) -> int:
        """:func:`~ccrobot.estimation.geometry.ring_of`'s ring k of one arc length [m]."""
        m = self.model
        s = min(max(s, 0.0), m.length)
        return min(max(bisect.bisect_right(m.ring_start_list, s) - 1, 0), m.n_beams)

    def _theta(self, F, rot, s) -> float:
        """Material angle of a normal contact: the surface point the force pushes on lies
        opposite the force's component across the section (NaN when that is not above
        3 sigma of the force noise)."""
        z = rot[:, 2]
        perp = F - z * (z @ F)
        loc = rot.T @ (-perp)
        k = self._ring_at(s)
        ang = math.atan2(loc[1], loc[0]) + float(self.model.ring_frame_twist[k])
        return math.remainder(ang, 2 * math.pi)

    def _tangential_prior(
        self, s: np.ndarray, f: float, turn: np.ndarray | float = np.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`~ccrobot.estimation.NoiseModel.tangential_prior` of the candidates ``s``
        (B,) [m] (the end face from ``_tip_face``) for a force of about ``f`` [N] whose
        surface turned by ``turn`` (B,) [rad] under it since the touch-down (the tracking:
        each candidate's since the last no-contact shape); a known load direction: free
        (its own prior holds it)."""
        if self.load_direction is not None:
            return np.full(s.shape, np.inf), np.zeros(s.shape)
        return self.noise.tangential_prior(s >= self._tip_face, f, turn)

    def _weighted(self, time, T, wc, cov, length, length_std) -> ContactEstimate:
        F_guess = wc[:3] if self._force is None else self._force
        L = self.model.length
        nz = self.noise
        d = self.load_direction
        prior, free_range = None, 0.5
        if d is not None:  # a known direction: the force along it, held across it
            F_guess = d * float(d @ F_guess)
            across = max(self.load_direction_std * float(np.linalg.norm(F_guess)), 1e-6)
            prior = (np.eye(3) - np.outer(d, d)) / across**2
            free_range = 0.0  # no normal-contact prior, so no free candidate's Occam factor
        self._left = self.max_solves  # candidate solves this update may spend
        cache = self._candidates
        cache.clear(self.max_solves)
        # the per-update parts of the scores (weighted_scores_of_frames' own, once)
        f2 = float(F_guess @ F_guess)
        f = math.sqrt(f2)  # (np.linalg.norm's: the root of the dot product)
        fhat = F_guess / math.sqrt(f2) if f2 > 0 else np.zeros(3)
        force_prior = np.zeros((3, 3)) if prior is None else prior

        def score(s):
            """The window ``s``: (its slots in the update's cache, their scores as a
            :class:`~ccrobot.estimation.candidates.Window`), the candidates this update
            solved before taken from the cache (:mod:`ccrobot.estimation.candidates`), the
            rest solved in one batch; None when the budget cannot hold those."""
            new = cache.missing(s) if self.reuse_candidates else list(range(s.size))
            if len(new) == s.size:
                got = score_now(s)
                if got is not None and self.reuse_candidates:
                    cache.register(s, got)
                return None if got is None else (got, cache.window(got))
            if new:
                got = score_now(s[new])
                if got is None:
                    return None
                cache.register(s[new], got)
            win = cache.slots(s)
            if not cache.converged[win].all():  # (an earlier unconverged one: its own solve)
                got = score_now(s)
                return None if got is None else (got, cache.window(got))
            return win, cache.window(win)

        def ahead(s):
            """Solve the candidates ``s`` (windows _follow may need) in one batch."""
            new = cache.missing(s)
            if self.reuse_candidates and new and self._left >= len(new):
                cache.register(s[new], score_now(s[new]))

        R = 0.5 * self.solver.robot.outer_diameter

        def priors(s, state):
            """(backbone position error (B,) [m] of the shapes ``state`` (B, N, 3) solved at
            ``s``, tangential prior's std and cone (B,) [N], the force's offset from the
            backbone (B,) [m] or None: ``surface_point``): the bend lever and the surface's
            turn since the touch-down shape, the end face's load at its centre
            (:func:`~ccrobot.estimation.priors.candidate_priors`)."""
            got = candidate_priors(nz, s, state[..., 2], self._touch_theta, self._beam_mid,
                                   self._tip_face, f, R, d is None, self.surface_point)  # fmt: skip
            if self.surface_point:  # the friction's lever in the wrench model
                return *got, np.where(s >= self._tip_face, 0.0, R)
            return *got, None

        def frame_scores(s, point, rot, length_change, converged, state):
            pos_std, tan_std, cone, radius = priors(s, state)
            return weighted_scores_of_frames(
                point,
                rot,
                length_change,
                converged,
                wc,
                cov,
                F_guess,
                pos_std,
                length,
                length_std,
                tan_std,
                free_range,
                prior,
                cone,
                radius,
            )

        def solve_now(s):
            res = self._solve(T, s, F_guess, self._site_theta)
            point, rot = backbone_frames(self.model, res, s)
            return res, point, rot

        def score_now(s):
            """The slots of the candidates ``s`` solved and scored in one batch; None when
            the update's budget cannot hold them."""
            if self._left < s.size:
                return None
            res = self._solve(T, s, F_guess, self._site_theta)
            pos_std, tan_std, cone, radius = priors(s, np.asarray(res.state).reshape(s.size, -1, 3))
            return cache.score(s, res, self.model, wc, cov, fhat, f2, pos_std, tan_std, cone,
                               length, length_std, float(free_range), force_prior,
                               radius)  # fmt: skip

        # degrees of freedom of the fit: 6 wrench components + the taut cables' lengths +
        # the tangent prior, less 3 force components and s
        dof = max(6 + int(np.count_nonzero(np.isfinite(length))) + 1 - 3 - 1, 1)
        est = None
        near = None
        if self.load_site == "tip":  # the load's site known: the end face alone (tipface)
            est = at_tip(score, L)
            if est is None:
                return ContactEstimate.flagged(time, EstimateStatus.SOLVE_FAILED, "tip site")
        elif self._track is not None:
            near = self._track[0]
            est = self._follow(score, dof, L, ahead)
            if est is None:
                self._track = None
                self._search.reset(near)
            elif d is None:  # the end face beside a side track near the tip (tipface)
                reach = self._face_reach(nz)
                est = with_face(est, score, cache, self._tip_face, L, reach)
        if est is None:  # re-acquire: the next chunk of the grid
            srch = self._search
            # a chunk per update; a new contact's first update (nothing tracked in it, a
            # rare event) may spend the update's whole budget
            new = not srch.running and near is None
            idx = srch.next_chunk(self._left if new else min(self.search_chunk, self._left))
            if idx.size:
                self.search_updates += 1
                s = self.grid_s[idx]
                res, point, rot = solve_now(s)
                srch.store(idx, point, rot, res)
            done = srch.solved()
            if not done.size:  # the budget spent on the tracking windows: nothing solved yet
                return self._searching(time, wc, cov, srch, done, None)
            sc = frame_scores(
                self.grid_s[done], srch.point[done], srch.rot[done], srch.length_change[done],
                srch.converged[done], srch.state[done],
            )  # fmt: skip
            if not np.any(sc.converged):
                if not srch.complete:
                    return self._searching(time, wc, cov, srch, done, sc)
                srch.reset()
                return ContactEstimate.flagged(time, EstimateStatus.SOLVE_FAILED, "every candidate")
            est = self._from_grid(srch, done, sc, dof)
            if est is None:
                srch.focus(float(self.grid_s[done[int(sc.cost.argmin())]]))
                return self._searching(time, wc, cov, srch, done, sc)
            srch.reset()
        x, lo, hi, i, res, sc, sig = est
        # the located candidate's shape: the grid's, or a window's (its batch, index)
        grid = isinstance(res, Shapes)
        cand_s = self.grid_s[done] if grid else self._candidates.arc_length[res]
        res, j = (res, i) if grid else self._candidates.ref(res[i])
        birge = max(1.0, float(sc.chi2[i]) / dof)
        face_mass = self._face_mass
        # (a known direction holds the force alike on the side and the end face: one
        # hypothesis, the location's uncertainty in the candidates' spread)
        both = None if d is not None else side_or_face(cand_s, sc, birge, self._tip_face, L,
                                                        face_mass)  # fmt: skip
        if both is None:  # no end face beside side candidates: the candidates' spread
            F, self._gain = force_at_location(cand_s, sc.force, sc.gain, sc.converged, i, x)
            F, Fcov = force_over_candidates(sc, i, birge, about=F)  # (its spread about F)
        else:  # the two hypotheses' mixture; the 95 % region holds the end face from 5 %
            F, Fcov, w_face, self._gain = both
            hi = L if x < self._tip_face and w_face >= FACE_LEVEL else hi
        self._track = (x, sig)
        self._force = F
        self._keep(res, j)
        std = np.sqrt(np.maximum(Fcov.diagonal(), 0.0))
        rot = sc.rotation[i]
        z = rot[:, 2]
        perp = F - z * (z @ F)
        perp_std = math.sqrt(max(Fcov.trace() - z @ Fcov @ z, 0.0) / 2)
        # (|perp| as np.linalg.norm computes it: the root of its dot product)
        theta = self._theta(F, rot, x) if math.sqrt(perp @ perp) > 3 * perp_std else math.nan
        self._site_theta = theta if math.isfinite(theta) else self._site_theta  # (next solves)
        observable = (hi - lo) <= self.observable_width
        return ContactEstimate(
            time,
            F,
            std,
            s=x,
            s_low=lo,
            s_high=hi,
            theta=theta,
            contact=True,
            observable=bool(observable),
            T_base_tip=self._tip(res, j),
            status=int(EstimateStatus.OK),
            valid=True,
            residual_force=wc[:3],
            force_cov=Fcov,
        )

    def _follow(self, score, dof: int, L: float, ahead=None):
        """Track: three candidates around the previous s (one batch solve); the window moves
        toward an edge minimum, at most twice; a minimum on the robot's end (s = 0 or L) is
        taken there once the window holds its interval (else the window widens). None when
        the track is lost (no convex minimum, a reduced chi^2 above
        ``lost_chi2``, a failed solve): the caller re-acquires on the grid.

        A window that touches the tip (a track at the tip face, or a window moved there)
        usually widens there (h, 2 h, 4 h, each ending at L): ``ahead`` then solves the
        candidates of the windows left to the loop in one batch when the first window
        reaches the tip, and ``score`` takes each window from it (the same candidates, the
        same warm start, so the same scores as one call per window)."""
        s0, sig = self._track
        h = min(max(sig, 0.3e-3), 3e-3)
        c = min(max(s0, h), L - h)
        at_tip = False  # the windows at the tip solved ahead
        for k in range(3):
            if ahead is not None and not at_tip and k < 2 and c == L - h:
                at_tip = True
                wins, hk, ck = [], h, c
                for _ in range(3 - k):
                    wins += [ck - hk, ck, ck + hk]
                    hk = min(2 * hk, L / 4)
                    ck = min(max(L - hk, hk), L - hk)
                ahead(np.array(list(dict.fromkeys(wins))))
            s = np.array([c - h, c, c + h])
            got = score(s)
            if got is None:
                return self._lost("budget")
            res, sc = got  # (the window's slots in the update's cache, their scores)
            if not sc.converged.all():
                return self._lost("solve")
            i = int(sc.cost.argmin())
            birge = max(1.0, float(sc.chi2[i]) / dof)
            if float(sc.chi2[i]) / dof > self.lost_chi2:
                return self._lost("chi2")
            if i == 1 and s[2] >= self._tip_face:
                # the window reaches the tip face (a free-direction candidate: the score is
                # not smooth there): the interval from the profile, widened until it fits
                lo, hi = interval_from_profile(s, sc.cost, 1, CHI2_95 * birge)
                if lo != s[0] and hi != s[2]:
                    return (float(s[1]), lo, hi, 1, res, sc, max(hi - lo, 0.3e-3) / 3.92)
                h = min(2 * h, L / 4)
                c = min(max(float(s[1]), h), L - h)
                continue
            if i == 1:
                x0, a = parabola(s, sc.cost)
                if not math.isfinite(x0):
                    return self._lost("not convex")
                half = math.sqrt(CHI2_95 * birge / a)
                x = min(max(x0, 0.0), L)
                return (x, max(x - half, 0.0), min(x + half, L), i, res, sc, math.sqrt(birge / a))
            edge = s[i]
            if edge <= 0.0 or edge >= L:  # the minimum at the robot's end: s there
                lo, hi = interval_from_profile(s, sc.cost, i, CHI2_95 * birge)
                far = s[2] if i == 0 else s[0]
                if lo != far and hi != far:
                    return (float(edge), lo, hi, i, res, sc, max(hi - lo, 0.3e-3) / 3.92)
                h = min(2 * h, L / 4)  # the level not reached inside: a wider window
            c = min(max(float(edge), h), L - h)  # the window moves toward the minimum
        if self.one_sided_tip and i == 1 and s[2] >= self._tip_face and lo != s[0]:
            # the last window at the tip holds a minimum whose interval closes proximally
            # and reaches the tip: the end cut bounds it ([lo, L], one-sided); the location
            # the parabola's vertex in the window, the track's sigma at least the half-width
            # the widening reached (the next update's first window starts that wide)
            x0, a = parabola(s, sc.cost)
            if math.isfinite(x0):
                x = min(max(x0, float(s[0])), float(s[2]))
                return (x, min(lo, x), L, 1, res, sc, max(math.sqrt(birge / a), float(s[2] - s[1])))
        return self._lost("moved")

    def _lost(self, why: str) -> None:
        """Count a lost track by its reason (``self.reacquired``: diagnostics)."""
        self.reacquired[why] = self.reacquired.get(why, 0) + 1
