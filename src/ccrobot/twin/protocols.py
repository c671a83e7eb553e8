"""The paper's experiment protocols on the simulated bench.

Every protocol drives the nominal cable travel ``u`` 0 -> ``travel_max`` -> 0 at constant
speed (``cycles`` times), after and before a rest at home (the tare window). Capstan k moves
``u * pattern[k]``; the patterns move the cables of the bending plane together with the cable
lengths of a constant-curvature bend (a cable at angle phi from the plane direction moves
``u cos(phi)``), so the antagonists pay out:

=======  ======  ==========  =====================  ==============================
case     robot   plane       pattern (capstans 1-4)  paper
=======  ======  ==========  =====================  ==============================
A        single  0/180 deg   (1, .707, 0, -.707)     Case 1, Fig. 4(d, e)
B        single  90/-90 deg  (0, .707, 1, .707)      Case 2, Fig. 4(f, g)
C        dual    45/-135 deg (.35, .75, .35, 0)      Case 3, Fig. 5(a, b)
=======  ======  ==========  =====================  ==============================

(plane C: C2 drives segment B and runs through A, so A's cables C1, C3 move less.) Loads 0 g
and 25 g at the tip; ``contact``: the reciprocating contact experiment (dual, plane C, a
20 g calibrated weight at the tip, two cycles; the contact force and location are known:
the weight and the tip). The robot lies horizontal; gravity acts in the bending plane against
the bend.

The truth is solved at knots every ``travel_max / knots_per_stroke`` of travel (warm-started,
in order) and interpolated in time for the sensors, which sample at their own rates.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ccrobot.frames import Recording
from ccrobot.twin import sensors
from ccrobot.twin.actuation import (
    Drive,
    cable_displacement_from_travel,
    home_state,
    solve_actuation,
)
from ccrobot.twin.sessions import make_session
from ccrobot.twin.truth import make_truth
from ccrobot.units import force_from_grams, mm_from_m

PLANES = {
    "A": ("single", 0.0, (1.0, math.sqrt(0.5), 0.0, -math.sqrt(0.5))),
    "B": ("single", 90.0, (0.0, math.sqrt(0.5), 1.0, math.sqrt(0.5))),
    "C": ("dual", 45.0, (0.35, 0.75, 0.35, 0.0)),
}


@dataclass(frozen=True)
class Protocol:
    """One experiment (SI units inside).

    Attributes
    ----------
    name : str;  plane : {"A", "B", "C"};  load_g : float, tip weight [g]
    travel_max : float [m];  speed : float [m/s];  cycles : int;  rest : float [s]
    knots_per_stroke : int, truth solves per stroke
    """

    name: str
    plane: str
    load_g: float = 0.0
    travel_max: float = 3.2e-3
    speed: float = 0.4e-3
    cycles: int = 1
    rest: float = 1.0
    knots_per_stroke: int = 16

    def __post_init__(self) -> None:
        if self.plane not in PLANES:
            raise ValueError(f"Protocol.plane = {self.plane!r}: must be one of {', '.join(PLANES)}")
        for name, lo, hi in (
            ("load_g", 0, 200),
            ("travel_max", 1e-5, 5e-3),
            ("speed", 1e-5, 0.1),
            ("rest", 0.1, 60),
        ):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(
                    f"Protocol.{name} = {v!r}: must lie in [{lo}, {hi}]"
                    + (" m" if name == "travel_max" else "")
                )
        if not (isinstance(self.cycles, int) and 1 <= self.cycles <= 10):
            raise ValueError(f"Protocol.cycles = {self.cycles!r}: must be an integer in [1, 10]")
        if not (isinstance(self.knots_per_stroke, int) and 2 <= self.knots_per_stroke <= 200):
            raise ValueError(
                f"Protocol.knots_per_stroke = {self.knots_per_stroke!r}: must be "
                "an integer in [2, 200]"
            )

    @property
    def robot(self) -> str:
        return PLANES[self.plane][0]

    @property
    def plane_deg(self) -> float:
        return PLANES[self.plane][1]

    @property
    def pattern(self) -> np.ndarray:
        return np.array(PLANES[self.plane][2])

    @property
    def gravity(self) -> np.ndarray:
        a = math.radians(self.plane_deg)
        return np.array([-math.cos(a), -math.sin(a), 0.0])

    @property
    def tip_force(self) -> np.ndarray:
        return force_from_grams(self.load_g) * self.gravity

    @property
    def duration(self) -> float:
        return 2 * self.rest + 2 * self.cycles * self.travel_max / self.speed

    def travel_at(self, time) -> tuple[np.ndarray, np.ndarray]:
        """Nominal travel [m] and direction (+1, -1, 0) at ``time`` [s]."""
        t = np.asarray(time, dtype=float) - self.rest
        T = self.travel_max / self.speed
        phase = np.clip(t, 0, 2 * self.cycles * T)
        k = np.mod(phase, 2 * T)
        u = self.speed * np.where(k <= T, k, 2 * T - k)
        moving = (t > 0) & (t < 2 * self.cycles * T)
        d = np.where(moving, np.where(k <= T, 1, -1), 0)
        return u, d.astype(np.int8)


def _case(plane: str, load: int) -> Protocol:
    return Protocol(f"{plane}-{load}g", plane, float(load))


PROTOCOLS = {p.name: p for p in (_case(pl, ld) for pl in "ABC" for ld in (0, 25))}
PROTOCOLS["contact"] = Protocol("contact", "C", 20.0, cycles=2)
REVERSAL_TRAVEL = 20e-6  # m of return travel over which the friction direction flips
TABLE2_CASES = ("A-0g", "A-25g", "B-0g", "B-25g", "C-0g", "C-25g")


#: Protocols whose gauges the bench reads through the hysteresis-aware calibration
#: (``quad_hyst``: the gauges' nonlinearity and Dahl hysteresis, fitted on calibration
#: sessions that run the bench's strokes, as a lab runs its perception experiments); the
#: shape protocols of Table 2 keep the linear calibration their documented numbers were made
#: with.
PERCEPTION_PROTOCOLS = ("contact", "probe")


def perception_calibration(p: Protocol) -> str:
    """The calibration kind the bench reads protocol ``p``'s gauges through."""
    return "quad_hyst" if p.name in PERCEPTION_PROTOCOLS else "linear"


def get_protocol(name: str) -> Protocol:
    """The protocol called ``name`` (ValueError listing the names otherwise)."""
    if name not in PROTOCOLS:
        raise ValueError(f"protocol {name!r}: must be one of {', '.join(PROTOCOLS)}")
    return PROTOCOLS[name]


@dataclass(frozen=True, eq=False)
class TruthTrajectory:
    """Truth at the knots: times [s], travel [m], unloading flags, and the actuation results."""

    time: np.ndarray
    travel: np.ndarray
    unloading: np.ndarray
    results: list
    contact: dict | None = None  # truth contact per knot (the probe protocol), else None


def _knots(p: Protocol):
    T = p.travel_max / p.speed
    n = p.knots_per_stroke
    times = [0.0]
    for c in range(p.cycles):
        t0 = p.rest + 2 * c * T
        times += list(t0 + np.linspace(0, T, n + 1)[(0 if c == 0 else 1) :])
        # friction reversal: a knot just after the top (cables stick over ~REVERSAL_TRAVEL)
        times += [t0 + T + REVERSAL_TRAVEL / p.speed]
        times += list(t0 + T + np.linspace(0, T, n + 1)[1:])
    times.append(p.duration)
    t = np.array(times)
    u, d = p.travel_at(t)
    # a knot carries the friction direction of the motion that brought the robot there
    unl = np.zeros(t.size, dtype=bool)
    for i in range(1, t.size):
        unl[i] = u[i] < u[i - 1] or (u[i] == u[i - 1] and unl[i - 1])
    return t, u, unl


def solve_truth_trajectory(p: Protocol, truth, drive: Drive, progress=None) -> TruthTrajectory:
    """Solve the truth at the protocol's knots, in order, warm-started, with capstan friction
    with memory: each knot's cable tensions stick or slip relative to the previous knot's
    (the first knot, from home, by the paper's loading law). The knot's friction flag
    (``unloading``) only picks the preconditioner of the actuation Newton.
    ``progress(done, total)`` after each knot."""
    t, u, unl = _knots(p)
    home = home_state(truth.robot, drive, truth.solver)
    results = []
    x0, t0 = None, None
    for ui, ul in zip(u, unl, strict=True):
        disp = cable_displacement_from_travel(ui * p.pattern)
        a = solve_actuation(
            truth.robot,
            disp,
            drive,
            solver=truth.solver,
            home=home,
            x0=x0,
            t0=t0,
            tip_force=p.tip_force if p.load_g > 0 else None,
            unloading=bool(ul),
            previous=x0,
        )
        if a.converged:
            x0, t0 = a.statics, a.tensions
        results.append(a)
        if progress is not None:
            progress(len(results), len(u))
    return TruthTrajectory(t, u, unl, results)


def sensed_wrench_of(result) -> np.ndarray:
    """(6,) the F/T sensor's wrench of a truth result (``sensed_wrench``: the robot, the
    cable entry guides and the cables' pulls toward the drives; docs/twin.md section 3)."""
    w = getattr(result, "sensed_wrench", None)
    if w is None:  # a StaticsResult without the field: the rod reports it in info
        w = result.info["sensed_wrench"]
    return np.asarray(w, dtype=float)


def _interp(t_knots, values, t):
    v = np.asarray(values)
    flat = v.reshape(v.shape[0], -1)
    out = np.column_stack([np.interp(t, t_knots, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape((len(t), *v.shape[1:]))


def _require_flag(name: str, value: object) -> None:
    """TypeError unless ``value`` is a bool (``"False"`` or 0 as a flag is a mistake)."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} = {value!r} ({type(value).__name__}): must be True or False")


def _contact_truth(p: Protocol, truth, traj: TruthTrajectory) -> dict:
    """The truth stream's contact fields per knot: the probe's (trajectory.contact), or the
    calibrated tip weight (on the backbone at the tip: no material angle), or none."""
    k = traj.time.size
    if traj.contact is not None:
        return dict(traj.contact)
    weight = p.load_g > 0
    return {
        "contact_force": np.tile(p.tip_force if weight else np.zeros(3), (k, 1)),
        "contact_s": np.full(k, truth.robot.length if weight else np.nan),
        "contact_theta": np.full(k, np.nan),
        "in_contact": np.full(k, weight),
    }


def run_protocol(
    name: str | Protocol,
    *,
    seed: int = 0,
    noise: bool = True,
    quick: bool = False,
    drive: Drive | None = None,
    trajectory: TruthTrajectory | None = None,
    truth=None,
    progress=None,
) -> Recording:
    """Simulate one experiment and return its session (every stream and the truth).

    Parameters
    ----------
    name : str or Protocol
        ``"A-0g"``, ..., ``"C-25g"``, ``"contact"`` (see :data:`PROTOCOLS`).
    seed : int
        Seeds the truth robot's thickness spread and every sensor; the same seed gives a
        bitwise identical session.
    noise : bool
        False: ideal sensors (true tensions, exact tracker and F/T), same truth.
    quick : bool
        Fewer truth knots (4 per stroke) and a faster stroke, for tests and smoke runs.
    trajectory, truth : optional
        A truth trajectory already solved for this protocol and seed (reused, e.g. for the
        noise-free twin of a session).
    progress : callable, optional
        ``progress(done, total)`` after each truth knot (the truth solves are the slow part).
    """
    _require_flag("noise", noise)
    _require_flag("quick", quick)
    p = get_protocol(name) if isinstance(name, str) else name
    if quick and isinstance(name, str):
        p = Protocol(p.name, p.plane, p.load_g, p.travel_max, 1.6e-3, p.cycles, 0.5, 4)
    drive = drive or Drive()
    if truth is None:
        truth = make_truth(p.robot, seed=seed, gravity=p.gravity)
    traj = trajectory or solve_truth_trajectory(p, truth, drive, progress)
    rng = np.random.default_rng([seed, 1]) if noise else None

    def stream_rng():
        return None if rng is None else np.random.default_rng(rng.integers(2**63))

    tk = traj.time
    ten_k = np.array([a.tensions for a in traj.results])
    stat = [a.statics for a in traj.results]
    tip_k = np.array([s.tip_pose for s in stat])
    wr_k = np.array([s.base_wrench for s in stat])
    sensed_k = np.array([sensed_wrench_of(s) for s in stat])  # what the Nano17 carries

    n = int(round(p.duration * sensors.GAUGE_RATE)) + 1
    t_fast = np.arange(n) / sensors.GAUGE_RATE
    u_fast, d_fast = p.travel_at(t_fast)
    cap = u_fast[:, None] * p.pattern[None, :]
    known = t_fast < p.rest - 0.05
    ten_fast = _interp(tk, ten_k, t_fast)
    g_rng, e_rng, f_rng, k_rng = stream_rng(), stream_rng(), stream_rng(), stream_rng()
    cal_kind = perception_calibration(p)
    tension_meas, counts, status = sensors.measure_tensions(
        ten_fast, t_fast, known, ten_k[0], g_rng, unit_seed=seed, calibration=cal_kind
    )
    enc, enc_counts = sensors.measure_encoder(cap, rng=e_rng)
    wr_meas, sat, _ = sensors.measure_wrench(_interp(tk, sensed_k, t_fast), t_fast, rng=f_rng)

    m = int(round(p.duration * sensors.TRACKER_RATE)) + 1
    t_trk = np.arange(m) / sensors.TRACKER_RATE
    slerp = Slerp(tk, Rotation.from_matrix(tip_k[:, :3, :3]))
    T_trk = np.zeros((m, 4, 4))
    T_trk[:, :3, :3] = slerp(np.clip(t_trk, tk[0], tk[-1])).as_matrix()
    T_trk[:, :3, 3] = _interp(tk, tip_k[:, :3, 3], t_trk)
    T_trk[:, 3, 3] = 1.0
    T_trk = sensors.measure_tip_pose(T_trk, rng=k_rng)

    rings = np.array(
        [
            np.concatenate([np.zeros((1, 3)), s.T_base_beam_tip[:, :3, 3], s.tip_pose[None, :3, 3]])
            for s in stat
        ]
    )
    gauges = {"time": t_fast, "tension": tension_meas, "known_state": known}
    if counts is not None:
        gauges["counts"], gauges["status"] = counts, status
    streams = {
        "command": {"time": t_fast, "capstan_travel": cap, "travel": u_fast, "direction": d_fast},
        "gauges": gauges,
        "encoder": {"time": t_fast, "capstan_travel": enc, "counts": enc_counts},
        "ft": {"time": t_fast, "wrench": wr_meas, "saturated": sat},
        "tracker": {"time": t_trk, "T_base_tip": T_trk},
        "truth": {
            "time": tk,
            "travel": traj.travel,
            "unloading": traj.unloading,
            "tension": ten_k,
            "T_base_tip": tip_k,
            "ring_position": rings,
            "base_wrench": wr_k,
            "cable_length_change": np.array([s.cable_length_change for s in stat]),
            "status": np.array([0 if a.converged else 1 for a in traj.results]),
            **_contact_truth(p, truth, traj),
        },
    }
    segs = truth.robot.segments
    meta = {
        "protocol": p.name,
        "case": p.name,
        "robot": p.robot,
        "load_g": float(p.load_g),
        "plane_deg": float(p.plane_deg),
        "seed": int(seed),
        "sensor_noise": bool(noise),
        "pretension_N": float(drive.pretension),
        "tension_calibration": {"kind": cal_kind, "unit_seed": int(seed)},
        "tip_force_N": p.tip_force.tolist(),
        "gravity": truth.gravity.tolist(),
        "truth": {
            "model": "cosserat rod (reissner), superelastic",
            "steps_per_beam": truth.steps_per_beam,
            "body_mass_g": truth.mass * 1e3,
            "root_length_mm": [mm_from_m(s.root_length) for s in segs],
            "web_depth_mm": [mm_from_m(s.beam_depth) for s in segs],
            "beam_thickness_factors": [list(s.beam_thickness_factors) for s in segs],
            "drive": asdict(drive),
            "contact": {
                "force_N": p.tip_force.tolist(),
                "s_mm": mm_from_m(truth.robot.length),
                "location": "tip (on the backbone): the calibrated weight",
            },
            "protocol": asdict(p),
        },
        "description": "simulated experiment (ccrobot.twin): not a measurement",
    }
    return make_session(meta, streams)
