"""The ``probe`` protocol: a rigid probe presses the bending two-segment robot.

The drive runs the plane-C stroke of the ``contact`` protocol (dual robot, 45/-135 deg, one
cycle, the robot horizontal with gravity against the bend, no tip weight) while a rigid probe
presses the tube surface at ``n_presses`` arc lengths drawn per seed over the whole robot (one
near the base, one on the side near the tip, the others spread over both segments), each at a
material angle drawn over the circle, with a peak force drawn from 0.05-0.5 N: force 0 -> peak
-> 0 (loading and unloading), then a gap with no contact before the next press. The probe pushes
along the inward surface normal at its point of the truth shape it touches down on (the press's
unloaded first knot; its push direction, held over the press); a contact transmits only what its
friction allows, so as the tube turns under the probe (the stroke, and the press's own
deflection: up to 45 deg near the tip at 0.5 N) the force leans from the surface's current
normal toward that push direction by at most the friction coefficient :data:`PROBE_FRICTION`
(the edge of the friction cone, the probe's tip slipping), solved with the knot's shape by a
damped fixed point (:func:`force_in_friction_cone`; a knot whose fixed point has not settled
after ``CONE_SOLVES`` solves keeps its last converged one: 6 deg past the cone's edge at the
peak of the 0.5 N press at the tip of the quick session of seed 3, the one such knot in the
quick sessions of seeds 1-8 and the full ones of seeds 7 and 8); the truth
(:class:`ccrobot.twin.Truth`, the Cosserat rod) carries the force at its true arc length (on a
ring or on a notch beam). Truth per knot: ``contact_force`` (base frame), ``contact_s``,
``contact_theta``, ``in_contact``; between knots the sensors interpolate linearly, so the force
ramps linearly inside a press and is 0 between presses.
"""

from __future__ import annotations

import math

import numpy as np

from ccrobot.frames import Recording
from ccrobot.statics import Contact
from ccrobot.twin.actuation import (
    Drive,
    cable_displacement_from_travel,
    home_state,
    solve_actuation,
)
from ccrobot.twin.protocols import Protocol, TruthTrajectory, run_protocol
from ccrobot.twin.truth import make_truth

__all__ = [
    "BASE_RANGE",
    "PROBE_FORCE_RANGE",
    "TIP_RANGE",
    "PROBE_FRICTION",
    "draw_presses",
    "force_in_friction_cone",
    "probe_protocol",
    "run_probe",
]

PROBE_FORCE_RANGE = (0.05, 0.5)  # N, peak force of a press
#: press arc lengths near the base [fraction of the length L]
BASE_RANGE = (0.02, 0.10)
#: side presses near the tip: from this fraction of L to L less this distance [-, m] (the
#: tip cap's side, not its end face)
TIP_RANGE = (0.95, 0.2e-3)
#: friction coefficient of the probe's tip on the tube [-] (a steel tip on the nitinol tube's
#: surface): the tangential force a press can hold is at most this times its normal force
PROBE_FRICTION = 0.17
#: fixed point of a press knot's force direction and shape: at most this many solves, until
#: the surface normal moves less than this between two [rad]
CONE_SOLVES, CONE_TOL = 8, 2e-3
#: step of that fixed point toward the new shape's normal [-] (undamped it oscillates near
#: the tip, where 0.5 N turns the surface by tens of degrees)
CONE_DAMPING = 0.7
#: force fraction at the knots of one press (loading, then unloading)
PRESS_PROFILE = (0.0, 0.35, 0.7, 1.0, 0.7, 0.35, 0.0)


def probe_protocol(quick: bool = False) -> Protocol:
    """The drive schedule of the probe protocol (plane C, no tip weight)."""
    if quick:
        return Protocol("probe", "C", 0.0, 3.2e-3, 1.6e-3, 1, 0.5, 4)
    return Protocol("probe", "C", 0.0, 3.2e-3, 0.2e-3, 1, 1.0, 16)


def draw_presses(p: Protocol, robot_length: float, n: int, rng) -> list[tuple]:
    """(t_start, t_end, s, theta, peak) of each of ``n`` presses, drawn from ``rng`` (a new
    seed, a new set of places): one near the base (s in :data:`BASE_RANGE` x L), one on the
    side near the tip (:data:`TIP_RANGE`), the others one per equal stretch of the rest
    (both segments), in a shuffled order; material angles uniform over the circle, peak
    forces uniform over :data:`PROBE_FORCE_RANGE`. One press: anywhere in those ranges."""
    t0, t1 = p.rest, p.duration - p.rest
    slot = (t1 - t0) / n
    L = robot_length
    b0, b1 = BASE_RANGE[0] * L, BASE_RANGE[1] * L
    e0, e1 = TIP_RANGE[0] * L, L - TIP_RANGE[1]
    if n == 1:
        s_all = rng.uniform(b0, e1, 1)
    else:
        edges = np.linspace(b1, e0, n - 1)
        mid = rng.uniform(edges[:-1], edges[1:]) if n > 2 else np.empty(0)
        s_all = np.concatenate([[rng.uniform(b0, b1)], mid, [rng.uniform(e0, e1)]])
    rng.shuffle(s_all)
    theta = rng.uniform(0.0, 2 * math.pi, n)
    peak = rng.uniform(*PROBE_FORCE_RANGE, n)
    out = []
    for j in range(n):
        a = t0 + j * slot
        out.append(
            (a + 0.1 * slot, a + 0.8 * slot, float(s_all[j]), float(theta[j]), float(peak[j]))
        )
    return out


def _normal(result, robot, s: float, theta: float) -> np.ndarray:
    """Inward surface normal (3,) at (s, theta) of a truth shape, base frame."""
    from ccrobot.statics import model_arrays

    m = model_arrays(robot)
    k = int(np.clip(np.searchsorted(m.ring_start, s, side="right") - 1, 0, m.n_beams))
    straight = result is None or k == 0
    R = np.eye(3) if straight else np.asarray(result.T_base_beam_tip)[k - 1, :3, :3]
    a = theta - float(m.ring_frame_twist[k])
    return -(R @ np.array([math.cos(a), math.sin(a), 0.0]))


def force_in_friction_cone(push: np.ndarray, normal: np.ndarray, mu: float) -> np.ndarray:
    """The unit direction (3,) of a frictional contact's force for a probe pushing along
    ``push`` (3,) on a surface of inward unit ``normal`` (3,): ``push`` itself while its
    tangential part is at most ``mu`` times its normal part (it sticks), else the edge of
    the friction cone nearest it, (n + mu t) / sqrt(1 + mu^2) with t the unit tangential
    direction of ``push`` (it slips); the normal when ``push`` points away from the surface.

    >>> force_in_friction_cone(np.array([0.0, 0.6, 0.8]), np.array([0.0, 0.0, 1.0]), 0.2)
    array([0.        , 0.19611614, 0.98058068])
    """
    d = np.asarray(push, dtype=float)
    n = np.asarray(normal, dtype=float)
    dn = float(d @ n)
    tang = d - dn * n
    t = float(np.linalg.norm(tang))
    if dn > 0 and t <= mu * dn:
        return d / float(np.linalg.norm(d))
    if t == 0.0:
        return n.copy()
    return (n + mu * tang / t) / math.sqrt(1.0 + mu * mu)


def solve_probe_trajectory(
    p: Protocol, truth, drive: Drive, presses: list, progress=None
) -> TruthTrajectory:
    """Truth at the knots: the rest, each press's profile, rest at the end (warm-started, in
    order, capstan friction with memory); ``progress(done, total)`` after each knot."""
    times, prof = [0.0, p.rest], [(None, 0.0), (None, 0.0)]
    for j, (a, b, _s, _th, _pk) in enumerate(presses):
        for q, f in zip(np.linspace(a, b, len(PRESS_PROFILE)), PRESS_PROFILE, strict=True):
            times.append(float(q))
            prof.append((j, f))
    times.append(p.duration)
    prof.append((None, 0.0))
    t = np.array(times)
    u, _ = p.travel_at(t)
    unl = np.zeros(t.size, dtype=bool)
    for i in range(1, t.size):
        unl[i] = u[i] < u[i - 1] or (u[i] == u[i - 1] and unl[i - 1])
    home = home_state(truth.robot, drive, truth.solver)
    results, x0, t0 = [], None, None
    k = t.size
    force = np.zeros((k, 3))
    s_c = np.full(k, np.nan)
    th_c = np.full(k, np.nan)
    touch = np.zeros(k, dtype=bool)
    normal, current = None, None
    for i, (ui, ul) in enumerate(zip(u, unl, strict=True)):
        j, frac = prof[i]
        if j is not None:
            _a, _b, s, theta, peak = presses[j]
            if current != j:  # the press starts: its push direction is the normal of
                normal, current = None, j  # the shape it touches down on (this knot's)
            if frac > 0:
                s_c[i], th_c[i], touch[i] = s, theta, True

        knot = {
            "solver": truth.solver,
            "home": home,
            "x0": x0,
            "t0": t0,
            "unloading": bool(ul),
            "previous": x0,
        }
        disp = cable_displacement_from_travel(ui * p.pattern)

        def solve(contact, disp=disp, knot=knot):
            return solve_actuation(truth.robot, disp, drive, contact=contact, **knot)

        if not touch[i]:
            a = solve(None)
            if j is not None and normal is None:  # the touch-down (the press's zero knot)
                normal = _normal(a.statics if a.converged else x0, truth.robot, s, theta)
        else:  # the force in the friction cone of the surface as the knot's shape leaves it
            # (a damped fixed point; a solve that fails after a converged one keeps that one)
            n_now, kept = _normal(x0, truth.robot, s, theta), None
            for _ in range(CONE_SOLVES):
                f = frac * peak * force_in_friction_cone(normal, n_now, PROBE_FRICTION)
                a = solve(Contact(f, s=s, theta=theta))
                if not a.converged:
                    break
                kept = (f, a)
                n_new = _normal(a.statics, truth.robot, s, theta)
                if math.acos(min(1.0, float(n_new @ n_now))) < CONE_TOL:
                    break
                n_now = n_now + CONE_DAMPING * (n_new - n_now)
                n_now = n_now / float(np.linalg.norm(n_now))
            force[i], a = kept if kept is not None else (f, a)
        if a.converged:
            x0, t0 = a.statics, a.tensions
        results.append(a)
        if progress is not None:
            progress(len(results), len(u))
    contact = {"contact_force": force, "contact_s": s_c, "contact_theta": th_c, "in_contact": touch}
    return TruthTrajectory(t, u, unl, results, contact)


def run_probe(
    *,
    seed: int = 0,
    noise: bool = True,
    quick: bool = False,
    n_presses: int = 12,
    drive: Drive | None = None,
    progress=None,
) -> Recording:
    """Simulate the probe protocol and return its session (``run_protocol``'s streams, the
    truth with the contact fields). ``quick``: a faster stroke, 4 presses by default;
    ``progress(done, total)`` after each truth knot."""
    if isinstance(n_presses, bool) or not isinstance(n_presses, int) or not 1 <= n_presses <= 60:
        raise ValueError(f"n_presses = {n_presses!r}: must be an integer in [1, 60]")
    p = probe_protocol(quick)
    drive = drive or Drive()
    truth = make_truth(p.robot, seed=seed, gravity=p.gravity)
    rng = np.random.default_rng([seed, 7])
    presses = draw_presses(p, truth.robot.length, n_presses, rng)
    traj = solve_probe_trajectory(p, truth, drive, presses, progress)
    rec = run_protocol(p, seed=seed, noise=noise, drive=drive, trajectory=traj, truth=truth)
    meta = dict(rec.meta)
    meta["truth"] = dict(meta["truth"])
    meta["truth"]["contact"] = {
        "location": "rigid probe on the tube surface, pushing along the inward normal at "
        f"the press's start, the force inside the friction cone (mu {PROBE_FRICTION})",
        "presses": [
            {
                "t_start_s": a,
                "t_end_s": b,
                "s_mm": s * 1e3,
                "theta_deg": math.degrees(th),
                "peak_N": pk,
            }
            for a, b, s, th, pk in presses
        ],
    }
    return Recording(rec.kind, rec.streams, meta)
