"""One live session end to end: build the backend, the stages, the log and the view; run; close.

:func:`run_session` is what ``ccrobot run`` calls. Everything is chosen by a
:class:`RunOptions`; the result is the loop's :class:`~ccrobot.runtime.loop.LoopStats`
(``stats.as_dict()`` is ``stats.json``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from dataclasses import dataclass

import numpy as np

from ccrobot.robot import load_robot
from ccrobot.runtime.backend import Backend
from ccrobot.runtime.estimate import ShapeFromTensions, TensionStage
from ccrobot.runtime.log import SessionLog
from ccrobot.runtime.loop import LoopStats, run_loop
from ccrobot.runtime.watchdog import WatchdogConfig
from ccrobot.sensing import TensionEstimator

__all__ = ["RunOptions", "make_backend", "run_session", "set_realtime_priority"]

BACKENDS = ("sim", "replay", "rig")


@dataclass(frozen=True)
class RunOptions:
    """What to run (SI; the CLI converts).

    Attributes
    ----------
    backend : {"sim", "replay", "rig"}
    replay_file : path, for ``replay``
    rig_file : path, for ``rig`` (the rig TOML: ``[ads]``, ``[netft]``, ``[watchdog]``)
    protocol : str, for ``sim`` (a twin protocol)
    seed : int, for ``sim``
    realtime : bool
        ``sim``: pace at 1 kHz on the host clock (False: as fast as possible).
    speed : float or None
        ``replay``: 1 = recorded speed, None = as fast as possible.
    duration_s : float or None
        Backend time to run (None: until the replay ends or a signal).
    log : path or None
        Write a runtime log here.
    flush_period_s : float
    view : bool
        Start the live view (viser) on ``view_host:view_port``.
    robot : str or None
        Robot preset (default: the backend's, else ``"dual"``).
    calibration : path or None
        Sensing calibration JSON (default for ``sim`` and twin replays: the twin's own).
    rt_priority : int
        > 0: ask the OS for SCHED_FIFO at this priority (Linux; ignored when refused).
    watchdog : WatchdogConfig or None
        The loop's watchdog thresholds (default: ``WatchdogConfig()``, issue 12's).
    """

    backend: str = "sim"
    replay_file: str | None = None
    rig_file: str | None = None
    protocol: str = "A-0g"
    seed: int = 0
    realtime: bool = True
    speed: float | None = None
    duration_s: float | None = None
    log: str | None = None
    flush_period_s: float = 0.25
    view: bool = False
    view_host: str = "127.0.0.1"
    view_port: int = 8080
    robot: str | None = None
    calibration: str | None = None
    rt_priority: int = 0
    watchdog: WatchdogConfig | None = None

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"backend = {self.backend!r}: must be one of {', '.join(BACKENDS)}")
        if self.backend == "replay" and not self.replay_file:
            raise ValueError("backend 'replay' needs a FILE (a runtime log or a twin session)")
        if self.backend == "rig" and not self.rig_file:
            raise ValueError("backend 'rig' needs --rig rig.toml")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"duration_s = {self.duration_s!r}: must be > 0 s")


def set_realtime_priority(priority: int) -> str:
    """SCHED_FIFO at ``priority`` for this process; returns what happened (for the log)."""
    if priority <= 0:
        return "normal scheduling"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return f"SCHED_FIFO priority {int(priority)}"
    except (AttributeError, OSError) as e:
        return f"normal scheduling (SCHED_FIFO refused: {e})"


def make_backend(opts: RunOptions) -> tuple[Backend, object]:
    """The backend and the sensing calibration for ``opts``."""
    from ccrobot.sensing import load_calibration

    cal = load_calibration(opts.calibration) if opts.calibration else None
    if opts.backend == "sim":
        from ccrobot.runtime.sim import SimBackend

        b = SimBackend(opts.protocol, seed=opts.seed, realtime=opts.realtime)
        return b, cal or b.calibration
    if opts.backend == "replay":
        from ccrobot.runtime.replay import ReplayBackend

        b = ReplayBackend(opts.replay_file, speed=opts.speed)
        if cal is None:
            seed = b.recording.meta.get("twin_unit_seed", b.recording.meta.get("seed"))
            if seed is None:
                raise ValueError(
                    f"{opts.replay_file}: not a twin recording; give --calibration cal.json"
                )
            from ccrobot.twin import sensors

            cal = sensors.tension_calibration(int(seed))[1]
        return b, cal
    from ccrobot.runtime.rig import load_rig
    from ccrobot.runtime.rig_backend import RigBackend

    if cal is None:
        raise ValueError("backend 'rig' needs --calibration cal.json (ccrobot calibrate)")
    rig = load_rig(opts.rig_file)
    return RigBackend(rig, robot=opts.robot, period_s=rig.watchdog.loop_period_s), cal


def run_session(opts: RunOptions, *, stop: threading.Event | None = None) -> LoopStats:
    """Run one session as ``opts`` says; returns the loop statistics.

    SIGINT and SIGTERM (in the main thread) end the run cleanly: the log is flushed and
    marked complete. A SIGKILL leaves the log readable up to its last flush.
    """
    stop = stop or threading.Event()
    scheduling = set_realtime_priority(opts.rt_priority)
    backend, cal = make_backend(opts)
    robot = load_robot(opts.robot or backend.robot or "dual")
    # real time: the tare on a worker thread (the loop keeps its period); otherwise in the
    # loop, so that as-fast-as-possible runs and replays are deterministic
    tensions = TensionStage(cal, known_tension=backend.known_tension, background=backend.realtime)
    estimator = ShapeFromTensions(robot)
    # warm up before the clock starts: compiled paths loaded, warm start at the rest state
    home = backend.known_tension if backend.known_tension is not None else cal.known_state_tension
    estimator.step(0.0, home)
    TensionEstimator(cal).step(np.zeros(cal.n_channels), 0.0)  # loads the compiled step
    meta = {
        "backend": opts.backend,
        "robot": robot.name,
        "protocol": opts.protocol if opts.backend == "sim" else None,
        "seed": opts.seed if opts.backend == "sim" else None,
        "twin_unit_seed": opts.seed if opts.backend == "sim" else None,
        "source": opts.replay_file or opts.rig_file,
        "known_tension_N": None if backend.known_tension is None else list(backend.known_tension),
        "scheduling": scheduling,
        "description": "ccrobot run: runtime log (gauges, encoder, F/T, setpoints written back)",
    }
    if opts.backend == "replay" and "twin_unit_seed" not in backend.recording.meta:
        meta["twin_unit_seed"] = backend.recording.meta.get("seed")
    log = SessionLog(opts.log, meta, flush_period_s=opts.flush_period_s) if opts.log else None
    subscribers = ()
    view = None
    if opts.view:
        from ccrobot.runtime.view import LiveView

        view = LiveView(robot.length, host=opts.view_host, port=opts.view_port)
        subscribers = (view,)
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, lambda *_: stop.set())
    setpoints = None
    if opts.backend == "sim":
        setpoints = lambda reading: backend.protocol_setpoints()  # noqa: E731
    switch = sys.getswitchinterval()
    if backend.realtime:  # a worker thread (the tare) hands the GIL back within 0.5 ms
        sys.setswitchinterval(0.0005)
    try:
        with backend:
            stats = run_loop(
                backend,
                tensions,
                estimator,
                duration_s=opts.duration_s,
                log=log,
                subscribers=subscribers,
                setpoints=setpoints,
                stop=stop.is_set,
                watchdog=opts.watchdog,
            )
    finally:
        sys.setswitchinterval(switch)
        for sig, h in handlers.items():
            signal.signal(sig, h)
        if view is not None:
            view.close()
    if log is not None:
        log.close({"stats": {k: v for k, v in stats.as_dict().items() if k != "safe_state_events"}})
    return stats
