"""An interactive simulated plant: the bench's sensors on a robot that answers commands.

:class:`PlantBackend` is the ``sim`` backend (:class:`ccrobot.runtime.sim.SimBackend`: the
same gauge chain through the EL3164, capstan encoders, Nano17, faults, clock and PLC) on a
plant that follows the commanded cable tensions in real time instead of replaying a solved
protocol:

* **the plant is not the controller's model**: the fast TBCM (:class:`ccrobot.statics.Solver`)
  of the robot with perturbed parameters (:class:`PlantParams`: web depth +3 %, capstan
  friction coefficient +15 %, drive compliance +20 %), solved with friction memory
  (``previous=`` the last solve), so a small step sticks or slips as the hardware does;
* **drives**: eight tension-controlled cable drives (the PLC's inner tension loop), each a
  first-order lag on its commanded tension; the time constant is that of a proportional
  tension loop on a compliant cable, ``tau = c / K``, so it grows with the drive compliance:
  ``PlantParams.drive_tau_s`` at the robot file's compliance, times ``compliance_factor``;
* **encoders** read each capstan's cable displacement (the taut cable of its pair) through
  the plant's path lengths and cable stretch (:func:`ccrobot.twin.displacement_from_tensions`
  with the perturbed compliance); an optical **tracker** (20 Hz, 0.1 mm / 0.1 deg RMS,
  :class:`ccrobot.twin.sensors.Tracker`) fills ``Frame.T_base_tip``, held between samples;
* **a probe** (:class:`Probe`): a stiff spring wall that the tip presses on: force
  ``k max(0, -(p_tip - p_wall) . n) n`` on the robot at the tip, carried by the solve (and so
  by the base wrench the Nano17 measures).

The plant is solved every ``solve_period_s`` (default 5 ms: :attr:`PlantBackend.BLOCK` = 5
samples) with the command sampled at the start of each block; the samples in between are
interpolated linearly between the two solves, so the 1 kHz I/O path does one solve per five
samples (~0.1 ms) and the sensors' block. The probe force is relaxed toward the spring's
force once per solve with the factor ``1 / (1 + k c)`` (``c`` the plant's compliance along the
wall normal at the start): a Newton step for a linear robot, so the contact settles in a
few solves (a contact damping of the order of the solve period).

Truth for the statistics (the plant's own tip, contact force, tensions, peak strain at every
solve) is kept in :attr:`PlantBackend.truth`; no stage sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from ccrobot.robot import Robot, load_robot
from ccrobot.runtime.sim import Faults, SimBackend
from ccrobot.statics import Contact, Solver
from ccrobot.twin import sensors
from ccrobot.twin.actuation import Drive, Home, displacement_from_tensions, stretch_from_result

__all__ = ["PlantBackend", "PlantParams", "Probe", "perturbed_robot"]


@dataclass(frozen=True)
class Probe:
    """A rigid probe face the tip can press on, as a stiff spring (base frame, SI).

    Attributes
    ----------
    position : array_like (3,)
        A point of the face [m].
    normal : array_like (3,)
        The face's normal pointing out of the probe (toward the robot): the force on the
        robot is along it (normalised here).
    stiffness : float
        Spring rate of the contact [N/m] (default 2000 N/m: 0.1 N at 50 um).
    """

    position: tuple = (2.0e-3, 0.0, 0.0)
    normal: tuple = (-1.0, 0.0, 0.0)
    stiffness: float = 2000.0

    def __post_init__(self) -> None:
        p, n = np.asarray(self.position, float), np.asarray(self.normal, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"Probe.position = {self.position!r}: must be 3 finite metres")
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ValueError(f"Probe.normal = {self.normal!r}: must be a nonzero 3-vector")
        if not (math.isfinite(self.stiffness) and 1.0 <= self.stiffness <= 1e7):
            raise ValueError(f"Probe.stiffness = {self.stiffness!r}: must be in [1, 1e7] N/m")

    def force(self, tip: np.ndarray) -> np.ndarray:
        """Spring force on the robot (3,) [N] for the tip at ``tip`` (3,) [m]."""
        n = np.asarray(self.normal, float) / np.linalg.norm(self.normal)
        depth = -float(np.dot(tip - np.asarray(self.position, float), n))
        return self.stiffness * max(depth, 0.0) * n


@dataclass(frozen=True)
class PlantParams:
    """How the plant differs from the controller's robot, and its drives.

    Attributes
    ----------
    web_depth_factor : float
        Every segment's web depth (``beam_depth``) times this (default 1.03: +3 %, a stiffer
        robot).
    friction_factor : float
        The capstan friction coefficient ``cables.mu`` times this (default 1.15).
    compliance_factor : float
        The drive compliance ``cables.drive_compliance`` times this (default 1.20); it scales
        the encoders' stretch and the drives' time constant.
    drive_tau_s : float
        Time constant of a tension drive at the robot file's compliance [s] (default 0.05 s,
        the sim backend's drive, :attr:`SimBackend.PLANT_TAU_S`).
    solve_period_s : float
        The plant is solved every this [s] (an integer number of samples; default 5 ms).
    pretension : float
        Every cable's tension at rest [N] (the twin's drive pretension, 0.3 N).
    rest_s : float
        The run starts with the robot at rest (pretension, known state) for this long [s]:
        the tension stage's and the contact estimator's tare window.
    probe : Probe or None
        The obstacle (None: free space).
    """

    web_depth_factor: float = 1.03
    friction_factor: float = 1.15
    compliance_factor: float = 1.20
    drive_tau_s: float = 0.050
    solve_period_s: float = 0.005
    pretension: float = 0.3
    rest_s: float = 0.5
    probe: Probe | None = None

    def __post_init__(self) -> None:
        for name in ("web_depth_factor", "friction_factor", "compliance_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.5 <= v <= 2.0):
                raise ValueError(f"PlantParams.{name} = {v!r}: must be in [0.5, 2]")
        for name, lo, hi in (("drive_tau_s", 1e-4, 1.0), ("solve_period_s", 1e-3, 0.05),
                             ("pretension", 0.0, 5.0), ("rest_s", 0.0, 60.0)):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"PlantParams.{name} = {v!r}: must be in [{lo}, {hi}]")


def perturbed_robot(robot: Robot, params: PlantParams) -> Robot:
    """``robot`` with the plant's web depth, friction coefficient and drive compliance."""
    segs = tuple(replace(s, beam_depth=s.beam_depth * params.web_depth_factor)
                 for s in robot.segments)  # fmt: skip
    cables = replace(robot.cables, mu=robot.cables.mu * params.friction_factor,
                     drive_compliance=robot.cables.drive_compliance * params.compliance_factor)  # fmt: skip
    return replace(robot, segments=segs, cables=cables, name=f"{robot.name} (plant)")


class PlantBackend(SimBackend):
    """The simulated bench on an interactive plant (see the module docstring).

    Parameters
    ----------
    robot : str or Robot
        The controller's robot (a preset name or a Robot); the plant perturbs it.
    params : PlantParams, optional
    seed, realtime, rate, faults, max_backlog_s
        As :class:`SimBackend`.

    Commands: :meth:`write_tensions` (8,) [N], the drives' setpoints. The safe state holds
    the last command; ``write_setpoints(0)`` (the loop's ``release``) commands the
    pretension; any other capstan travel setpoint is refused (False): these drives are
    tension controlled.
    """

    #: Sample period of the optical tracker (20 Hz), s.
    TRACKER_PERIOD_S = 1.0 / sensors.TRACKER_RATE

    def __init__(self, robot: str | Robot = "dual", params: PlantParams | None = None, *,
                 seed: int = 0, realtime: bool = True, rate: float = sensors.GAUGE_RATE,
                 faults: Faults | None = None, max_backlog_s: float = 0.05):  # fmt: skip
        if not (math.isfinite(rate) and 1.0 <= rate <= 20_000.0):
            raise ValueError(f"rate = {rate!r}: must be in [1, 20000] Hz")
        self.params = params = params or PlantParams()
        model = load_robot(robot) if isinstance(robot, str) else robot
        self.model_robot = model
        self.robot = model.name
        self.protocol = None
        self.BLOCK = max(1, round(params.solve_period_s * rate))
        self._init_io(seed, realtime, rate, faults, max_backlog_s)
        self.plant_robot = perturbed_robot(model, params)
        self.solver = Solver(self.plant_robot)
        self.tau = params.drive_tau_s * params.compliance_factor
        c = self.plant_robot.cables.drive_compliance
        drive = Drive(pretension=max(params.pretension, 1e-6))
        self._drive = replace(drive, compliance=max(c - drive.free_length / drive.EA, 0.0))
        T0 = np.full(8, params.pretension)
        self.known_tension = T0.copy()
        self.command = T0.copy()
        self._tension = T0.copy()
        res = self.solver.solve(T0)
        self._home = Home(np.asarray(res.cable_lengths), stretch_from_result(res, T0, self._drive))
        self._result = res
        self._force = np.zeros(3)
        self._relax = 1.0
        if params.probe is not None:
            self._relax = 1.0 / (1.0 + params.probe.stiffness * self._compliance_along_normal())
        self._state = self._snapshot(0.0)
        self._tracker = sensors.Tracker(rng=np.random.default_rng([seed, 13]))
        self._tracked = None
        self._next_track = 0.0
        self.truth: list[tuple] = []  # (t, tip (3,), force (3,), tension (8,), peak strain)

    def _compliance_along_normal(self) -> float:
        """The plant's tip compliance along the probe normal at rest [m/N] (finite step)."""
        n = np.asarray(self.params.probe.normal, float)
        n = n / np.linalg.norm(n)
        f = 0.01
        c = Contact(f * n, s=self.plant_robot.length, radius=0.0)
        r = self.solver.solve(self._tension, contacts=c, x0=self._result)
        return max(float(np.dot(r.tip_position - self._result.tip_position, n)) / f, 0.0)

    def _snapshot(self, t: float) -> dict:
        res, T = self._result, self._tension
        u, _ = displacement_from_tensions(self.plant_robot, T, self._drive, home=self._home,
                                          result=res)  # fmt: skip
        taut = T[:4] >= T[4:]
        travel = np.where(taut, u[:4], -u[4:])
        return {"t": t, "tension": T.copy(), "wrench": np.asarray(res.base_wrench, float),
                "travel": travel, "pose": np.asarray(res.tip_pose, float)}  # fmt: skip

    def _advance(self, t1: float) -> None:
        """Drives, probe and one plant solve from the current state to time ``t1`` [s]."""
        dt = t1 - self._state["t"]
        decay = math.exp(-max(dt, 0.0) / self.tau)
        self._tension = np.maximum(self.command + (self._tension - self.command) * decay, 0.0)
        contacts = None
        if self.params.probe is not None:
            target = self.params.probe.force(np.asarray(self._result.tip_position))
            self._force = self._force + self._relax * (target - self._force)
            if np.any(self._force):
                contacts = Contact(self._force, s=self.plant_robot.length, radius=0.0)
        res = self.solver.solve(self._tension, contacts=contacts, previous=self._result)
        if bool(res.converged):  # else the plant keeps its last shape (counted below)
            self._result = res
        else:
            self.plant_failures += 1
        self._state = self._snapshot(t1)
        self.truth.append((t1, self._result.tip_position.copy(), self._force.copy(),
                           self._tension.copy(), float(np.max(self._result.peak_strain))))  # fmt: skip

    plant_failures = 0  #: plant solves that did not converge (the last shape kept)
    last_command_time: float | None = None  #: backend time of the last command taken

    def _block_truth(self, ts: np.ndarray):
        s0 = self._state
        if ts[0] > s0["t"] + 1e-12 or not self.truth:  # a skipped stretch: catch up at once
            self._advance(float(ts[0]))
            s0 = self._state
        self._advance(float(ts[0]) + self.BLOCK * self.period)
        s1 = self._state
        w = ((ts - s0["t"]) / (s1["t"] - s0["t"]))[:, None]
        lerp = {k: (1 - w) * s0[k][None] + w * s1[k][None] for k in ("tension", "wrench",
                                                                     "travel")}  # fmt: skip
        known = ts < self.params.rest_s
        tracked = np.empty((ts.size, 4, 4))
        for i, t in enumerate(ts):
            if self._tracked is None or t >= self._next_track - 1e-9:
                pose = s0["pose"] if w[i, 0] < 0.5 else s1["pose"]
                self._tracked = self._tracker.step(pose, t)
                self._next_track = t + self.TRACKER_PERIOD_S
            tracked[i] = self._tracked
        return (lerp["tension"], lerp["wrench"], lerp["travel"], lerp["travel"], known,
                {"tracked": tracked})  # fmt: skip

    def protocol_setpoints(self) -> np.ndarray:
        return np.asarray(self._state["travel"], dtype=float)

    # -- host -> plant -----------------------------------------------------------------------
    def write_tensions(self, tensions: ArrayLike) -> bool:
        """Command the eight drives (8,) [N]; False when the PLC did not answer. Held (not
        taken) in the safe state; a non-finite or negative command is refused (False)."""
        if not self._plc_alive(self.clock()):
            return False
        T = np.asarray(tensions, dtype=float)
        if T.shape != (8,) or not np.all(np.isfinite(T)) or np.any(T < 0):
            return False
        if not self.safe_state:
            self.command = T.copy()
            self.last_command_time = self.clock()
        return True

    def write_setpoints(self, travel: ArrayLike) -> bool:
        if not self._plc_alive(self.clock()):
            return False
        t = np.asarray(travel, dtype=float)
        if t.shape == (4,) and not np.any(t):  # the release: back to the pretension
            self.command = np.full(8, self.params.pretension)
            return True
        return False

    def write_safe_state(self, active: bool, reason: str = "") -> bool:
        self.safe_state_writes.append((self.clock(), bool(active), reason))
        self.safe_state = bool(active)
        return self._plc_alive(self.clock())
