"""Closed-loop control stages: tip tracking and contact-force regulation, and their limits.

Both controllers command the eight cable tensions of tension-controlled drives (the loop
writes them with ``backend.write_tensions``; :class:`ccrobot.runtime.plant.PlantBackend` is
such a backend). They run on the loop's estimate (the shape from the measured tensions, or
the contact estimator's result) and the reading's frame, know nothing of threads or clocks,
and never see a simulation's truth.

Tension coordinates: each antagonistic pair (C_k, C_k+4) has one signed differential
tension ``d_k``: the cable on its side carries ``floor + |d_k|``, its antagonist the floor
(the minimum tension effort). The model's tip Jacobian ``dp/dT`` (3, 8) at the command,
taken on the side each pair pulls, gives ``dp/dd`` (3, 4); a step of the tip ``dx`` maps to
``dd = J^T (J J^T + lambda^2 I)^-1 dx`` (damped least squares: the smallest tension change
that moves the tip by ``dx``; one redundant direction on a two-segment robot).

* :class:`TipTracker` - resolved-rate tracking with integral action: per control step
  ``dx = (v_ref + gain e + integral int(e)) dt`` with ``e = x_ref - x_fb``; ``x_fb`` the estimated tip (the shape from the
  measured tensions) corrected by the tracker when the frame carries one (the offset
  between the tracked and the estimated tip, low-pass filtered); the commanded tensions
  lead the drives' lag (``T + tau dT/dt``).
* :class:`ForceRegulator` - integral force control toward a probe along a pressing
  direction ``d``: the model tip is pushed along ``d`` at ``gain (F_ref - F) `` where ``F`` is
  the contact estimator's force on the robot against ``d``; the gain comes from the model's
  compliance along ``d``, so the force loop has the bandwidth ``bandwidth``.

:class:`Limits` is enforced in the command path of both (:func:`limit_tensions`): the
tension floor, a per-cable maximum, a rate limit per cable, and the strain limit (the model's
peak strain at the command; a step that would pass it is halved until it does not, else the
previous command is held). The watchdogs' safe state wins over all of this: the loop stops
writing commands at the trip.

Each controller is a stage: ``reset()``, ``step(reading, estimate)`` -> :class:`ControlCommand`
(``status`` a :class:`CommandStatus`, ``valid``, ``reason``, ``as_row()``); calling it is the
loop's ``command`` hook (the tensions, or None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ccrobot.robot import Robot
from ccrobot.statics import Solver

__all__ = [
    "CommandStatus",
    "ControlCommand",
    "ForceRegulator",
    "Limits",
    "TipTracker",
    "limit_tensions",
    "tip_jacobian",
]


class CommandStatus(IntEnum):
    """Status of one controller step (:attr:`ControlCommand.status`)."""

    SENT = 0  #: a command, within every limit as asked
    CLAMPED = 1  #: a command that a limit of the command path changed
    NO_FEEDBACK = 2  #: no fresh valid estimate (nothing commanded; the drives hold)
    NOT_DUE = 3  #: between control steps (nothing commanded)


@dataclass(frozen=True, eq=False)
class ControlCommand:
    """What a controller step returns (a :class:`ccrobot.frames.Stage` result).

    Attributes
    ----------
    time : float
        Frame time [s].
    tensions : ndarray (8,) or None
        Cable tensions to command [N]; None: nothing to write.
    status : CommandStatus
    reason : str
        Why nothing was commanded (empty otherwise).
    """

    time: float
    tensions: np.ndarray | None
    status: CommandStatus
    reason: str = ""

    @property
    def valid(self) -> bool:
        return self.tensions is not None

    def as_row(self) -> dict:
        T = np.full(8, np.nan) if self.tensions is None else self.tensions
        return {"tension": T, "status": int(self.status), "valid": self.valid}


@dataclass(frozen=True)
class Limits:
    """Safety limits of the command path (SI).

    Attributes
    ----------
    floor : float
        Least tension of every cable [N] (the pretension: no cable goes slack).
    max_tension : float
        Most tension of any cable [N] (default 4.3 N, the top of segment B's range).
    rate : float
        Largest tension change of one cable per second [N/s].
    strain_limit : float or None
        Largest peak strain of the model at a command (None: the robot's
        ``material.strain_limit``).
    """

    floor: float = 0.3
    max_tension: float = 4.3
    rate: float = 20.0
    strain_limit: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.floor) and 0.0 <= self.floor <= 20.0):
            raise ValueError(f"Limits.floor = {self.floor!r}: must be in [0, 20] N")
        if not (math.isfinite(self.max_tension) and self.max_tension > self.floor):
            raise ValueError(
                f"Limits.max_tension = {self.max_tension!r}: must be finite and above the "
                f"floor {self.floor} N"
            )
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"Limits.rate = {self.rate!r}: must be > 0 N/s")
        if self.strain_limit is not None and not (0 < self.strain_limit <= 0.5):
            raise ValueError(f"Limits.strain_limit = {self.strain_limit!r}: must be in (0, 0.5]")


def limit_tensions(T, T_prev, dt: float, limits: Limits, strain_of=None, strain_limit=None):
    """``T`` (8,) [N] within ``limits`` from the previous command ``T_prev`` (8,) after ``dt``
    [s]; ``strain_of(T)`` the model's peak strain at a command (None: not checked).

    Returns (tensions (8,), clamped: bool). Order: floor and maximum, then the rate limit
    (the step toward ``T`` shortened), then the strain limit (the step halved up to four
    times, else ``T_prev`` held)."""
    T = np.clip(np.asarray(T, dtype=float), limits.floor, limits.max_tension)
    raw = np.asarray(T, dtype=float)
    step = T - T_prev
    big = float(np.max(np.abs(step))) if step.size else 0.0
    top = limits.rate * dt
    if big > top:
        T = T_prev + step * (top / big)
    clamped = bool(np.any(raw != np.asarray(T)))
    if strain_of is not None and strain_limit is not None:
        for _ in range(4):
            if strain_of(T) <= strain_limit:
                break
            T, clamped = T_prev + 0.5 * (T - T_prev), True
        else:
            if strain_of(T) > strain_limit:
                T, clamped = np.array(T_prev, dtype=float), True
    return np.asarray(T, dtype=float), clamped


def tip_jacobian(solver: Solver, T, x0=None) -> tuple[np.ndarray, object]:
    """The model's tip-position Jacobian dp/dT (3, 8) [m/N] at tensions ``T`` (8,) and the
    solve there (:meth:`ccrobot.statics.Solver.jacobian`: central differences, the friction
    law of loading, no memory: the smooth response the integral action corrects);
    ``x0`` a warm start (a previous result)."""
    jac = solver.jacobian(np.asarray(T, dtype=float), x0=x0)
    return np.asarray(jac.tip_position, dtype=float), jac.result


def _pair_jacobian(J: np.ndarray, d: np.ndarray) -> np.ndarray:
    """dp/dd (3, 4) from dp/dT (3, 8): the column of the cable each pair pulls (both, half
    each, at d = 0)."""
    up, down = J[:, :4], -J[:, 4:]
    return np.where(d > 0, up, np.where(d < 0, down, 0.5 * (up + down)))


def tensions_from_pairs(d: np.ndarray, floor: float) -> np.ndarray:
    """Cable tensions (8,) [N] from the pairs' differential tensions (4,) [N]."""
    return np.concatenate([floor + np.maximum(d, 0.0), floor + np.maximum(-d, 0.0)])


def pairs_from_tensions(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    return T[:4] - T[4:]


class _Controller:
    """What both controllers share: the model, the limits, the pair coordinates, the
    command path. ``period`` [s]: the control step (the controller acts on the first
    estimate at least this long after its last step)."""

    #: The model's Jacobian is taken again every this many control steps (50 ms at 5 ms;
    #: it changes little between, the integral action takes up the rest; one costs 17
    #: solves at 1e-12, a few ms of CPU: the loop's largest single step).
    JACOBIAN_EVERY = 10

    def __init__(self, robot: Robot, limits: Limits | None, period: float, tau: float,
                 damping: float):  # fmt: skip
        if not (math.isfinite(period) and 1e-4 <= period <= 0.1):
            raise ValueError(f"control period = {period!r}: must be in [1e-4, 0.1] s")
        self.robot = robot
        self.solver = Solver(robot)
        self.limits = limits or Limits()
        self.strain_limit = (robot.material.strain_limit if self.limits.strain_limit is None
                             else self.limits.strain_limit)  # fmt: skip
        self.period = float(period)
        self.tau = float(tau)
        self.damping = float(damping)
        self.reset()

    def reset(self) -> None:
        self.d = np.zeros(4)
        self.T = tensions_from_pairs(self.d, self.limits.floor)
        self.out = self.T.copy()
        self.t_last: float | None = None
        self.clamped = 0  #: control steps whose command a limit changed
        self.steps = 0
        self._res = None
        self._J = None
        self.last: ControlCommand | None = None  #: the newest step's result

    def _strain_of(self, T) -> float:
        r = self.solver.solve(T, x0=self._res)
        return float(np.max(r.peak_strain)) if bool(r.converged) else math.inf

    def _step_tensions(self, dx: np.ndarray, dt: float) -> tuple[np.ndarray, bool]:
        """Move the command so that the model tip moves by ``dx`` (3,) [m]; limited."""
        if self._J is None or self.steps % self.JACOBIAN_EVERY == 0:
            J, res = tip_jacobian(self.solver, self.T, self._res)
            if bool(np.all(res.converged)) and np.all(np.isfinite(J)):
                self._J, self._res = J, res
        J = self._J if self._J is not None else np.zeros((3, 8))
        Jd = _pair_jacobian(J, self.d)
        A = Jd @ Jd.T + self.damping**2 * np.eye(3)
        dd = Jd.T @ np.linalg.solve(A, dx)
        T_new = tensions_from_pairs(self.d + dd, self.limits.floor)
        # the limits on the controller's own state (no wind-up), then on what is written:
        # the drives' lead added, limited again from the last command written
        T_lim, clamped = limit_tensions(T_new, self.T, dt, self.limits, self._strain_of,
                                        self.strain_limit)  # fmt: skip
        lead = self.tau * (T_lim - self.T) / dt if dt > 0 else 0.0
        out, clamped_out = limit_tensions(T_lim + lead, self.out, dt, self.limits,
                                          self._strain_of, self.strain_limit)  # fmt: skip
        clamped = clamped or clamped_out
        self.clamped += int(clamped)
        self.T = T_lim
        self.d = pairs_from_tensions(T_lim)
        self.out = out
        self.steps += 1
        return out, clamped

    def _command(self, t, dx_dt, dt) -> ControlCommand:
        out, clamped = self._step_tensions(dx_dt * dt, dt)
        status = CommandStatus.CLAMPED if clamped else CommandStatus.SENT
        return ControlCommand(t, out, status)

    def __call__(self, reading, estimate) -> np.ndarray | None:
        """The loop's ``command(reading, estimate)``: :meth:`step`'s tensions (8,) [N] or
        None; the step's result is kept in :attr:`last`."""
        self.last = self.step(reading, estimate)
        return self.last.tensions

    def _due(self, t: float) -> float | None:
        if self.t_last is None:
            self.t_last = t
            return None
        dt = t - self.t_last
        if dt < self.period - 1e-9:
            return None
        self.t_last = t
        return min(dt, 5 * self.period)


class TipTracker(_Controller):
    """Tip position tracking (see the module docstring).

    Parameters
    ----------
    robot : Robot
        The controller's model.
    reference : callable
        ``reference(t)`` -> (position (3,) [m], velocity (3,) [m/s]) in the base frame.
    limits : Limits, optional
    gain : float
        Gain of the tip error on the commanded tip rate [1/s].
    integral : float
        Gain of the error's time integral on the commanded tip rate [1/s^2] (removes the
        lag on a steady motion; ``gain^2 / 4``: critically damped).
    period : float
        Control step [s].
    tau : float
        The drives' time constant the command leads [s].
    tracker_blend : float
        Weight of each new tracker sample in the tracked-minus-estimated offset (0: the
        tracker is not used).
    damping : float
        Damped least squares' lambda [m/N].
    """

    def __init__(self, robot: Robot, reference, *, limits: Limits | None = None,
                 gain: float = 25.0, integral: float = 150.0, period: float = 0.005,
                 tau: float = 0.05, tracker_blend: float = 0.3,
                 damping: float = 1e-4):  # fmt: skip
        if not (math.isfinite(gain) and 0 < gain <= 500):
            raise ValueError(f"TipTracker gain = {gain!r}: must be in (0, 500] 1/s")
        if not (math.isfinite(integral) and 0 <= integral <= gain * gain):
            raise ValueError(f"TipTracker integral = {integral!r}: must be in [0, gain^2] 1/s^2")
        self.integral = float(integral)
        if not (0.0 <= tracker_blend <= 1.0):
            raise ValueError(f"TipTracker tracker_blend = {tracker_blend!r}: must be in [0, 1]")
        self.reference = reference
        self.gain = float(gain)
        self.tracker_blend = float(tracker_blend)
        super().__init__(robot, limits, period, tau, damping)

    def reset(self) -> None:
        super().reset()
        self.offset = np.zeros(3)
        self.error_integral = np.zeros(3)
        self._tracked = None

    def feedback(self, frame, estimate) -> np.ndarray | None:
        """The tip position used as feedback (3,) [m], None without a valid estimate."""
        if estimate is None or not estimate.valid or estimate.T_base_tip is None:
            return None
        p = np.asarray(estimate.T_base_tip, dtype=float)[:3, 3]
        tr = getattr(frame, "T_base_tip", None)
        if tr is not None and self.tracker_blend > 0 and np.all(np.isfinite(tr)):
            tr = np.asarray(tr, dtype=float)[:3, 3]
            if self._tracked is None or np.any(tr != self._tracked):  # a new tracker sample
                b = self.tracker_blend if self._tracked is not None else 1.0
                self.offset = (1 - b) * self.offset + b * (tr - p)
                self._tracked = tr
        return p + self.offset

    def step(self, reading, estimate) -> ControlCommand:
        """One control step on a reading's frame and the loop's estimate."""
        frame = reading.frame
        p = self.feedback(frame, estimate) if estimate.fresh else None
        if p is None:
            return ControlCommand(frame.time, None, CommandStatus.NO_FEEDBACK,
                                  "no fresh valid shape estimate")  # fmt: skip
        dt = self._due(frame.time)
        if dt is None:
            return ControlCommand(frame.time, None, CommandStatus.NOT_DUE, "not due")
        x_ref, v_ref = self.reference(frame.time)
        self.error = x_ref - p
        self.error_integral = self.error_integral + self.error * dt
        rate = v_ref + self.gain * self.error + self.integral * self.error_integral
        return self._command(frame.time, rate, dt)


class ForceRegulator(_Controller):
    """Contact-force regulation against a probe (see the module docstring).

    Parameters
    ----------
    robot : Robot
    newton : float
        The force to hold [N] (> 0).
    direction : array_like (3,)
        Pressing direction of the tip, base frame (normalised here).
    bandwidth : float
        The force loop's bandwidth [rad/s] (gain = bandwidth x the model's compliance
        along ``direction``).
    limits, period, tau, damping
        As :class:`TipTracker`.
    """

    def __init__(self, robot: Robot, newton: float, direction=(1.0, 0.0, 0.0), *,
                 limits: Limits | None = None, bandwidth: float = 3.0,
                 period: float = 0.005, tau: float = 0.05, damping: float = 1e-4):  # fmt: skip
        if not (math.isfinite(newton) and 0 < newton <= 2.0):
            raise ValueError(f"force setpoint = {newton!r} N: must be in (0, 2] N")
        d = np.asarray(direction, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            raise ValueError(f"pressing direction = {direction!r}: must be a nonzero 3-vector")
        if not (math.isfinite(bandwidth) and 0 < bandwidth <= 50):
            raise ValueError(f"force bandwidth = {bandwidth!r}: must be in (0, 50] rad/s")
        self.newton = float(newton)
        self.direction = d / np.linalg.norm(d)
        self.bandwidth = float(bandwidth)
        super().__init__(robot, limits, period, tau, damping)
        self.compliance = self._compliance()

    def _compliance(self) -> float:
        """The model's tip compliance along the pressing direction at rest [m/N] (the
        contact Jacobian of a force at the tip, :meth:`ccrobot.statics.Solver.jacobian`)."""
        jac = self.solver.jacobian(self.T, contact_s=self.robot.length, contact_radius=0.0)
        d = self.direction
        return max(float(d @ np.asarray(jac.contact, dtype=float) @ d), 1e-4)

    def measured(self, estimate) -> float | None:
        """The pressing force (N) from a contact estimate: the force on the robot against
        the pressing direction (0 when no contact is detected); None when invalid."""
        if estimate is None or not estimate.valid:
            return None
        ce = estimate.contact
        if ce is not None and not bool(getattr(ce, "contact", True)):
            return 0.0
        f = estimate.contact_force
        return None if f is None else float(-np.dot(np.asarray(f, float), self.direction))

    def step(self, reading, estimate) -> ControlCommand:
        """One control step on a reading's frame and the loop's (contact) estimate."""
        t = reading.frame.time
        F = self.measured(estimate) if estimate.fresh else None
        if F is None:
            return ControlCommand(t, None, CommandStatus.NO_FEEDBACK,
                                  "no fresh valid contact estimate")  # fmt: skip
        dt = self._due(t)
        if dt is None:
            return ControlCommand(t, None, CommandStatus.NOT_DUE, "not due")
        self.force = F
        rate = self.bandwidth * self.compliance * (self.newton - F)  # m/s of the model tip
        return self._command(t, rate * self.direction, dt)
