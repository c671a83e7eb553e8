"""Closed-loop runs on the interactive plant: references, the run, its statistics.

:func:`run_control` builds :class:`ccrobot.runtime.plant.PlantBackend`, the loop's tension
stage (the bench's calibration, tared over the plant's rest window), the estimate stage (the
shape from the measured tensions for tracking; the contact estimator for force control),
one controller of :mod:`ccrobot.control.closed_loop`, and runs :func:`ccrobot.runtime.run_loop`
with the controller as its ``command``. The statistics compare the plant's truth (its own
tip and contact force at every solve) with the reference: the controller never sees it.

References (:func:`reference_from_spec`), in the base frame, starting when the rest window
ends: ``circle`` (radius ``radius`` in the plane normal to the base axis, centred on it),
``line`` (along x through the axis, ``x = radius sin(2 pi f t)``), each at the height a
uniform arc reaches at its lateral offset ``r``: ``z = z_rest - 2 r^2 / (3 L)``; the offset
ramps from 0 over ``ramp_s`` (a smooth step, the angle already turning), so the reference's
velocity is continuous. A FILE is a CSV with the header ``t_s,x_mm,y_mm,z_mm`` (time from the
end of the rest window, increasing; positions in the base frame), interpolated linearly and
held after its last row.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccrobot.control.closed_loop import ForceRegulator, Limits, TipTracker
from ccrobot.robot import load_robot
from ccrobot.runtime.estimate import ContactFromTensions, ShapeFromTensions, TensionStage
from ccrobot.runtime.loop import run_loop
from ccrobot.runtime.plant import PlantBackend, PlantParams, Probe
from ccrobot.runtime.sim import Faults
from ccrobot.statics import Solver

__all__ = ["ControlOptions", "check_reachable", "reference_from_spec", "run_control"]

#: Largest distance of a FILE reference point from the rest tip [m].
MAX_REACH = 15e-3
#: The reference is checked reachable (the inverse statics) at this many times of the run.
REACH_CHECKS = 17


def _smooth(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x), 6 * x * (1 - x)


def reference_from_spec(spec: str, rest_tip, length: float, *, radius: float = 2.5e-3,
                        frequency: float = 0.25, ramp_s: float = 1.0):  # fmt: skip
    """``reference(t)`` -> (position (3,) [m], velocity (3,) [m/s]) for ``spec`` ("circle",
    "line" or a CSV path; see the module docstring); ``t`` from the end of the rest window."""
    p0 = np.asarray(rest_tip, dtype=float)
    w = 2 * math.pi * frequency
    if spec in ("circle", "line"):
        if not (0 < radius <= 10e-3) or not (0 < frequency <= 5.0):
            raise ValueError(f"--radius-mm {radius * 1e3:g} / --frequency-hz {frequency:g}: "
                             "must be in (0, 10] mm and (0, 5] Hz")  # fmt: skip

        def ref(t: float):
            s, ds = _smooth(t / ramp_s) if ramp_s > 0 else (1.0, 0.0)
            r, dr = radius * s, radius * ds / ramp_s if ramp_s > 0 else 0.0
            if spec == "circle":
                c, sn = math.cos(w * t), math.sin(w * t)
                xy, vxy = r * np.array([c, sn]), dr * np.array([c, sn]) + r * w * np.array([-sn, c])
                lat, dlat = r, dr
            else:
                sn = math.sin(w * t)
                xy = np.array([r * sn, 0.0])
                vxy = np.array([dr * sn + r * w * math.cos(w * t), 0.0])
                lat, dlat = xy[0], vxy[0]
            z = -2 * lat * lat / (3 * length)
            dz = -4 * lat * dlat / (3 * length)
            return p0 + np.array([xy[0], xy[1], z]), np.array([vxy[0], vxy[1], dz])

        return ref
    return _file_reference(Path(spec), p0)


def _file_reference(path: Path, p0: np.ndarray):
    if not path.is_file():
        raise FileNotFoundError(f"--trajectory {str(path)!r}: no such file (circle, line or "
                                "a CSV t_s,x_mm,y_mm,z_mm)")  # fmt: skip
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    head = [h.strip() for h in rows[0]] if rows else []
    if head != ["t_s", "x_mm", "y_mm", "z_mm"]:
        raise ValueError(f"{path}: header {head!r}: must be t_s,x_mm,y_mm,z_mm")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    except ValueError as e:
        raise ValueError(f"{path}: {e}: every value must be a number") from None
    if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != 4:
        raise ValueError(f"{path}: must have at least 2 rows of 4 values")
    if not np.all(np.isfinite(data)):
        row = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0]) + 2
        raise ValueError(f"{path}: line {row}: values must be finite")
    t, p = data[:, 0], data[:, 1:] * 1e-3
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError(f"{path}: t_s must start at >= 0 and increase")
    far = np.linalg.norm(p - p0, axis=1)
    if np.any(far > MAX_REACH):
        i = int(np.argmax(far))
        raise ValueError(f"{path}: line {i + 2}: {far[i] * 1e3:.1f} mm from the rest tip: "
                         f"must be within {MAX_REACH * 1e3:g} mm")  # fmt: skip
    v = np.gradient(p, t, axis=0)

    def ref(tq: float):
        if tq >= t[-1]:
            return p[-1].copy(), np.zeros(3)
        tq = max(tq, t[0])
        i = int(np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.size - 2))
        a = (tq - t[i]) / (t[i + 1] - t[i])
        return (1 - a) * p[i] + a * p[i + 1], v[i]

    return ref


def check_reachable(solver: Solver, points: np.ndarray, limits: Limits, what: list[str]) -> None:
    """ValueError when a reference point (n, 3) [m] is out of reach within ``limits`` (the
    pretension floor, the per-cable maximum, the strain limit): the inverse statics
    (:func:`ccrobot.control.inverse`, one batch) must meet each within 0.05 mm; ``what``
    names each point in the message."""
    from ccrobot.control import InverseStatus, inverse

    res = inverse(solver, points, pretension=limits.floor, limits=limits.max_tension,
                  strain_limit=limits.strain_limit, tol_mm=0.05)  # fmt: skip
    bad = np.flatnonzero(np.asarray(res.status) != InverseStatus.OK)
    if bad.size:
        i = int(bad[np.argmax(np.asarray(res.error_mm)[bad])])
        raise ValueError(
            f"{what[i]}: out of reach by {float(np.asarray(res.error_mm)[i]):.2f} mm within "
            f"the tension limits [{limits.floor:g}, {limits.max_tension:g}] N and the strain "
            f"limit ({InverseStatus(int(res.status[i])).name})"
        )


@dataclass(frozen=True)
class ControlOptions:
    """One closed-loop run (SI; the CLI converts).

    ``mode`` "track" (``trajectory``: circle, line or a CSV path; ``radius`` [m],
    ``frequency`` [Hz], ``ramp_s`` [s]) or "force" (``newton`` [N] against a probe at
    ``probe_gap`` [m] from the rest tip along ``direction``); ``duration_s`` of control after
    the plant's rest window; ``realtime`` paces on the host clock; ``faults`` the sim's
    rehearsals; ``limits`` the command path's."""

    mode: str = "track"
    robot: str = "dual"
    trajectory: str = "circle"
    radius: float = 2.5e-3
    frequency: float = 0.25
    ramp_s: float = 1.0
    newton: float = 0.1
    direction: tuple = (1.0, 0.0, 0.0)
    probe_gap: float = 1.0e-3
    duration_s: float = 5.0
    settle_s: float = 2.0
    realtime: bool = False
    seed: int = 0
    faults: tuple = ()
    limits: Limits = field(default_factory=Limits)
    plant: PlantParams = field(default_factory=PlantParams)
    log: str | None = None
    safe_state: str = "hold"

    def __post_init__(self):
        if self.mode not in ("track", "force"):
            raise ValueError(f"mode = {self.mode!r}: must be track or force")
        if not (math.isfinite(self.duration_s) and 0 < self.duration_s <= 3600):
            raise ValueError(f"--duration-s {self.duration_s!r}: must be in (0, 3600] s")
        if not (math.isfinite(self.probe_gap) and 0 <= self.probe_gap <= 10e-3):
            raise ValueError(f"--probe-gap-mm {self.probe_gap * 1e3!r}: must be in [0, 10] mm")


def run_control(opts: ControlOptions):
    """Run ``opts``; returns (the statistics of ``stats.json`` (dict), the loop's
    :class:`~ccrobot.runtime.loop.LoopStats`, the :class:`PlantBackend` with its truth)."""
    robot = load_robot(opts.robot)
    rest = Solver(robot).solve(np.full(8, opts.plant.pretension))
    rest_tip = np.asarray(rest.tip_position, dtype=float)
    params = opts.plant
    if opts.mode == "force":
        d = np.asarray(opts.direction, dtype=float) / np.linalg.norm(opts.direction)
        probe = Probe(position=tuple(rest_tip + opts.probe_gap * d), normal=tuple(-d))
        params = PlantParams(**{**params.__dict__, "probe": probe})
    faults = Faults.from_specs(opts.faults) if opts.faults else None
    if opts.mode == "track":  # bad input before any work
        ref0 = reference_from_spec(opts.trajectory, rest_tip, robot.length, radius=opts.radius,
                                   frequency=opts.frequency, ramp_s=opts.ramp_s)  # fmt: skip
        t_check = np.linspace(0.0, opts.duration_s, REACH_CHECKS)
        check_reachable(Solver(robot), np.array([ref0(t)[0] for t in t_check]), opts.limits,
                        [f"--trajectory {opts.trajectory}: the reference at {t:.2f} s"
                         for t in t_check])  # fmt: skip
    backend = PlantBackend(robot, params, seed=opts.seed, realtime=opts.realtime, faults=faults)
    t_start = params.rest_s
    tensions = TensionStage(backend.calibration, known_tension=backend.known_tension,
                            tare_duration=0.8 * params.rest_s, background=backend.live)  # fmt: skip
    if opts.mode == "track":
        controller = TipTracker(robot, lambda t: ref0(t - t_start), limits=opts.limits,
                                tau=params.drive_tau_s)  # fmt: skip
        estimator = ShapeFromTensions(robot)
        every = 5
    else:
        from ccrobot.estimation import ContactEstimator

        controller = ForceRegulator(robot, opts.newton, opts.direction, limits=opts.limits,
                                    tau=params.drive_tau_s, period=0.01)  # fmt: skip
        ce = ContactEstimator(
            robot,
            tare_duration=0.8 * params.rest_s,
            load_direction=-np.asarray(controller.direction),
            load_direction_std=0.05,
            # contact called by the force's test alone: the regulator presses where it
            # approaches, so a contact that only the moments reveal (light, far along the
            # robot) is none it regulates (on single readings the moments' test put the mean
            # error on the perturbed plant at 10.4 mN against 9.4 without; on the averaged
            # readings both give 2.6 mN: docs/control.md)
            moment_chi2=1e12,
        )
        # every reading between two estimates goes into the next one (the estimator's mean of
        # the block): the estimate's white noise over the 10 readings
        estimator = ContactFromTensions(ce, rest_tension=backend.known_tension,
                                        average=True)  # fmt: skip
        every = 10

    def command(reading, est):
        if reading.frame.time < t_start:
            return None  # the rest window: the tare
        return controller(reading, est)

    log = None
    if opts.log:
        from ccrobot.runtime.log import SessionLog

        log = SessionLog(opts.log, {"backend": "plant", "robot": robot.name, "mode": opts.mode,
                                    "description": "ccrobot control: closed-loop run"})  # fmt: skip
    out = None
    try:
        with backend:
            stats = run_loop(backend, tensions, estimator, duration_s=t_start + opts.duration_s,
                             log=log, command=command, estimate_every=every,
                             safe_state=opts.safe_state)  # fmt: skip
        out = _summary(opts, backend, controller, stats, t_start)
    finally:
        estimator.close()
        if log is not None:  # the run's statistics in the log's meta (none if it failed)
            log.close({"stats": out or {}})
    return out, stats, backend


def _summary(opts, backend, controller, stats, t_start) -> dict:
    tr = backend.truth
    t = np.array([r[0] for r in tr])
    tip = np.array([r[1] for r in tr])
    force = np.array([r[2] for r in tr])
    tension = np.array([r[3] for r in tr])
    strain = np.array([r[4] for r in tr])
    out = {"mode": opts.mode, "tracking_rms_mm": None, "tracking_max_mm": None,
           "force_error_mean_mN": None, "force_max_N": None}  # fmt: skip
    if opts.mode == "track":
        sel = t >= t_start + opts.ramp_s
        ref = np.array([controller.reference(x)[0] for x in t[sel]])
        err = np.linalg.norm(tip[sel] - ref, axis=1) if ref.size else np.zeros(0)
        if err.size:
            out["tracking_rms_mm"] = float(np.sqrt(np.mean(err**2)) * 1e3)
            out["tracking_max_mm"] = float(np.max(err) * 1e3)
    else:
        d = controller.direction
        push = -force @ d  # the probe's push against the pressing direction [N]
        sel = t >= t_start + opts.settle_s
        if np.any(sel):
            out["force_error_mean_mN"] = float(np.mean(np.abs(push[sel] - opts.newton)) * 1e3)
        out["force_max_N"] = float(np.max(push)) if push.size else None
    on = t >= t_start
    out.update(
        tension_max_N=float(np.max(tension[on])) if np.any(on) else None,
        strain_max=float(np.max(strain[on])) if np.any(on) else None,
        rate_hz=float(stats.frames / stats.sim_time_s) if stats.sim_time_s > 0 else 0.0,
        latency_p99_ms=float(np.percentile(stats.latency_ms, 99))
        if stats.latency_ms.size
        else None,
        safe_state_events=len(stats.safe_state_events),
        safe_state_reasons=[e["reason"] for e in stats.safe_state_events],
        commands_clamped=int(controller.clamped),
        control_steps=int(controller.steps),
        plant_failures=int(backend.plant_failures),
        realtime=bool(opts.realtime),
    )
    return out
