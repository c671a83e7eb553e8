"""The truth model of the simulated bench: the highest-fidelity model in the package plus the
effects a real robot has and the fast models leave out.

The truth is the Cosserat rod (:func:`ccrobot.baselines.rod.solve_rod`, Simo-Reissner: shear,
extension, bending about both axes, torsion) with the robot's superelastic law applied per
section, at ``steps_per_beam = 8`` RK4 steps per notch beam, on a *truth robot* derived from a
preset:

================================  ==========================================================
effect                            size (defaults; docs/twin.md)
================================  ==========================================================
ring-root compliance              effective beam length h + 2 dL, dL = 0.375 w per root
                                  (model.md 6: 0.35-0.4 w reproduces finite elements)
web depth refitted                one b for both segments (one cutting process), chosen so
                                  segment A keeps the preset's operating range: the preset's
                                  fitted b absorbs the root compliance for w = 0.6 mm only
manufacturing spread              per-beam thickness factors N(1, 2 %) (seeded, clipped at 3
                                  sigma): +-12 um on 0.6 mm, about 6 % bending stiffness/beam
gravity on the robot body         NiTi 6450 kg/m^3 over the tube geometry (0.35 mm wall):
                                  0.28 g (single), 0.56 g (dual); lumped as 3/4 of the weight
                                  at L/3 and 1/4 at the tip (exact total force, base moment and
                                  mid-length moment of a uniform load)
tip weight                        the protocol's calibrated weight, a dead tip force
cable stretch                     in the actuation-space solve (:mod:`ccrobot.twin.actuation`)
================================  ==========================================================

The robot lies horizontal (its axis perpendicular to gravity) and bends upward, so gravity
acts in the bending plane against the bend, as in ``ccrobot compare``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ccrobot.baselines.rod import solve_rod
from ccrobot.robot import load_robot
from ccrobot.robot.description import Robot
from ccrobot.statics import Contact, StaticsResult
from ccrobot.units import G

NITI_DENSITY = 6450.0  # kg/m^3
WALL_THICKNESS = 0.35e-3  # m, tube wall (model.md 1: two webs of wall thickness, b = 0.70 mm)
ROOT_FACTOR = 0.375  # dL / w per root (model.md 6: 0.35-0.4)
THICKNESS_SPREAD = 0.02  # relative RMS of the beam thickness
TRUTH_STEPS_PER_BEAM = 8
# Web depth of the truth robot [m], None: the preset's. The presets of statics v2
# carry the ring-root compliance (root_length 0.35-0.375 w) and a web depth fitted
# with it, so the truth keeps their b (before, with root-less presets, b was refitted so that
# the truth bent segment A as far as the preset at C1 = 9.5 N: 0.1857 mm, fit_truth_web_depth).
TRUTH_WEB_DEPTH = None


def body_mass(robot: Robot) -> float:
    """Mass of the notched tube [kg] from its geometry: full tube section over the rings
    (wall ``WALL_THICKNESS``), two webs (depth 2 x wall, thickness w) over the beams."""
    Do = robot.outer_diameter
    ring_area = math.pi / 4 * (Do**2 - (Do - 2 * WALL_THICKNESS) ** 2)
    volume = robot.tip_cap_length * ring_area
    for seg in robot.segments:
        volume += (seg.gap + seg.n_beams * seg.ring_length) * ring_area
        volume += seg.n_beams * seg.beam_height * 2 * WALL_THICKNESS * seg.beam_thickness
    return NITI_DENSITY * volume


@dataclass(frozen=True, eq=False)
class Truth:
    """The truth model: a derived robot and how it is solved.

    Attributes
    ----------
    robot : Robot
        The truth robot (root compliance, refitted web depth, seeded thickness spread).
    preset : Robot
        The preset it was derived from (what the fast models use).
    gravity : ndarray, shape (3,)
        Gravity direction in the base frame (unit vector), or zeros for none.
    mass : float
        Body mass [kg] (gravity on the robot; 0 disables it).
    steps_per_beam : int
        RK4 steps per beam of the rod.
    seed : int
        Seed of the thickness spread.
    """

    robot: Robot
    preset: Robot
    gravity: np.ndarray
    mass: float
    steps_per_beam: int
    seed: int

    def body_loads(self) -> tuple[Contact | None, np.ndarray]:
        """Lumped gravity on the body: (contact at L/3, extra tip force [N], base frame)."""
        W = self.mass * G * np.asarray(self.gravity, dtype=float)
        if not np.any(W):
            return None, np.zeros(3)
        return Contact(force=0.75 * W, s=self.robot.length / 3, theta=0.0, radius=0.0), 0.25 * W

    def solve(
        self,
        tensions: Any,
        *,
        tip_force: Any = None,
        contact: Contact | None = None,
        unloading: bool = False,
        x0: Any = None,
        previous: Any = None,
        tol: float = 1e-9,
    ) -> StaticsResult:
        """Truth shape for proximal tensions (..., 8) [N], a dead tip force (3,) [N] (the
        tip weight; gravity on the body is added here), an optional ``contact`` (a probe: a
        dead force at its true arc length, on a ring or a notch beam) and the friction: with ``previous``
        (the truth at the previous instant) capstan friction with memory, each span sticking
        until its tension leaves the friction cone (:func:`ccrobot.baselines.rod.solve_rod`);
        without, the paper's law in the direction ``unloading``."""
        body, tip_body = self.body_loads()
        tf = tip_body if tip_force is None else tip_body + np.asarray(tip_force, dtype=float)
        # an external contact (the probe) at its true arc length, beside the body weight
        loads = [c for c in (body, contact) if c is not None]
        kw = dict(
            contact=loads[0] if len(loads) == 1 else (tuple(loads) or None),
            tip_force=tf if np.any(tf) else None,
            unloading=unloading,
            previous=previous,
            steps_per_beam=self.steps_per_beam,
            tol=tol,
        )
        res = solve_rod(self.robot, tensions, x0=x0, **kw)
        if x0 is not None and np.ndim(res.status) == 0 and not res.converged:
            cold = solve_rod(self.robot, tensions, **kw)  # from straight, load continuation
            if cold.converged:
                return cold
        return res

    def solver(self, robot: Robot, tensions: Any, **load: Any) -> StaticsResult:
        """:meth:`solve` with the solver signature of :mod:`ccrobot.twin.actuation`
        (``robot`` must be this truth's robot)."""
        if robot is not self.robot:
            raise ValueError("Truth.solver: robot must be the truth's own robot (truth.robot)")
        return self.solve(tensions, **load)


def truth_robot(
    preset: Robot,
    *,
    seed: int = 0,
    spread: float = THICKNESS_SPREAD,
    root_factor: float = ROOT_FACTOR,
    web_depth: float | None = TRUTH_WEB_DEPTH,
) -> Robot:
    """The truth robot derived from ``preset`` (see the module table).

    ``web_depth`` None keeps the preset's b; ``spread`` 0 gives nominal beams."""
    if not (math.isfinite(spread) and 0 <= spread <= 0.1):
        raise ValueError(f"spread = {spread!r}: must lie in [0, 0.1] (relative RMS)")
    if not (math.isfinite(root_factor) and 0 <= root_factor <= 1):
        raise ValueError(f"root_factor = {root_factor!r}: must lie in [0, 1] (dL / w)")
    rng = np.random.default_rng(seed)
    segs = []
    for seg in preset.segments:
        f = np.clip(1 + spread * rng.standard_normal(seg.n_beams), 1 - 3 * spread, 1 + 3 * spread)
        segs.append(
            replace(
                seg,
                root_length=root_factor * seg.beam_thickness,
                beam_depth=seg.beam_depth if web_depth is None else web_depth,
                beam_thickness_factors=tuple(float(x) for x in f) if spread > 0 else (),
            )
        )
    return replace(
        preset,
        name=f"{preset.name}-truth-{seed}",
        segments=tuple(segs),
        description=f"truth robot derived from {preset.name} (ccrobot.twin)",
    )


def make_truth(
    preset: str | Robot,
    *,
    seed: int = 0,
    gravity: Any = (0.0, 0.0, 0.0),
    steps_per_beam: int = TRUTH_STEPS_PER_BEAM,
    with_body_weight: bool = True,
    **kw: Any,
) -> Truth:
    """Build the truth model for a preset name or robot; ``gravity`` is the direction of
    gravity in the base frame (normalised here; zeros: no gravity)."""
    if not isinstance(with_body_weight, bool | np.bool_):
        raise TypeError(f"with_body_weight = {with_body_weight!r}: must be True or False")
    base = load_robot(preset) if isinstance(preset, str) else preset
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"gravity = {gravity!r}: must be 3 finite numbers (a direction)")
    n = np.linalg.norm(g)
    g = g / n if n > 0 else g
    robot = truth_robot(base, seed=seed, **kw)
    mass = body_mass(robot) if with_body_weight else 0.0
    return Truth(robot, base, g, mass, steps_per_beam, seed)


def fit_truth_web_depth(preset: str = "single", tension: float = 9.5) -> float:
    """Recompute ``TRUTH_WEB_DEPTH`` [m] (slow: a few dozen rod solves)."""
    from scipy.optimize import brentq

    from ccrobot.statics import solve

    base = load_robot(preset)
    t = np.zeros(8)
    t[0] = tension
    target = solve(base, t).tip_pose[2, 2]

    def gap(b: float) -> float:
        r = truth_robot(base, spread=0.0, web_depth=b)
        return solve_rod(r, t, steps_per_beam=TRUTH_STEPS_PER_BEAM).tip_pose[2, 2] - target

    b0 = base.segments[0].beam_depth  # the truth is softer at the preset's b: search above
    return float(brentq(gap, 1.1 * b0, 1.6 * b0, xtol=1e-8))
