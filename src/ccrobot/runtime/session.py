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
from ccrobot.runtime.contact_stage import ContactFromTensions
from ccrobot.runtime.estimate import Estimator, ShapeFromTensions
from ccrobot.runtime.log import SessionLog
from ccrobot.runtime.loop import LoopStats, run_loop
from ccrobot.runtime.tension import TensionStage
from ccrobot.runtime.watchdog import WatchdogConfig
from ccrobot.sensing import TensionEstimator

__all__ = [
    "DEFAULT_RT_PRIORITY",
    "REPLAY_CONTACT_EVERY",
    "RunOptions",
    "estimate_every_for",
    "make_backend",
    "make_estimator",
    "run_session",
    "set_realtime_priority",
    "watchdog_for",
]

BACKENDS = ("sim", "replay", "rig")
ESTIMATES = ("shape", "contact")


#: ``estimate_every`` of a replay with the contact estimator when none is given: a replay is
#: offline, and one contact update costs about 1.4 ms of CPU on the shared 2-core development
#: machine (a 20 s log by the loop's CPU time: every reading 0.7x real time, every 4th 2.5x).
REPLAY_CONTACT_EVERY = 4

#: ``ccrobot run``'s SCHED_FIFO priority for a live loop when ``--rt-priority`` is not given
#: (granted to root or with CAP_SYS_NICE; refused: normal scheduling, said in
#: ``stats.json`` ``scheduling``). The loop's own work is well under a period; under normal
#: scheduling what it waits for beside other busy processes is a CPU.
DEFAULT_RT_PRIORITY = 10

#: Longest run a duration may ask for [s] (a week).
MAX_DURATION_S = 7 * 86400.0


@dataclass(frozen=True)
class RunOptions:
    """What to run (SI; the CLI converts).

    Attributes
    ----------
    backend : {"sim", "replay", "rig"}
    replay_file : path, for ``replay``
    rig_file : path, for ``rig`` (the rig TOML: ``robot``, ``calibration``, ``[ads]``,
        ``[netft]``, ``[watchdog]``)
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
        Robot preset or robot file (default: the backend's - the rig file's ``robot``, the
        protocol's - else ``"dual"``).
    calibration : path or None
        Sensing calibration JSON (default: the rig file's ``calibration``; for ``sim`` and
        twin replays the twin's own).
    rt_priority : int
        > 0: ask the OS for SCHED_FIFO at this priority (Linux; ignored when refused).
    watchdog : WatchdogConfig or None
        The loop's watchdog thresholds (default: the rig file's ``[watchdog]`` for ``rig``,
        else ``WatchdogConfig()``).
    estimate : {"shape", "contact"} or None
        The estimate stage: the shape from the tensions (:class:`ShapeFromTensions`) or the
        contact estimator (``ccrobot.estimation.ContactEstimator`` through
        :class:`ContactFromTensions`). None: ``contact`` when the backend has an F/T stream
        and the contact estimator is installed, else ``shape``.
    gc_period_s : float or None
        The loop's garbage-collector period (:func:`~ccrobot.runtime.loop.run_loop`).
    foxglove : bool
        Stream the loop's topics to Foxglove (:class:`ccrobot.interop.FoxgloveSink`, a
        per-frame sink) on ``view_host:foxglove_port``.
    safe_state : {"hold", "release"}
        What the safe state commands (:func:`~ccrobot.runtime.loop.run_loop`).
    faults : tuple of str
        ``sim``: faults to rehearse, ``"KIND@T"`` (:meth:`ccrobot.runtime.sim.Faults.from_specs`);
        ``rig``: ``"ads_disconnect@T"`` only (the host drops its ADS link ``T`` s after the
        first read: ``RigBackend(disconnect_at_s=T)``).
    estimate_every : int or None
        Estimate every n-th reading once tared (``run_loop(estimate_every=...)``). None:
        every reading, except a replay with the contact estimator: every
        :data:`REPLAY_CONTACT_EVERY`-th (``stats.json`` ``estimate_every`` says which).
    estimate_method : {"weighted", "paper"} or None
        The contact estimator's method (None: its default).
    estimate_average : bool
        Each contact estimate from the mean of the readings since the last
        (``ContactFromTensions(average=...)``: offline, the readings the decimation does not
        estimate; live, those the worker process could not take while it was busy, at most
        ``contact_stage.WORKER_AVERAGE_MAX``); False: from its own reading alone.
    replace_partial : bool
        Replace a ``<log>.partial`` a killed run left (default: refuse, naming the
        ``ccrobot recover`` command).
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
    estimate: str | None = None
    gc_period_s: float | None = 1.0
    safe_state: str = "hold"
    faults: tuple = ()
    estimate_every: int | None = None
    foxglove: bool = False
    foxglove_port: int = 8765
    estimate_method: str | None = None
    replace_partial: bool = False
    estimate_average: bool = True

    def __post_init__(self):
        from ccrobot.runtime.loop import SAFE_STATES

        if self.safe_state not in SAFE_STATES:
            raise ValueError(
                f"safe_state = {self.safe_state!r}: must be one of {', '.join(SAFE_STATES)}"
            )
        if self.faults and self.backend == "rig":
            _rig_disconnect_at(self.faults)  # only ads_disconnect@T on a rig
        elif self.faults and self.backend != "sim":
            raise ValueError("--fault rehearses on the simulated bench: add --backend sim")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend = {self.backend!r}: must be one of {', '.join(BACKENDS)}")
        if self.estimate not in (None, *ESTIMATES):
            raise ValueError(
                f"estimate = {self.estimate!r}: must be one of {', '.join(ESTIMATES)} (or None)"
            )
        if self.backend == "replay" and not self.replay_file:
            raise ValueError("backend 'replay' needs a FILE (a runtime log or a twin session)")
        if self.backend == "rig" and not self.rig_file:
            raise ValueError("backend 'rig' needs --rig rig.toml")
        if self.duration_s is not None and not 0 < self.duration_s <= MAX_DURATION_S:
            raise ValueError(
                f"duration_s = {self.duration_s!r}: must be in (0, {MAX_DURATION_S:g}] s"
            )
        if isinstance(self.view_port, bool) or not (
            isinstance(self.view_port, int) and 1 <= self.view_port <= 65535
        ):
            raise ValueError(f"view_port = {self.view_port!r}: must be a port in [1, 65535]")
        if isinstance(self.foxglove_port, bool) or not (
            isinstance(self.foxglove_port, int) and 0 <= self.foxglove_port <= 65535
        ):
            raise ValueError(
                f"foxglove_port = {self.foxglove_port!r}: must be a port in [0, 65535] (0: any free)"
            )
        lo, hi = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
        if isinstance(self.rt_priority, bool) or not (
            isinstance(self.rt_priority, int)
            and (self.rt_priority == 0 or lo <= self.rt_priority <= hi)
        ):
            raise ValueError(
                f"rt_priority = {self.rt_priority!r}: must be 0 (off) or a SCHED_FIFO "
                f"priority in [{lo}, {hi}]"
            )
        if self.speed is not None and self.backend != "replay":
            raise ValueError(
                f"speed = {self.speed!r}: only the replay backend has a speed (the sim runs "
                "at real time, or as fast as possible with --fast)"
            )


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
        from ccrobot.runtime.sim import Faults, SimBackend

        faults = Faults.from_specs(opts.faults) if opts.faults else None
        b = SimBackend(opts.protocol, seed=opts.seed, realtime=opts.realtime, faults=faults)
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

    rig = load_rig(opts.rig_file)
    if cal is None:
        if rig.calibration is None:
            raise ValueError(
                f'{opts.rig_file}: no tension calibration: add `calibration = "cal.json"` '
                "(relative to the rig file) or give --calibration cal.json (ccrobot calibrate)"
            )
        try:
            cal = load_calibration(rig.calibration)
        except (OSError, ValueError) as e:
            raise type(e)(f"{opts.rig_file}: calibration = {str(rig.calibration)!r}: {e}") from None
    robot = opts.robot or rig.robot
    b = RigBackend(rig, robot=robot, period_s=rig.watchdog.loop_period_s,
                   disconnect_at_s=_rig_disconnect_at(opts.faults))  # fmt: skip
    return b, cal


def _rig_disconnect_at(faults) -> float | None:
    """T of a rig's ``ads_disconnect@T`` rehearsal (None: none); any other kind is refused."""
    from ccrobot.runtime.sim import Faults

    if not faults:
        return None
    f = Faults.from_specs(faults)
    if f != Faults(ads_disconnect=f.ads_disconnect) or f.ads_disconnect is None:
        raise ValueError(
            f"--fault {' '.join(faults)}: a rig rehearses only ads_disconnect@T (the host drops "
            "its ADS link); the other faults on the simulated bench (--backend sim)"
        )
    return f.ads_disconnect


def watchdog_for(opts: RunOptions, backend: Backend) -> WatchdogConfig | None:
    """The loop's watchdog thresholds: ``opts.watchdog``, else the rig file's ``[watchdog]``
    (rig backend), else None (the defaults)."""
    if opts.watchdog is not None:
        return opts.watchdog
    rig = getattr(backend, "rig", None)
    return None if rig is None else rig.watchdog


def _load_robot(opts: RunOptions, backend: Backend):
    name = opts.robot or backend.robot or "dual"
    try:
        return load_robot(name)
    except (OSError, ValueError) as e:
        if opts.robot is None and opts.backend == "rig":
            raise type(e)(f"{opts.rig_file}: robot = {name!r}: {e}") from None
        raise


def make_estimator(opts: RunOptions, backend: Backend, robot, cal=None) -> tuple[Estimator, str]:
    """The estimate stage for ``opts.estimate`` (see :class:`RunOptions`) and its name."""
    kind = opts.estimate
    contact_cls = _contact_estimator_class()
    if kind is None:
        kind = "contact" if contact_cls is not None and "ft" in backend.sources else "shape"
    if kind == "shape":
        # no backbone points or cable paths in the loop: the view solves those itself
        return ShapeFromTensions(robot, full_output=False), kind
    if contact_cls is None:
        raise ValueError(
            "estimate = 'contact': ccrobot.estimation.ContactEstimator is not in this "
            "installation; use --estimate shape"
        )
    rest = (backend.known_tension if backend.known_tension is not None
            else getattr(cal, "known_state_tension", None))  # fmt: skip
    options = _contact_options(opts, backend)
    if not backend.live:  # offline: every frame, inline, deterministic
        return ContactFromTensions(contact_cls(robot, **options), rest_tension=rest,
                                   average=bool(opts.estimate_average)), kind  # fmt: skip
    # real time: the estimator (milliseconds per update) in a child process, newest frame
    # (with the ones it could not take, averaged)
    from ccrobot.runtime.contact_worker import ProcessWorker

    worker = ProcessWorker(contact_cls, (robot,), options)
    return ContactFromTensions(worker, rest_tension=rest, worker="process",
                               average=bool(opts.estimate_average)), kind  # fmt: skip


def estimate_every_for(opts: RunOptions, estimate_kind: str) -> int:
    """The decimation of the estimate stage: ``opts.estimate_every``, else
    :data:`REPLAY_CONTACT_EVERY` for a replay with the contact estimator, else 1."""
    if opts.estimate_every is not None:
        return opts.estimate_every
    return REPLAY_CONTACT_EVERY if opts.backend == "replay" and estimate_kind == "contact" else 1


def _contact_options(opts: RunOptions, backend: Backend) -> dict:
    """The contact estimator's rest-state load for a simulated bench or a twin recording (its
    protocol's calibrated tip weight, as ``ccrobot estimate`` does for a twin session); none
    for the rig. The cable compliance is the robot file's (``[cables]
    drive_compliance_mm_per_N``), never the simulated drive's truth."""
    from ccrobot.twin.protocols import get_protocol

    protocol = None
    if opts.backend == "sim":
        protocol = backend.protocol
    elif opts.backend == "replay":
        name = backend.recording.meta.get("protocol")
        try:
            protocol = get_protocol(name) if isinstance(name, str) else None
        except ValueError:
            protocol = None
    kw = {} if opts.estimate_method is None else {"method": opts.estimate_method}
    if protocol is not None and protocol.load_g > 0:
        kw["rest_force"] = np.asarray(protocol.tip_force, dtype=float)
    return kw


def _worker_name(estimator) -> str:
    """Where the estimate stage ran: ``inline``, ``thread`` or ``process (idle|nice)`` (the
    contact estimator's child process and its CPU policy)."""
    worker = getattr(estimator, "worker", None)
    if worker == "process":
        return f"process ({getattr(estimator.estimator, 'scheduling', '') or 'not ready'})"
    return worker or "inline"


def _calibration_name(opts: RunOptions, backend: Backend) -> str | None:
    if opts.calibration:
        return str(opts.calibration)
    rig = getattr(backend, "rig", None)
    if rig is not None and rig.calibration is not None:
        return str(rig.calibration)
    return None


def _contact_estimator_class():
    try:
        from ccrobot.estimation import ContactEstimator
    except ImportError:
        return None
    return ContactEstimator


def run_session(
    opts: RunOptions, *, stop: threading.Event | None = None, sinks: tuple = ()
) -> LoopStats:
    """Run one session as ``opts`` says; returns the loop statistics.

    ``sinks``: more per-frame subscribers ``f(estimate, stats)`` beside the view (see
    :func:`~ccrobot.runtime.loop.run_loop`). SIGINT and SIGTERM (in the main thread) end the run cleanly: the log is flushed and
    marked complete, and ``stats.stop_signal`` names the signal (the CLI exits 130 / 143).
    A SIGKILL leaves the log readable up to its last flush.
    """
    stop = stop or threading.Event()
    backend, cal = make_backend(opts)
    robot = _load_robot(opts, backend)
    # live: the tare on a worker thread (the loop keeps its period); offline in the loop,
    # so that as-fast-as-possible runs and replays (at any speed) are deterministic
    tensions = TensionStage(cal, known_tension=backend.known_tension, background=backend.live)
    estimator, estimate_kind = make_estimator(opts, backend, robot, cal)
    try:
        return _run_session(opts, stop, backend, cal, robot, tensions, estimator, estimate_kind,
                            tuple(sinks))  # fmt: skip
    finally:
        estimator.close()  # a contact worker process ends with the session, whatever happens


def _run_session(opts, stop, backend, cal, robot, tensions, estimator, estimate_kind,
                 sinks) -> LoopStats:  # fmt: skip
    # warm up before the clock starts: compiled paths loaded, warm start at the rest state
    home = backend.known_tension if backend.known_tension is not None else cal.known_state_tension
    if estimate_kind == "shape":  # (the contact estimator solves at construction)
        estimator.step(0.0, home)
    else:
        estimator.wait_ready()  # a worker process must see the first rest window
    TensionEstimator(cal).step(np.zeros(cal.n_channels), 0.0)  # loads the compiled step
    # after the contact worker process started: it must not inherit SCHED_FIFO
    scheduling = set_realtime_priority(opts.rt_priority)
    meta = {
        "backend": opts.backend,
        "robot": robot.name,
        "protocol": opts.protocol if opts.backend == "sim" else None,
        "seed": opts.seed if opts.backend == "sim" else None,
        "twin_unit_seed": opts.seed if opts.backend == "sim" else None,
        "source": opts.replay_file or opts.rig_file,
        "known_tension_N": None if backend.known_tension is None else list(backend.known_tension),
        "scheduling": scheduling,
        "estimate_worker": _worker_name(estimator),
        "estimate": estimate_kind,
        "safe_state": opts.safe_state,
        "faults": list(opts.faults),
        "rig": getattr(getattr(backend, "rig", None), "name", None),
        "calibration": _calibration_name(opts, backend),
        "description": "ccrobot run: runtime log (gauges, encoder, F/T, setpoints written back)",
    }
    if opts.backend == "replay" and "twin_unit_seed" not in backend.recording.meta:
        meta["twin_unit_seed"] = backend.recording.meta.get("seed")
    frame_sinks = ()
    if opts.foxglove:  # per-frame sinks: publish(frame, estimate)
        from ccrobot.interop import FoxgloveSink

        frame_sinks = (FoxgloveSink(opts.view_host, opts.foxglove_port),)
    log = None
    if opts.log:
        log = SessionLog(opts.log, meta, flush_period_s=opts.flush_period_s,
                         replace_partial=opts.replace_partial)  # fmt: skip
    subscribers = sinks
    view = None
    if opts.view:
        from ccrobot.runtime.view import LiveView

        view = LiveView(robot.length, host=opts.view_host, port=opts.view_port, robot=robot)
        subscribers = (view, *sinks)
    handlers = {}
    signalled: list[int] = []

    def on_signal(signum, _frame):
        signalled.append(int(signum))
        stop.set()

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.signal(sig, on_signal)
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
                frame_sinks=frame_sinks,
                setpoints=setpoints,
                stop=stop.is_set,
                watchdog=watchdog_for(opts, backend),
                gc_period_s=opts.gc_period_s,
                safe_state=opts.safe_state,
                estimate_every=estimate_every_for(opts, estimate_kind),
            )
    finally:
        sys.setswitchinterval(switch)
        for sig, h in handlers.items():
            signal.signal(sig, h)
        if view is not None:
            view.close()
        for sink in frame_sinks:
            sink.close()
    if signalled:
        stats.stop_signal = signalled[0]
    stats.scheduling = scheduling
    stats.estimate_worker = _worker_name(estimator)
    if log is not None:
        log.close({"stats": {k: v for k, v in stats.as_dict().items() if k != "safe_state_events"}})
    return stats
